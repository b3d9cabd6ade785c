"""Chapter Figure 12.6 into docs/fig12_6.png, from the shipped study 'gamma_t' at the
scaled-down default (inputs/sweeps/gamma_t.toml;
`lmpflow sweep gamma_t --dry-run` gives its CPU cost).

Run from the repository's root: `.venv/bin/python analysis/fig12_6.py [OUT_DIR]` (default
docs/). Finished runs (runs/gamma_t, the shared stages in runs/store) are reused, not
recomputed: with the study done, this only reads its results and draws (seconds);
without it, it runs the study first.
"""

import sys
from pathlib import Path

import lmpflow

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "docs"
for path in lmpflow.reproduce("fig12_6", out):
    print(path)
