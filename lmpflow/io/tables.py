"""Tables on disk: CSV or Parquet, written atomically (``--format csv|parquet``).

Parquet keeps the dtypes (int steps, float64 values bit for bit, strings) and is what pandas,
polars and DuckDB users read fastest; it is written by pyarrow, pandas' own Parquet engine.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the CLI imports FORMATS: it starts without pandas
    from collections.abc import Callable

    import pandas as pd

FORMATS = ("csv", "parquet")


def write_table(df: "pd.DataFrame", stem: str | Path, fmt: str = "csv") -> Path:
    """Write ``df`` (without its index) to ``stem.<fmt>`` through a temp file of this process
    and a rename, so a killed writer leaves the old file or none; returns the path."""
    if fmt not in FORMATS:
        raise ValueError(f"format = {fmt!r}: allowed {', '.join(FORMATS)}")
    stem = Path(stem)
    path = stem.with_name(f"{stem.name}.{fmt}")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        if fmt == "csv":
            df.to_csv(tmp, index=False)
        else:
            # object columns of mixed None/str (flags) are stored as strings
            df.to_parquet(tmp, index=False, engine="pyarrow")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def emit(text: str, append: str | Path | None = None) -> None:
    """A report section: printed, or appended to the Markdown file ``append`` (a blank line
    before it), as ``make bench`` builds BENCHMARKS.md."""
    if append is None:
        print(text)
        return
    with open(append, "a") as f:
        f.write("\n" + text.rstrip("\n") + "\n")


def section_cli(doc: str, build: "Callable[[Path], str]", out: str = "runs/speed") -> None:
    """The command line of a ``make bench`` section script: ``--out DIR`` (its runs, reused),
    ``--append FILE``; prints or appends ``build(DIR)`` (:func:`emit`)."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(out))
    ap.add_argument("--append", type=Path, default=None)
    args = ap.parse_args()
    emit(build(args.out), args.append)
