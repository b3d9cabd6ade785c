"""Chapter Figure 12.6: its study at the scaled-down default (runs or reuses it), then the figure.

Run: `.venv/bin/python analysis/fig12_6.py` (the README lists its wall time here). Finished runs in
runs/gamma_t (and the shared prepare stages in runs/store) are reused, not recomputed.
"""

from pathlib import Path

import lmpflow
from lmpflow.report import PARAMETER_FIGURES, figure_parameter

OUT = Path(__file__).resolve().parent / "out"
OUT.mkdir(exist_ok=True)
runs = lmpflow.study("gamma_t")
key, fmt = PARAMETER_FIGURES["fig12_6"]
print(figure_parameter(runs, key, fmt, OUT / "fig12_6.png", zoom=False))
