"""Chapter Table 12.2: its study at the scaled-down default (runs or reuses it), then the table.

Run: `.venv/bin/python analysis/table12_2.py` (the README lists its wall time here). Finished runs
(in runs/, with the shared stages in runs/store) are reused, not recomputed.
"""

from pathlib import Path

import lmpflow

for path in lmpflow.reproduce("table12_2", Path(__file__).resolve().parent / "out"):
    print(path)
    if path.suffix == ".md":
        print(path.read_text())
