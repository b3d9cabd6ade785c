"""Chapter Figure 12.4 into docs/fig12_4.png, from the shipped study 'kt' at the
scaled-down default (inputs/sweeps/kt.toml;
`lmpflow sweep kt --dry-run` gives its CPU cost).

Run from the repository's root: `.venv/bin/python analysis/fig12_4.py [OUT_DIR]` (default
docs/). Finished runs (runs/kt, the shared stages in runs/store) are reused, not
recomputed: with the study done, this only reads its results and draws (seconds);
without it, it runs the study first. With `--finished` it runs nothing and draws the
branches that have finished (a panel per mu that has any; the others are named).

The drawn figure is checked with :func:`lmpflow.figures.check.problems` before it is
saved; the script exits with status 1 and lists them if it has any.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import lmpflow
from lmpflow.figures import check, style
from lmpflow.figures.chapter import draw
from lmpflow.post.analysis import analyse_run
from lmpflow.studies import sweep

ROOT = Path(__file__).resolve().parents[1]
found: list[str] = []
_save = style.save


def _checked_save(fig: Any, path: str | Path, **kw: Any) -> Path:
    """style.save, after listing the figure's problems (chapter.draw does not return it)."""
    found.extend(check.problems(fig))
    return _save(fig, path, **kw)


def finished_analyses(out: Path) -> list:
    """The analysed finished branches of the kt sweep at ``out`` (nothing is run)."""
    sw = sweep.expand(sweep.load_spec(ROOT / "inputs" / "sweeps" / "kt.toml"), out)
    done = [sw.jobs[j] for j in sw.leaves if sw.jobs[j].status == "cached"]
    left = [sw.jobs[j].params for j in sw.leaves if sw.jobs[j].status != "cached"]
    if left:
        print(f"{len(left)} branch(es) not finished, left out: " + "; ".join(
            ", ".join(f"{k.split('.')[-1]} = {v:g}" for k, v in p.items()) for p in left))
    return [analyse_run(j.folder) for j in done]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out_dir", nargs="?", type=Path, default=ROOT / "docs")
    ap.add_argument("--finished", action="store_true",
                    help="draw the finished branches of runs/kt only; run nothing")
    args = ap.parse_args()
    style.save = _checked_save
    try:
        if args.finished:
            analyses = finished_analyses(ROOT / "runs" / "kt")
            if not analyses:
                sys.exit("no finished branch in runs/kt: run the sweep first")
            args.out_dir.mkdir(parents=True, exist_ok=True)
            paths = [draw("fig12_4", analyses, args.out_dir / "fig12_4.png")]
        else:
            paths = lmpflow.reproduce("fig12_4", args.out_dir)
    finally:
        style.save = _save
    for path in paths:
        print(path)
    if found:
        print("figure problems:\n  " + "\n  ".join(found))
        sys.exit(1)
    print("figure checks: none of lmpflow.figures.check's problems")


if __name__ == "__main__":
    main()
