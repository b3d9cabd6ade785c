"""Chapter Figure 12.3: its study at the scaled-down default (runs or reuses it), then the figure.

Run: `.venv/bin/python analysis/fig12_3.py` (the README lists its wall time here). Finished runs in
runs/strain_rate (and the shared prepare stages in runs/store) are reused, not recomputed.
"""

from pathlib import Path

import lmpflow
from lmpflow.report import PARAMETER_FIGURES, figure_parameter

OUT = Path(__file__).resolve().parent / "out"
OUT.mkdir(exist_ok=True)
runs = lmpflow.study("strain_rate")
key, fmt = PARAMETER_FIGURES["fig12_3"]
print(figure_parameter(runs, key, fmt, OUT / "fig12_3.png", zoom=False))
