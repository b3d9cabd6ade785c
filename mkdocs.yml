# The documentation site: `make docs` (mkdocs build --strict, into build/site; CI runs it).
# Pages are docs/guide/*.md; the home page is README.md, and BENCHMARKS.md, RELIABILITY.md,
# CHANGELOG.md and the repository files the pages link are put on the site by docs/hooks.py.
# docs/guide/reference/*.md are written from the code by docs/gen_reference.py.
site_name: lmpflow
site_description: Slow-compression studies of jammed frictional sphere packings with LAMMPS
docs_dir: docs/guide
site_dir: build/site
strict: true
use_directory_urls: false

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: indigo

hooks:
  - docs/hooks.py

extra_css:
  - css/extra.css

markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Learn:
      - Tutorial: tutorial.md
      - Concepts: concepts.md
  - Use:
      - Scenes and stages: scenes.md
      - Studies and clusters: studies.md
      - Slow windows (multirate): multirate.md
      - Command line and Python: cli.md
      - Analysis and figures: analysis.md
      - Notebooks: notebooks.md
  - Reference:
      - Config reference: reference/config.md
      - HDF5 schema: reference/hdf5.md
      - Run folder: reference/run-folder.md
      - Modules: reference/modules.md
  - Inside:
      - The flow: flow.md
      - Contact engine: contact-engine.md
      - Estimators: estimators.md
      - LAMMPS traps handled: lammps-traps.md
      - Reliability: reliability.md
      - Tests: tests.md
  - Benchmarks:
      - Fast and accurate: benchmarks.md
      - Reproducing the chapter: reproducing.md
      - BENCHMARKS.md: repo/BENCHMARKS.md
      - RELIABILITY.md: repo/RELIABILITY.md
  - Changelog: repo/CHANGELOG.md
