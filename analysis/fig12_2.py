"""Chapter Figure 12.2 into docs/fig12_2.png, from the shipped study 'friction' at the
scaled-down default (inputs/sweeps/friction.toml;
`lmpflow sweep friction --dry-run` gives its CPU cost).

Run from the repository's root: `.venv/bin/python analysis/fig12_2.py [OUT_DIR]` (default
docs/). Finished runs (runs/friction, the shared stages in runs/store) are reused, not
recomputed: with the study done, this only reads its results and draws (seconds);
without it, it runs the study first.
"""

import sys
from pathlib import Path

import lmpflow

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "docs"
for path in lmpflow.reproduce("fig12_2", out):
    print(path)
