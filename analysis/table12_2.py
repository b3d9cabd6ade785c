"""Chapter Table 12.2: its study at the scaled-down default (runs or reuses it), then the table.

Run: `.venv/bin/python analysis/table12_2.py` (the README lists its wall time here). Finished runs in
runs/friction (and the shared prepare stages in runs/store) are reused, not recomputed.
"""

from pathlib import Path

import lmpflow
from lmpflow.report import write_table

OUT = Path(__file__).resolve().parent / "out"
OUT.mkdir(exist_ok=True)
runs = lmpflow.study("friction")
paths = write_table(runs, OUT)
print(*paths, sep="\n")
print(paths[1].read_text())
