"""Chapter Figure 12.5: its study at the scaled-down default (runs or reuses it), then the figure.

Run: `.venv/bin/python analysis/fig12_5.py` (the README lists its wall time here). Finished runs in
runs/gamma_n (and the shared prepare stages in runs/store) are reused, not recomputed.
"""

from pathlib import Path

import lmpflow
from lmpflow.report import PARAMETER_FIGURES, figure_parameter

OUT = Path(__file__).resolve().parent / "out"
OUT.mkdir(exist_ok=True)
runs = lmpflow.study("gamma_n")
key, fmt = PARAMETER_FIGURES["fig12_5"]
print(figure_parameter(runs, key, fmt, OUT / "fig12_5.png", zoom=True))
