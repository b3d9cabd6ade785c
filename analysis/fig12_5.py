"""Chapter Figure 12.5: its study at the scaled-down default (runs or reuses it), then the figure.

Run: `.venv/bin/python analysis/fig12_5.py` (the README lists its wall time here). Finished runs
(in runs/, with the shared stages in runs/store) are reused, not recomputed.
"""

from pathlib import Path

import lmpflow

for path in lmpflow.reproduce("fig12_5", Path(__file__).resolve().parent / "out"):
    print(path)
