"""Large requests are estimated before work (reliability issue, third round, item 6).

The step count is checked against its closed form, the disk estimate against the files a real
run writes, and ``lmpflow info`` / ``lmpflow run`` against the requests the issue names
(N = 5e6; a window of ~1e10 steps; ``sample_every = 1`` on a 1e8-step stage). Cases are
recorded for RELIABILITY.md.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fault_log import record

from lmpflow.io import store
from lmpflow.model import config, estimate
from lmpflow.simulate import runner

BIN = Path(sys.executable).parent


def test_steps_of_a_compression_are_its_closed_form():
    raw = {"particles": {"n": 10}, "integration": {"dt": 0.002},
           "stages": [{"type": "generate", "phi": 0.1},
                      {"type": "compress", "strain_rate": 1e-4, "until_phi": 0.6},
                      {"type": "relax", "max_steps": 777}]}
    steps, _ = estimate.stage_steps(raw)
    assert steps == pytest.approx(math.log(0.6 / 0.1) / (1e-4 * 0.002) + 777, rel=1e-12)


def _adaptive_unloading(**keys: float) -> dict:
    return {"particles": {"n": 10}, "integration": {"dt": 0.004},
            "material": {"kn": 1e5, "density": 2000.0},
            "stages": [{"type": "generate", "phi": 0.1},
                       {"type": "compress", "strain_rate": 1e-3, "until_phi": 0.69},
                       {"type": "decompress", "name": "u", "strain_rate": 1e-12,
                        "max_inertial": 1e-3, "max_rate": 1.0, "until_p": 1e-7, **keys}]}


def _exact_unloading(i_max: float, lo: float, hi: float) -> float:
    """The steps of an unclipped adaptive rate rate = I sqrt(p k_n/(d rho))/d, at the model's
    p = 0.45 (phi - 0.64), d = 2, by scipy's quadrature: S = int dphi/(phi rate dt)."""
    from scipy.integrate import quad

    def inverse_rate(phi: float) -> float:
        p = 0.45 * (phi - 0.64)
        return 1.0 / (phi * i_max * math.sqrt(p * 1e5 / (2 * 2000.0)) / 2 * 0.004)

    return quad(inverse_rate, lo, hi, limit=200, points=[0.64 + 1e-7 / 0.45])[0]


def test_steps_of_an_adaptive_unloading_are_its_integral():
    """An adaptive decompression from phi = 0.69 to p = 1e-7 (the trial's finding: it was
    counted at half its max_rate, so the presets fast and balanced estimated the same): the
    estimate is the integral of dphi/(phi rate(p) dt) along the model's p(phi), within the
    rate grid's rounding down (at most 2^(1/4) slower), and the slow bound below slow_below_p
    multiplies the steps spent there by max_inertial/slow_max_inertial."""
    base = _adaptive_unloading()
    comp = math.log(0.69 / 0.1) / (1e-3 * 0.004)
    lo, hi, mid = 0.64 + 1e-7 / 0.45, 0.69, 0.64 + 2e-3 / 0.45
    exact = _exact_unloading(1e-3, lo, hi)
    got = estimate.stage_steps(base)[0] - comp
    assert exact <= got <= 2 ** 0.25 * exact * 1.001, (got, exact)
    slow = estimate.stage_steps(_adaptive_unloading(slow_below_p=2e-3,
                                                    slow_max_inertial=1e-4))[0] - comp
    exact_slow = _exact_unloading(1e-3, mid, hi) + _exact_unloading(1e-4, lo, mid)
    assert exact_slow <= slow <= 2 ** 0.25 * exact_slow * 1.001, (slow, exact_slow)
    # the part below p = 2e-3 costs 10x: 9x its steps at the fast bound more
    assert slow - got == pytest.approx(9 * _exact_unloading(1e-3, lo, mid), rel=0.2)
    capped = _adaptive_unloading()
    capped["stages"][-1].update(strain_rate=1e-6, max_rate=2e-6)  # clipped to [1e-6, 2e-6]
    steps = estimate.stage_steps(capped)[0] - comp
    assert math.log(hi / lo) / (2e-6 * 0.004) <= steps <= math.log(hi / lo) / (1e-6 * 0.004)


def test_an_unloading_from_a_restart_file_is_estimated_from_its_own_jamming_point():
    """A decompression from a restart file (a frictional packing jams below 0.64): the model
    takes phi_J = phi0 - p0/0.45 from the file's phi and p, so the estimate is the same as
    for the demo's packing at the same pressure, and continuous in phi0 where p0 is unknown
    (it jumped 4000x below phi = 0.64: review finding)."""
    raw = {"particles": {"n": 10}, "material": {"kn": 1e5, "density": 2000.0},
           "stages": [{"type": "restart", "name": "r", "path": "x.restart"},
                      {"type": "decompress", "name": "u", "strain_rate": 1e-8,
                       "max_inertial": 1e-3, "max_rate": 1e-4, "slow_below_p": 2e-3,
                       "slow_max_inertial": 3e-5, "until_p": 1e-7}]}
    demo = estimate.stage_steps(raw, 0.64 + 0.022 / 0.45, 0.022)[0]
    low = estimate.stage_steps(raw, 0.60 + 0.022 / 0.45, 0.022)[0]
    # the same p path; only dphi/phi differs: steps scale as 1/phi
    assert low / demo == pytest.approx((0.64 + 0.022 / 0.45) / (0.60 + 0.022 / 0.45), rel=0.01)
    unknown = [estimate.stage_steps(raw, phi0)[0] for phi0 in (0.60, 0.62, 0.639, 0.641, 0.70)]
    assert max(unknown) / min(unknown) < 1.3, unknown


def test_disk_estimate_bounds_what_a_real_run_writes(tmp_path):
    """A run with snapshots: the estimate is at least what it wrote (series, snapshots and
    checkpoints; it is meant as an upper bound) and within 5x of it."""
    raw = {"name": "est", "particles": {"n": 300, "seed": 2},
           "output": {"sample_every": 200, "contacts_every": 1000, "checkpoint_every": 4000},
           "stages": [{"type": "generate", "phi": 0.3},
                      {"type": "compress", "name": "c", "strain_rate": 3e-2,
                       "until_phi": 0.68},
                      {"type": "checkpoint", "name": "dense"}]}
    scene = config.from_dict(raw)
    est = estimate.estimate(scene.to_dict())
    out = tmp_path / "run"
    runner.run(scene, out, progress=False)
    wrote = (out / "observables.h5").stat().st_size + sum(
        f.stat().st_size for f in (out / "checkpoints").glob("*.restart")
        if not f.name.startswith("last."))  # last.* are hard links to a generation
    steps = json.loads((out / "state.json").read_text())["steps_run"]
    assert est.steps == pytest.approx(steps, rel=0.01)
    assert wrote <= est.disk_bytes <= 5 * wrote, (wrote, est.disk_bytes)
    assert len(store.read_snapshots(out, ())) == pytest.approx(est.steps / 1000, abs=1)


def test_the_estimate_warns_past_each_threshold():
    day = estimate.Estimate(n=10, steps=1e12, wall_seconds=2 * 86400, memory_bytes=1e8,
                            disk_bytes=1e6)
    assert [w.split()[0] for w in day.warnings()] == ["about"]
    big = estimate.Estimate(n=10, steps=1, wall_seconds=1, memory_bytes=30e9, disk_bytes=5e9)
    assert big.warnings() == []                       # nothing known of the machine
    assert "memory" in big.warnings(ram=24e9)[0]
    assert "free" in big.warnings(free_disk=1e9)[0]
    assert estimate.duration(90) == "90 s" and estimate.duration(3 * 86400) == "3 d"
    assert estimate.size(18.2e9) == "18.2 GB"


def _info(*sets: str) -> str:
    args = [str(BIN / "lmpflow"), "info", "default"]
    for s in sets:
        args += ["--set", s]
    done = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.mark.parametrize("sets, expect", [
    (("particles.n=5000000",), ["18 d", "memory ~22.7 GB"]),
    (("stages.window.strain_rate=3e-10",), ["e+10 steps", "d of one core"]),
    (("output.sample_every=1", "stages.window.strain_rate=3e-8"), ["GB", "sample_every"]),
])
def test_info_prints_the_estimate_and_its_warnings(sets, expect):
    text = _info(*sets)
    line = next(t for t in text.splitlines() if t.startswith("estimate"))
    warnings = [t for t in text.splitlines() if t.startswith("warning")]
    for e in expect:
        assert e in line or any(e in w for w in warnings), text
    assert warnings, text
    record("large requests", f"lmpflow info default --set {' '.join(sets)}", "clear",
           estimate=line)


def test_run_prints_the_estimate_before_any_work_and_a_signal_ends_the_gas(tmp_path):
    """``lmpflow run`` of N = 5e6: the estimate and its warnings come first (before the
    minutes of the gas); SIGTERM meanwhile ends it at once, exit 143, nothing left."""
    out = tmp_path / "big"
    proc = subprocess.Popen([str(BIN / "lmpflow"), "run", "default", "--set",
                             "particles.n=5000000", "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stderr.readline()
    assert first.startswith("lmpflow: estimate: ~"), first
    second = proc.stderr.readline()
    assert second.startswith("lmpflow: warning: about"), second
    time.sleep(1.0)  # into run(): its handlers are in place within milliseconds
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "interrupted by SIGTERM before its first step" in err, err
    assert "Traceback" not in err
    assert not out.exists()
    record("large requests", "lmpflow run default --set particles.n=5000000: estimate first, "
           "then SIGTERM during the gas", "clear")


def test_a_scene_from_a_restart_is_estimated_from_its_phi():
    """A scene whose first stage is a restart: its compression is counted from the restart's
    phi when the caller knows it, and flagged as a guess when not (it was 0 steps)."""
    raw = {"particles": {"n": 10**5},
           "stages": [{"type": "restart", "path": "x.restart"},
                      {"type": "compress", "strain_rate": 1e-7, "until_phi": 0.70}]}
    known = estimate.estimate(raw, phi0=0.64)
    assert known.steps == pytest.approx(math.log(0.70 / 0.64) / (1e-7 * 0.0037), rel=1e-12)
    assert not known.start_unknown
    guess = estimate.estimate(raw)
    assert guess.steps == pytest.approx(known.steps) and guess.start_unknown
    assert "unknown" in guess.warnings()[0]


def test_info_checks_a_restart_file_as_run_does(tmp_path):
    """``lmpflow info`` of a scene that restarts from a missing file ends with one line
    naming the key and exit 2, as ``run`` would, instead of printing a cost for a scene
    that cannot run."""
    scene = tmp_path / "s.toml"
    scene.write_text('[[stages]]\ntype = "restart"\nname = "r"\npath = "'
                     + str(tmp_path / "gone.restart") + '"\n\n[[stages]]\ntype = "relax"\n'
                     'name = "x"\nmax_steps = 10\n')
    done = subprocess.run([str(BIN / "lmpflow"), "info", str(scene)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2, done.stdout
    assert "stages.r.path" in done.stderr and "no such file" in done.stderr
    assert "estimate" not in done.stdout
