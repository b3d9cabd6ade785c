"""Tables on disk: CSV or Parquet, written atomically (``--format csv|parquet``), and the
cells of the tables people read (:func:`plus_minus`, :func:`seed_note`).

Parquet keeps the dtypes (int steps, float64 values bit for bit, strings) and is what pandas,
polars and DuckDB users read fastest; it is written by pyarrow, pandas' own Parquet engine.
"""

from __future__ import annotations

import math
import os
from collections.abc import Hashable, Iterable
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


def plus_minus(value: float | None, err: float | None, digits: int, flag: str | None = None
               ) -> str:
    """``value ± err`` to the error's precision: its first significant digit, two where
    that digit is 1 or 2 (``4.6 ± 1.1``, ``0.6613 ± 0.0003``); ``digits`` decimals where the
    error is unknown. A failed value is "–" with its reason, never "0.00 ± 0.00": "–" for
    no value or a value that is not finite ("– (the flag)" where a flag says why), and for a
    flagged value whose error is 0 or not finite (a failed fit's zeros are not a result)."""
    if value is None or not math.isfinite(value):
        return f"– ({flag})" if flag else "–"
    if err is not None and math.isfinite(err) and err > 0:
        first = float(f"{err:.1e}")  # the error to two significant digits decides
        d = -math.floor(math.log10(first)) + (1 if f"{first:.1e}"[0] in "12" else 0)
        d = min(d, digits + 3)  # an error far below the value's digits: shown as a bound
        if round(err, d) == 0:
            return f"{value:.{d}f} ± <{10.0 ** -d:g}"
        if d < 0:  # an error of tens or more: the value rounded to it too
            return f"{round(value, d):.0f} ± {round(err, d):.0f}"
        return f"{value:.{d}f} ± {err:.{d}f}"
    if flag:
        return f"– ({flag})"
    return f"{value:.{digits}f}"


def seed_note(runs: Iterable[tuple[Hashable, int]]) -> str:
    """How many seeds (packings) a study ran per parameter point, from its runs' ``(point,
    seed)`` pairs: "3 seeds per point (1, 2, 3)", or for one seed a warning that each number's
    error bar is its run's fit, not the spread between packings."""
    seeds: dict[Hashable, set[int]] = {}
    for point, seed in runs:
        seeds.setdefault(point, set()).add(int(seed))
    if not seeds:
        return "no runs"
    counts = sorted({len(v) for v in seeds.values()})
    every = sorted(set().union(*seeds.values()))
    shown = ", ".join(map(str, every[:8])) + (", ..." if len(every) > 8 else "")
    n = (f"{counts[0]}" if len(counts) == 1 else f"{counts[0]}-{counts[-1]}")
    text = (f"{n} seed{'s' * (counts[-1] != 1)} per point "
            f"(particles.seed {shown}; {len(seeds)} point{'s' * (len(seeds) != 1)})")
    if counts[0] == 1:
        text += (": a point's ± is its own run's fit error, not the spread between packings "
                 "(seeds), often several times larger; an axis \"particles.seed\" measures it")
    return text


def plus_minus_noise(value: float | None, err: float | None, noise: float | None,
                     digits: int, flag: str | None = None, n: int | None = None) -> str:
    """A single run's cell with its realisation noise: ``value ± total`` with total =
    sqrt(err^2 + noise^2) and, after it, both parts ("fit 0.0004, seeds 0.0019 at N =
    1000"); without a measured noise the fit's ± alone, saying that the spread between
    packings is not in it. A failed value is :func:`plus_minus`'s "–" with its reason; a value
    without its fit error (None or NaN) gets no total, saying so (the noise alone is not the
    value's uncertainty)."""
    if value is None or not math.isfinite(value) or (flag and not (err and err > 0)):
        return plus_minus(value, err, digits, flag)
    at = f" at N = {n}" if n is not None else ""
    if err is None or not math.isfinite(err):
        return f"{plus_minus(value, None, digits)} (no total: fit error missing)"
    fit = err
    if noise is None or not math.isfinite(noise):
        return f"{plus_minus(value, err, digits)} (fit only; seed noise not measured{at})"
    total = math.hypot(fit, noise)
    cell = plus_minus(value, total, digits)
    short = plus_minus(0.0, fit, digits).split(" ± ")[-1] if fit > 0 else "0"
    seeds = plus_minus(0.0, noise, digits).split(" ± ")[-1] if noise > 0 else "0"
    return f"{cell} (fit {short}, seeds {seeds}{at})"
