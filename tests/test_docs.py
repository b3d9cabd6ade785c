"""The documentation: reference pages generated from the code and complete, links that resolve,
examples that validate, and the site built with warnings as errors (where mkdocs is installed).

No simulation runs here: the README's and the tutorial's scenes and studies are validated and
expanded, not run.
"""

from __future__ import annotations

import importlib.util
import re
import shutil
import subprocess
import sys
import typing
from pathlib import Path

import pytest

import lmpflow
from lmpflow.io import schema, store
from lmpflow.studies import sweep

ROOT = Path(__file__).resolve().parent.parent
GUIDE = ROOT / "docs" / "guide"


def _module(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "docs" / f"{name}.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


gen = _module("gen_reference")


def _cells(page: str) -> list[list[str]]:
    """The cells of every Markdown table row of ``page``."""
    return [[c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
            for line in page.splitlines() if line.startswith("| ") and "---" not in line]


# --------------------------------------------------------------------------------------------
# The generated reference


def _rows_by_key(page: str) -> dict[str, list[str]]:
    """Table rows by dotted key: a group table's ``kn`` under ``## `[material]` `` is
    ``material.kn``; a sweep file's keys are ``sweep:KEY``; stage tables are left out."""
    rows: dict[str, list[str]] = {}
    group: str | None = None
    for line in page.splitlines():
        m = re.match(r"^## `\[(\w+)\]`", line)
        if line.startswith("## "):
            group = (f"{m.group(1)}." if m else "" if line == "## Scene" else
                     "sweep:" if line == "## Sweep files" else None)
        if group is not None and line.startswith("| ") and "---" not in line:
            cells = _cells(line)[0]
            rows[group + cells[0].strip("`")] = cells
    return rows


def test_config_reference_names_every_scene_key_with_a_meaning():
    page = gen.config_reference()
    rows = _rows_by_key(page)
    sections = re.split(r"^### `(\w+)`$", page, flags=re.M)
    stage_tables = {sections[i]: sections[i + 1] for i in range(1, len(sections), 2)}
    fields = gen.scene_fields()
    assert len(fields) > 40
    for key, field in fields:
        if key.startswith("stages."):
            _, kind, name = key.split(".")
            table = {r[0].strip("`"): r for r in _cells(stage_tables[kind].split("## Sweep")[0])}
            assert name in table, f"{key} missing from the {kind} table"
            row = table[name]
        else:
            assert key in rows, f"{key} missing from the config reference"
            row = rows[key]
        assert row[4], f"{key}: no meaning (add a description in the model, or a note)"
        if field.description:
            assert " ".join(field.description.split())[:40].replace("<", "&lt;") in \
                row[4].replace("\\|", "|")
    # every stage type has its section, and every section is a stage type
    kinds = [typing.get_args(m.model_fields["type"].annotation)[0] for m in gen.stage_models()]
    assert sorted(stage_tables) == sorted(kinds) == sorted(gen.STAGE_NOTES)


def test_config_reference_states_defaults_and_ranges_from_the_models():
    rows = _rows_by_key(gen.config_reference())
    assert rows["material.kn"][2:4] == ["`1e5`", "≥ 1e-100, ≤ 1e100"]
    assert rows["particles.n"][2:4] == ["`4096`", "≥ 2, ≤ 5e7"]
    assert rows["integration.dt"][2] == "`0.0037`"
    assert rows["integration.pair"][1] == '`"auto"` \\| `"lmpflow"` \\| `"granular"`'
    assert rows["output.rattler_min_contacts"][1:3] == ["int (optional)", "none"]
    assert rows["sweep:execution.ranks"][2:4] == ["`1`", "≥ 1, ≤ 1e5"]


def test_notes_name_only_keys_that_exist():
    keys = {k for k, _ in gen.scene_fields()}
    assert not set(gen.NOTES) - keys, "notes for keys the models lack"
    assert not set(gen.SWEEP_NOTES) - {k for k, _ in gen.sweep_fields()}


def test_sweep_reference_names_every_sweep_key():
    rows = {r[0].strip("`") for r in _cells(gen.config_reference().split("## Sweep files")[1])}
    for key, _ in gen.sweep_fields():
        assert key in rows, f"sweep key {key} missing"


def test_hdf5_reference_names_every_column_and_dataset_with_its_type():
    page = gen.schema_reference()
    rows = {r[0].strip("`"): r for r in _cells(page)}
    assert set(gen.COLUMN_MEANINGS) == set(schema.COLUMNS)
    for col in schema.COLUMNS:
        assert rows[col][1] == f"`{schema.column_dtype(col)}`" and rows[col][2], col
    assert set(gen.SNAPSHOT_MEANINGS) == set(store.SNAPSHOT_INFO)
    assert set(gen.CONTACT_MEANINGS) == set(store.CONTACT_FIELDS)
    for name, dtype in store.SNAPSHOT_INFO.items():
        assert rows[f"snapshots/{name}"][1] == f"`{dtype}`"
    for name, dtype in store.CONTACT_FIELDS.items():
        assert rows[f"snapshots/contacts/{name}"][1] == f"`{dtype}`"
    # the columns in the stored order
    order = [r[0].strip("`") for r in _cells(page) if r[0].strip("`") in schema.COLUMNS]
    assert order[:len(schema.COLUMNS)] == list(schema.COLUMNS)


def test_run_folder_reference_lists_every_file_name_of_the_folder_module():
    from lmpflow.io import folder

    page = gen.folder_reference()
    for name in (folder.SCENE, folder.DECK, folder.LOG, folder.DATA, folder.H5, folder.STATE,
                 folder.SUMMARY, folder.OVERVIEW):
        assert f"\n{name} " in page, name


def test_modules_page_lists_every_module_with_its_docstring():
    page = gen.modules_reference()
    rows = {r[0].strip("`"): r[1] for r in _cells(page)}
    modules = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "lmpflow").rglob("*.py"))
    assert sorted(m for m in rows if m.endswith(".py")) == modules
    assert rows["lmpflow/model/inherit.py"].startswith("Scenes that inherit")


def test_committed_reference_pages_are_what_the_code_gives():
    assert gen.stale() == [], "run: python docs/gen_reference.py"


def test_concepts_picture_is_what_its_script_draws():
    diagram = _module("concepts_diagram")
    assert diagram.OUT.read_text() == diagram.svg(), "run: python docs/concepts_diagram.py"


# --------------------------------------------------------------------------------------------
# Links and examples

LINK = re.compile(r"!?\[[^\]\n]*\]\(([^)\s]+)\)")


def _relative_links(path: Path) -> list[str]:
    text = re.sub(r"^```.*?^```", "", path.read_text(), flags=re.S | re.M)
    return [t for t in LINK.findall(text) if not re.match(r"^([a-z][a-z0-9+.-]*:|#)", t)]


@pytest.mark.parametrize("page", ["README.md", *sorted(
    str(p.relative_to(ROOT)) for p in GUIDE.rglob("*.md"))])
def test_links_resolve_to_files_that_exist(page):
    path = ROOT / page
    links = _relative_links(path)
    if page == "README.md":
        assert len(links) >= 20
    for link in links:
        target = (path.parent / link.split("#")[0]).resolve()
        assert target.is_file(), f"{page}: {link} -> {target} does not exist"
        assert target.is_relative_to(ROOT), f"{page}: {link} leaves the repository"


def test_readme_is_a_first_page():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) < 250
    for word in ("make demo", "make test", "Scene", "Stage", "Branch", "Prepare", "Window",
                 "Preset", "Study", "Run folder", "Store", "p = P d / k_n",
                 "Reproducing the chapter"):
        assert word in text, word
    for name in [p.stem for p in (ROOT / "inputs" / "configs").glob("*.toml")]:
        assert f"`{name}`" in text, f"shipped config {name} not listed"
    for p in (ROOT / "inputs" / "sweeps").glob("*.toml"):
        assert f"`{p.stem}`" in text or (p.stem.endswith("_chapter") and "`*_chapter`" in text)


def _toml_blocks(path: Path) -> list[str]:
    return re.findall(r"^```toml\n(.*?)^```", path.read_text(), flags=re.S | re.M)


def test_readme_and_tutorial_scenes_validate(tmp_path):
    scenes = _toml_blocks(ROOT / "README.md") + _toml_blocks(GUIDE / "scenes.md")
    scenes += [_toml_blocks(GUIDE / "tutorial.md")[0]]
    assert len(scenes) == 3
    for k, text in enumerate(scenes):
        path = tmp_path / f"scene{k}.toml"
        path.write_text(text)
        scene = lmpflow.load(str(path))
        assert scene.name == "soft" and scene.material.mu == 0.3
        assert scene.stage("window").strain_rate == 1e-6
        names = [s.name for s in scene.stages]
        assert names[names.index("window") + 1] == "hold"


def test_first_run_scene_is_the_default_scaled_down():
    scene = lmpflow.load(str(GUIDE / "examples" / "first.toml"))
    default = lmpflow.load("default")
    assert scene.particles.n == 100
    assert [s.name for s in scene.stages] == [s.name for s in default.stages]
    assert scene.material == default.material


def test_tutorial_study_expands(tmp_path):
    blocks = _toml_blocks(GUIDE / "tutorial.md")
    (tmp_path / "soft.toml").write_text(blocks[0])
    (tmp_path / "soft_friction.toml").write_text(blocks[1])
    sw = sweep.expand(sweep.load_spec(tmp_path / "soft_friction.toml"), tmp_path / "out")
    text = sweep.tree(sw)
    assert text.count("prepare ") == 3 and text.count("branch ") == 6, text
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


# --------------------------------------------------------------------------------------------
# The site


def test_hooks_rewrite_links_to_repository_files():
    hooks = _module("hooks")
    assert hooks.links("see [b](../../BENCHMARKS.md) and [x](https://a.b) [y](#z)\n"
                        "```\n[c](nope.md)\n```\n") == ["../../BENCHMARKS.md"]
    docs_dir = GUIDE.resolve()
    assert hooks.site_uri(ROOT / "BENCHMARKS.md", docs_dir) == "repo/BENCHMARKS.md"
    assert hooks.site_uri(ROOT / "README.md", docs_dir) == "index.md"
    assert hooks.site_uri(GUIDE / "tutorial.md", docs_dir) == "tutorial.md"
    assert hooks.site_uri(ROOT / "docs" / "fig12_3.png", docs_dir) == "repo/docs/fig12_3.png"
    assert hooks.site_uri(Path("/etc/passwd"), docs_dir) is None


def test_notebook_page_shows_the_stored_outputs():
    import base64

    page = _module("notebook_page")
    png = b"\x89PNG\r\n\x1a\n" + bytes(range(40))
    nb = {"metadata": {"kernelspec": {"language": "python"}}, "cells": [
        {"cell_type": "markdown", "source": ["# Title\n", "Some *prose*."]},
        {"cell_type": "code", "source": "print('hi')\nx = 1", "outputs": [
            {"output_type": "stream", "name": "stdout", "text": ["\x1b[31mhi\x1b[0m\n"]}]},
        {"cell_type": "code", "source": "df", "outputs": [
            {"output_type": "execute_result",
             "data": {"text/html": "<table><tr><td>1</td></tr></table>",
                      "text/plain": "   a\n0  1"}}]},
        {"cell_type": "code", "source": "plt.plot()", "outputs": [
            {"output_type": "display_data",
             "data": {"image/png": base64.b64encode(png).decode(), "text/plain": "<Figure>"}}]},
        {"cell_type": "code", "source": "1/0", "outputs": [
            {"output_type": "error", "ename": "ZeroDivisionError", "evalue": "division by zero",
             "traceback": []}]},
        {"cell_type": "code", "source": "   ", "outputs": []}]}
    text, images = page.render(nb, "demo")
    assert text.startswith("# Title\nSome *prose*.\n\n```python")
    assert "```python\nprint('hi')\nx = 1\n```" in text
    assert "```text\nhi\n```" in text                       # colour codes stripped
    assert "<table><tr><td>1</td></tr></table>" in text and "0  1" not in text
    assert images == {"demo-1.png": png} and "![output 1](demo-1.png)" in text
    assert "ZeroDivisionError: division by zero" in text
    assert text.count("```python") == 4                      # the empty cell is left out


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None
                    or importlib.util.find_spec("material") is None,
                    reason="mkdocs and mkdocs-material not installed (pip install '.[docs]')")
def test_site_builds_with_warnings_as_errors(tmp_path):
    mkdocs = shutil.which("mkdocs", path=str(Path(sys.executable).parent)) or "mkdocs"
    out = subprocess.run([mkdocs, "build", "--strict", "--site-dir", str(tmp_path / "site")],
                         cwd=ROOT, capture_output=True, text=True, timeout=300,
                         env={"NO_MKDOCS_2_WARNING": "1", "PATH": str(Path(sys.executable).parent)
                              + ":/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr[-3000:]
    for page in ("index.html", "tutorial.html", "reference/config.html", "reference/hdf5.html",
                 "repo/BENCHMARKS.html", "repo/RELIABILITY.html",
                 *(f"repo/notebooks/{p.stem}.html" for p in (ROOT / "notebooks").glob("*.ipynb"))):
        assert (tmp_path / "site" / page).is_file(), page
    html = (tmp_path / "site" / "reference" / "hdf5.html").read_text()
    assert all(f"<code>{c}</code>" in html for c in schema.COLUMNS)
