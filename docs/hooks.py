"""MkDocs hooks of the documentation site (``mkdocs.yml``: ``hooks: [docs/hooks.py]``).

- Before the build, the reference pages are written from the code (``docs/gen_reference.py``);
  a committed page that differed is reported as a warning, which fails ``--strict``.
- The site's home page is the repository's ``README.md``; ``BENCHMARKS.md``,
  ``RELIABILITY.md`` and ``CHANGELOG.md`` are pages under ``repo/``.
- A page links a repository file outside ``docs/guide`` by its path relative to the page, as
  on the repository's web view (``../../BENCHMARKS.md``, ``../fig12_3.png``): the file is put
  on the site under ``repo/`` and the link rewritten to it. A link to a file that does not
  exist, or outside the repository, is a warning (so ``--strict`` fails on it).
- ``reference/modules.md`` (every module and its docstring) is written on the site only.
- A linked notebook (``../../notebooks/quickstart.ipynb``, which the repository's web view
  renders) becomes a page with its stored outputs (``docs/notebook_page.py``).
"""

from __future__ import annotations

import importlib.util
import logging
import posixpath
import re
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files, InclusionLevel

log = logging.getLogger("mkdocs.hooks.lmpflow")
ROOT = Path(__file__).resolve().parent.parent
MOUNTED = {"README.md": "index.md", "BENCHMARKS.md": "repo/BENCHMARKS.md",
           "RELIABILITY.md": "repo/RELIABILITY.md", "CHANGELOG.md": "repo/CHANGELOG.md"}
LINK = re.compile(r"(!?\[[^\]\n]*\]\()([^)\s]+)((?:\s+\"[^\"]*\")?\))")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def _docs_module(name: str) -> Any:
    spec = importlib.util.spec_from_file_location(name, ROOT / "docs" / f"{name}.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


SOURCES: dict[str, Path] = {}
"""Generated pages' repository files by their site path (for the links inside them)."""


def on_pre_build(config: Any) -> None:
    for path in _docs_module("gen_reference").write():
        log.warning(f"{path.relative_to(ROOT)} was stale (the code's fields or columns "
                    "changed): rewritten; commit it")


def links(text: str) -> list[str]:
    """Relative link targets of a Markdown text, outside fenced code."""
    text = FENCE.sub("", text)
    out = []
    for m in LINK.finditer(text):
        target = m.group(2)
        if not re.match(r"^([a-z][a-z0-9+.-]*:|#|/)", target):
            out.append(target)
    return out


def site_uri(real: Path, docs_dir: Path) -> str | None:
    """Where a repository file is on the site; None outside the repository."""
    if real.is_relative_to(docs_dir):
        return real.relative_to(docs_dir).as_posix()
    rel = real.relative_to(ROOT).as_posix() if real.is_relative_to(ROOT) else None
    if rel is not None and real.suffix == ".ipynb":
        rel = rel.removesuffix(".ipynb") + ".md"
    return None if rel is None else MOUNTED.get(rel, f"repo/{rel}")


def _target(page_src: Path, link: str) -> Path:
    path = link.split("#", 1)[0]
    return (page_src.parent / path).resolve() if path else page_src


def on_files(files: Files, config: Any) -> Files:
    docs_dir = Path(config["docs_dir"]).resolve()
    queue = [Path(f.abs_src_path) for f in files.documentation_pages() if f.abs_src_path]
    for rel, uri in MOUNTED.items():
        files.append(File.generated(config, uri, abs_src_path=str(ROOT / rel)))
        queue.append(ROOT / rel)
    files.append(File.generated(config, "reference/modules.md",
                                content=_docs_module("gen_reference").modules_reference()))
    SOURCES["reference/modules.md"] = docs_dir / "reference" / "modules.md"  # links from there
    seen = set(queue)
    notebook = _docs_module("notebook_page")
    while queue:
        src = queue.pop()
        if src.suffix == ".ipynb":
            text, images = notebook.render_file(src)
            page = site_uri(src, docs_dir)
            assert page is not None
            files.append(File.generated(config, page, content=text,
                                        inclusion=InclusionLevel.NOT_IN_NAV))
            SOURCES[page] = src
            for name, data in images.items():
                files.append(File.generated(config, posixpath.join(posixpath.dirname(page),
                                                                   name), content=data))
        else:
            text, images = src.read_text(encoding="utf-8"), {}
        for link in links(text):
            if link in images:  # a notebook's figure, written beside its page
                continue
            real = _target(src, link)
            site = site_uri(real, docs_dir)
            if site is None:
                log.warning(f"{src.relative_to(ROOT)}: link {link!r} leaves the repository")
            elif not real.is_file():
                log.warning(f"{src.relative_to(ROOT)}: link {link!r}: no such file {real}")
            elif real not in seen and not real.is_relative_to(docs_dir):
                seen.add(real)
                if real.suffix == ".ipynb":
                    queue.append(real)
                    continue
                files.append(File.generated(config, site, abs_src_path=str(real),
                                            inclusion=InclusionLevel.NOT_IN_NAV))
                if real.suffix == ".md":
                    queue.append(real)
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, files: Files) -> str:
    docs_dir = Path(config["docs_dir"]).resolve()
    src = SOURCES.get(page.file.src_uri) or (
        Path(page.file.abs_src_path) if page.file.abs_src_path else None)
    if src is None:
        return markdown
    here = posixpath.dirname(page.file.src_uri)

    def rewrite(m: re.Match[str]) -> str:
        link = m.group(2)
        if re.match(r"^([a-z][a-z0-9+.-]*:|#|/)", link):
            return m.group(0)
        real = _target(src, link)
        uri = site_uri(real, docs_dir)
        if uri is None or not real.is_file():
            return m.group(0)  # reported by on_files
        anchor = "#" + link.split("#", 1)[1] if "#" in link else ""
        new = posixpath.relpath(uri, here or ".") if link.split("#", 1)[0] else ""
        return f"{m.group(1)}{new}{anchor}{m.group(3)}"

    pieces, last = [], 0
    for fence in FENCE.finditer(markdown):  # links inside fenced code stay as written
        pieces.append(LINK.sub(rewrite, markdown[last:fence.start()]))
        pieces.append(fence.group(0))
        last = fence.end()
    pieces.append(LINK.sub(rewrite, markdown[last:]))
    return "".join(pieces)
