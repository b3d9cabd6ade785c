"""The step estimate against the steps a run takes: the shipped ``default`` scene with each
preset (their adaptive unloadings differ only in the inertial bound next to p = 0), run for
real at small N (the stages to a phi are N-independent; those to a pressure follow the
packing's p(phi), which moves with N, the seed and mu by about a percent in phi: one seed
and one mu measured here).

    .venv/bin/python analysis/estimate_steps.py          # ~2 min: benchmarks/resources/steps.*
    .venv/bin/python analysis/estimate_steps.py --n 1000 # at another N

The estimate is :func:`lmpflow.model.estimate.estimate` as ``lmpflow info`` prints it; the
steps are ``steps_run`` of the finished run's ``state.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

from lmpflow.cli.common import load_scene
from lmpflow.model import estimate

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "resources"
PRESETS = (None, "fast", "balanced", "accurate")


def measure(n: int, preset: str | None, work: Path) -> dict[str, object]:
    sets = (f"particles.n={n}",)
    scene = load_scene("default", sets, preset)
    est = estimate.estimate(scene.to_dict()).steps
    out = work / (preset or "none")
    cmd = [sys.executable, "-m", "lmpflow", "run", "default", "--set", sets[0], "--out",
           str(out), "--no-progress", *(("--preset", preset) if preset else ())]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr}")
    steps = json.loads((out / "state.json").read_text())["steps_run"]
    return {"preset": preset or "(none)", "n": n, "estimate": est, "steps": steps,
            "ratio": est / steps}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [measure(args.n, p, Path(tmp)) for p in PRESETS]
    df = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    df.to_csv(OUT / "steps.csv", index=False)
    lines = ["## The step estimate against real runs (`lmpflow info` before `lmpflow run`)", "",
             f"`.venv/bin/python analysis/estimate_steps.py --n {args.n}`: the `default` scene "
             f"at N = {args.n} with each preset, the estimate (`lmpflow.model.estimate`, an "
             "adaptive rate integrated along the model's p(phi) = 0.45 (phi - 0.64)) against "
             "`steps_run` of the finished run.", "",
             "| preset | estimated steps | steps run | estimate / run |", "|---|---|---|---|"]
    lines += [f"| {r['preset']} | {r['estimate']:.3g} | {r['steps']} | {r['ratio']:.2f} |"
              for r in rows]
    (OUT / "steps.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
