"""Chapter Figure 12.2: its study at the scaled-down default (runs or reuses it), then the figure.

Run: `.venv/bin/python analysis/fig12_2.py` (the README lists its wall time here). Finished runs in
runs/friction (and the shared prepare stages in runs/store) are reused, not recomputed.
"""

from pathlib import Path

import lmpflow
from lmpflow.report import figure_12_2

OUT = Path(__file__).resolve().parent / "out"
OUT.mkdir(exist_ok=True)
runs = lmpflow.study("friction")
print(figure_12_2(runs, OUT / "fig12_2.png"))
