"""The event-located multi-rate window (issue 28, item 1): plan, splice, check, config errors,
and the restart-before-event logic through LAMMPS on a small packing."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lmpflow.errors import ConfigError
from lmpflow.post import splice as sp
from lmpflow.post import transitions as tr
from lmpflow.studies import multirate as mr

# --------------------------------------------------------------------------------------------
# The plan on synthetic events


def points(n: int = 11, lo: float = 0.0, hi: float = 0.01) -> list[sp.Point]:
    return [sp.Point(f"c{i:02d}", lo + (hi - lo) * i / (n - 1), 0.022 + 0.004 * i / (n - 1))
            for i in range(n)]


def test_plan_restarts_before_the_forgetting_span():
    pts = points()  # every 1e-3 in strain
    ev = [sp.Event(0, 0.0055, 0.0060, 0.024)]
    segs = sp.plan(pts, ev, (0.0, 0.01), forget=1.2e-3, after=5e-4)
    (s,) = segs
    # latest checkpoint at or before 0.0055 - 0.0012 = 0.0043: c04 (0.004), not c05 (0.005)
    assert s.start == "c04" and s.strain_start == pytest.approx(0.004)
    assert s.strain_stop == pytest.approx(0.0065)
    assert s.events == (0,) and not s.fresh
    # an event the target rate may see earlier (lead): the forgetting span before that
    (s,) = sp.plan(pts, [sp.Event(0, 0.0055, 0.006, 0.024, strain_lead=0.0045)], (0.0, 0.01),
                   1.2e-3, 5e-4)
    assert s.start == "c03"
    # an event too close to the window's start: from the start, which needs no forgetting
    (s,) = sp.plan(pts, [sp.Event(0, 0.0008, 0.001, 0.0223)], (0.0, 0.01), 1.2e-3, 5e-4)
    assert s.start == "c00" and s.fresh
    # the end is capped at the window's end
    (s,) = sp.plan(pts, [sp.Event(0, 0.009, 0.0098, 0.0258)], (0.0, 0.01), 1e-3, 1e-3)
    assert s.strain_stop == pytest.approx(0.01)


def test_plan_merges_overlapping_segments_and_places_baselines():
    pts = points()
    ev = [sp.Event(0, 0.0030, 0.0034, 0.023), sp.Event(1, 0.0042, 0.0045, 0.0237),
          sp.Event(2, 0.0090, 0.0092, 0.0256)]
    segs = sp.plan(pts, ev, (0.0, 0.01), forget=1e-3, after=5e-4, baseline_count=1,
                   baseline_strain=1e-3)
    events = [s for s in segs if s.kind == "event"]
    # events 0 and 1 overlap (c02 -> 0.0039 and c03 -> 0.0050): one run from c02
    assert [(s.start, s.events) for s in events] == [("c02", (0, 1)), ("c08", (2,))]
    assert events[0].strain_stop == pytest.approx(0.0050)
    (b,) = [s for s in segs if s.kind == "baseline"]
    # the largest gap is (0.0050, 0.0080): a baseline of forget + 1e-3 from a checkpoint in it
    assert 0.005 - 1e-12 <= b.strain_start and b.strain_stop <= 0.008 + 1e-12
    assert b.strain == pytest.approx(2e-3)
    # no baseline from a checkpoint inside a fast event's decay (to its end at the fast rate)
    slow = [sp.Event(0, 0.0030, 0.0034, 0.023, strain_end_fast=0.0085)]
    (b3,) = [s for s in sp.plan(pts, slow, (0.0, 0.01), 1e-3, 5e-4, 1, 1e-3)
             if s.kind == "baseline"]
    assert b3.strain_stop <= 0.0030 + 1e-12 or b3.strain_start >= 0.0085
    # a baseline run already (the probe) counts, and the next goes in the largest gap left
    (b2,) = [s for s in sp.plan(pts, ev, (0.0, 0.01), 1e-3, 5e-4, 2, 1e-3, given=[b])
             if s.kind == "baseline"]
    assert b2.strain_stop <= 0.0020 + 1e-12 or b2.strain_start >= b.strain_stop - 1e-12
    assert sp.gaps_between([(0.2, 0.5), (0.4, 0.6), (0.8, 0.9)], 0.0, 1.0) == [
        (0.6, 0.8), (0.0, 0.2), (0.9, 1.0)]
    # no two event segments overlap, segment names are deterministic and distinct
    names = [s.name(1e-6) for s in segs]
    assert len(set(names)) == len(names) and names == [s.name(1e-6) for s in sp.plan(
        pts, ev, (0.0, 0.01), 1e-3, 5e-4, 1, 1e-3)]


# --------------------------------------------------------------------------------------------
# The splice on a synthetic recorded series


def _series(e0: float, e1: float, rate: float, level: float, t0: float, de: float,
            drop_from: float | None = None, tau: float = 1.0) -> pd.DataFrame:
    """A window's series: E_k/E_p = level, after a rate drop decaying from drop_from."""
    e = np.arange(e0, e1 + 1e-12, de)
    t = t0 + (e - e0) / rate
    r = np.full(len(e), level)
    if drop_from is not None:
        r = level * (1 + (drop_from / level - 1) * np.exp(-(t - t0) / tau))
    return pd.DataFrame({"step": np.arange(len(e)), "time": t, "strain_v": e,
                         "p": 0.022 + 0.3 * e, "ek_ep": r})


def test_splice_gives_each_sample_its_provenance():
    fast = _series(0.0, 0.01, 1e-5, 1e-6, 0.0, 1e-4)
    seg_e = sp.Segment("event", "c04", 0.004, 0.0065, (0,))
    seg_b = sp.Segment("baseline", "c08", 0.008, 0.0095)
    seg_0 = sp.Segment("baseline", "c00", 0.0, 0.001, fresh=True)
    runs = [sp.Run(s, s.name(1e-6), _series(s.strain_start + 1e-5, s.strain_stop, 1e-6, 1e-8,
                                            400.0 * s.strain_start, 1e-5), 1e-3)
            for s in (seg_e, seg_b, seg_0)]
    out = sp.splice(fast, runs, 1e-6, 1e-5)
    sv, prov, seg = out["strain_v"].to_numpy(), out["provenance"].to_numpy(), out["segment"]
    assert np.all(np.diff(sv) >= 0)
    assert set(prov) == {"target", "transient", "fast"}
    # a fresh segment (from the window's start) is at the target rate from its first sample
    assert np.all(prov[sv <= 0.001 - 1e-9] == "target")
    assert set(seg[sv <= 0.001 - 1e-9]) == {runs[2].name}
    # a segment from a fast checkpoint: transient for its forgetting strain, then target
    inside = (sv > 0.004) & (sv <= 0.0065 - 1e-9)
    assert set(seg[inside]) == {runs[0].name}
    assert np.all(prov[inside & (sv < 0.005 - 1e-9)] == "transient")
    assert np.all(prov[inside & (sv >= 0.005 + 1e-9)] == "target")
    # the baseline segment's measured part is at the target rate
    base = (sv >= 0.009 + 1e-9) & (sv <= 0.0095 - 1e-9)
    assert base.any() and np.all(prov[base] == "target")
    assert np.all(out.loc[base, "rate"] == 1e-6)
    # everything else is the fast pass's, at its rate
    covered = [(0.0, 0.001), (0.004, 0.0065), (0.008, 0.0095)]
    rest = ~np.any([(sv > a) & (sv <= z + 1e-9) for a, z in covered], axis=0)
    assert np.all(prov[rest & (sv > 1e-9)] == "fast")
    assert np.all(out.loc[prov == "fast", "rate"] == 1e-5)
    # the target-rate time: t0 + strain / target rate for every sample
    np.testing.assert_allclose(out["t_target"], sv / 1e-6)
    assert len(sp.target_only(out)) == int(np.sum(prov == "target"))


def test_splice_prefers_the_earlier_target_segment_where_two_overlap():
    fast = _series(0.0, 0.01, 1e-5, 1e-6, 0.0, 1e-4)
    a = sp.Segment("event", "c02", 0.002, 0.006, (0,))
    b = sp.Segment("baseline", "c04", 0.004, 0.007)
    runs = [sp.Run(s, s.name(1e-6), _series(s.strain_start + 1e-5, s.strain_stop, 1e-6, 1e-8,
                                            0.0, 1e-5), 1e-3) for s in (a, b)]
    out = sp.splice(fast, runs, 1e-6, 1e-5)
    mid = out[(out["strain_v"] > 0.0041) & (out["strain_v"] < 0.0059)]
    assert set(mid["segment"]) == {runs[0].name} and set(mid["provenance"]) == {"target"}
    late = out[(out["strain_v"] > 0.0061) & (out["strain_v"] < 0.007 - 1e-9)]
    assert set(late["segment"]) == {runs[1].name} and set(late["provenance"]) == {"target"}
    assert not out.duplicated("strain_v").any()


def test_rate_drop_tau_and_settling():
    s = _series(0.0, 0.002, 1e-6, 1e-8, 0.0, 1e-6, drop_from=1e-6, tau=50.0)
    tau, level = sp.rate_drop_tau(s["time"].to_numpy(), s["ek_ep"].to_numpy())
    assert tau == pytest.approx(50.0, rel=0.05) and level == pytest.approx(1e-8, rel=1e-3)
    # 99 -> 1 (E_k/E_p within 2x of the level): t = tau ln 99, strain = that * rate
    st = sp.settle_strain(s["strain_v"].to_numpy(), s["ek_ep"].to_numpy(), 1e-8, 2.0, smooth=1)
    assert st == pytest.approx(50.0 * math.log(99) * 1e-6, rel=0.05)
    assert math.isnan(sp.rate_drop_tau(np.arange(3.0), np.ones(3))[0])


def _with_event(s: pd.DataFrame, at: float, height: float = 1e3, width: float = 20.0):
    s = s.copy()
    t = s["time"].to_numpy()
    ta = np.interp(at, s["strain_v"], t)
    bump = np.where(t >= ta, height * np.exp(-(t - ta) / width), 0.0)
    s["ek_ep"] = s["ek_ep"] * (1 + bump)
    return s


def test_check_finds_the_event_again_or_flags_it():
    det = tr.Detector(window=51)
    ev = [sp.Event(0, 0.0055, 0.006, 0.022 + 0.3 * 0.0055)]
    seg = sp.Segment("event", "c04", 0.004, 0.008, (0,))
    s = _series(0.004, 0.008, 1e-6, 1e-8, 0.0, 2e-6, drop_from=1e-6, tau=20.0)
    rng = np.random.default_rng(0)
    s["ek_ep"] *= np.exp(0.05 * rng.standard_normal(len(s)))
    good = sp.Run(seg, "seg", _with_event(s, 0.0056), 1e-3)
    checks, flags = sp.check(ev, [good], det, 5e-4, 1e-8)
    assert flags == [] and checks[0].found[0] is not None
    # no event at the target rate: flagged not_found
    _, flags = sp.check(ev, [sp.Run(seg, "seg", s, 1e-3)], det, 5e-4, 1e-8)
    assert [f.kind for f in flags] == ["not_found"]
    # a forgetting span too short for the transient, reaching past the event: unsettled
    _, flags = sp.check(ev, [sp.Run(seg, "seg", _with_event(s, 0.0056), 1e-5)], det, 5e-4,
                        1e-8)
    assert "unsettled" in [f.kind for f in flags]
    long = sp.Run(seg, "seg", _with_event(s, 0.0056), 1.8e-3)
    _, flags = sp.check(ev, [long], det, 5e-4, 1e-8)
    # its onset inside the forgetting span: unsettled, and not seen in the target part
    assert [(f.kind, f.event) for f in flags] == [("unsettled", 0), ("not_found", 0)]
    # an event whose decay reaches the segment's end: found, and flagged truncated
    late = sp.Run(seg, "seg", _with_event(s, 0.0079, width=60.0), 1e-3)
    checks, flags = sp.check([sp.Event(0, 0.0079, 0.008, 0.022 + 0.3 * 0.0079)], [late], det,
                             5e-4, 1e-8)
    assert checks[0].found[0] is not None and [f.kind for f in flags] == ["truncated"]


# --------------------------------------------------------------------------------------------
# Config errors, before any work


def _spec(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "m.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, words", [
    ("target_rate = 1e-6\nfast_facter = 10\n", ["fast_facter", "unknown key"]),
    ("target_rate = -1\n", ["target_rate = -1", "out of range", "gt 0"]),
    ("target_rate = 1e-6\nfast_factor = 1\n", ["fast_factor = 1", "gt 1"]),
    ("target_rate = 1e-6\n[forget]\ntau = 0\n", ["forget.tau = 0", "gt 0"]),
    ("target_rate = 1e-6\n[checkpoints]\ncount = 0\n", ["checkpoints.count = 0", "ge 1"]),
    ("target_rate = 1e-6\n[checkpoints]\nspacing = 'log'\n", ["checkpoints.spacing", "'p'"]),
    ("target_rate = '1e-6'\n", ["target_rate = '1e-6'"]),
    ("fast_factor = 10\n", ["target_rate", "Field required"]),
    ("target_rate = 1e-6\n[baseline]\ncount = -1\n", ["baseline.count = -1"]),
    ("target_rate = 1e-6\n[after_event]\nduration_factor = 0\n",
     ["after_event.duration_factor = 0", "gt 0"]),
    ("target_rate = 1e-6\nlead_time = 0\n", ["lead_time = 0", "gt 0"]),
    ("target_rate = 1e-6\nlead_p = 1e-4\nlead_time = 30.0\n",
     ["multirate: lead_p = 0.0001 and lead_time = 30.0", "give one of them"]),
])
def test_bad_keys_are_named(tmp_path, text, words):
    with pytest.raises(ConfigError) as err:
        mr.load_spec(_spec(tmp_path, text))
    for w in words:
        assert w in str(err.value)


def test_the_lead_in_time_or_in_p(tmp_path):
    """lead_time: that many time units at the fast rate before the fast onset, in strain;
    lead_p (default match_p): the strain where p was that much lower, never past the onset."""
    def strain_of_p(p: float) -> float:  # a linear p(strain): p = 0.022 + 0.3 * strain
        return (p - 0.022) / 0.3

    t = mr.load_spec(_spec(tmp_path, "target_rate = 1e-7\nlead_time = 30.0\n"))
    assert t.fast_rate == 1e-6
    assert t.lead_strain(0.005, 0.0235, strain_of_p) == pytest.approx(0.005 - 30 * 1e-6)
    lp = mr.load_spec(_spec(tmp_path, "target_rate = 1e-7\nlead_p = 1e-4\n"))
    assert lp.lead_strain(0.005, 0.0235, strain_of_p) == pytest.approx((0.0234 - 0.022) / 0.3)
    d = mr.load_spec(_spec(tmp_path, "target_rate = 1e-7\n"))
    assert d.lead_strain(0.005, 0.0235, strain_of_p) == pytest.approx(
        (0.0235 - d.match_p - 0.022) / 0.3)
    # a p(strain) that reaches p - lead only after the onset: the onset itself
    assert lp.lead_strain(0.001, 0.0235, lambda p: 0.002) == 0.001


@pytest.mark.parametrize("text, words", [
    ("window = 'windw'\ntarget_rate = 1e-6\n", ["window = 'windw'", "no such stage"]),
    ("window = 'relax'\ntarget_rate = 1e-6\n", ["window = 'relax'", "compress stage with until_p"]),
    ("window = 'load_max'\ntarget_rate = 1e-6\n", ["until_phi"]),
    ("window = 'unload'\ntarget_rate = 1e-6\n", ["a decompress stage"]),
    ("target_rate = 0.5\nfast_factor = 10\n", ["fast rate 5 is above 1"]),
    ("target_rate = 1e-6\nset = ['particles.n=-5']\n", ["particles.n"]),
    ("target_rate = 1e-6\np_start = 0.03\n", ["p_start = 0.03", "below the window's until_p"]),
])
def test_keys_checked_against_the_scene(tmp_path, text, words):
    spec = mr.load_spec(_spec(tmp_path, text))
    with pytest.raises(ConfigError) as err:
        mr.resolve(spec)
    for w in words:
        assert w in str(err.value)


def test_shipped_spec_and_fast_scene():
    study = mr.resolve(mr.load_spec("default"))
    assert (study.p0, study.p1) == (0.022, 0.026)
    fast = study.fast_scene()
    names = [s.name for s in fast.stages]
    comp, ckpt = study.stage_names()
    assert names[-1] == comp[-1] and "unload" not in names and len(ckpt) == 41
    assert names.index(ckpt[0]) == names.index("window_c00") == study.window_index
    ps = [fast.stage(c).until_p for c in comp]
    assert ps[-1] == pytest.approx(0.026) and np.all(np.diff(ps) > 0)
    assert {fast.stage(c).strain_rate for c in comp} == {1e-5}


# --------------------------------------------------------------------------------------------
# Through LAMMPS: an event of the fast pass found again at the target rate


SCENE = """
name = "mrtest"
base = "default"
[particles]
n = 300
seed = 2
[output]
sample_every = 100
contacts_every = 0
checkpoint_every = 0
[[stages]]
name = "load"
strain_rate = 1e-3
[[stages]]
name = "load_max"
remove = true
[[stages]]
name = "window"
strain_rate = 1e-4
until_p = 0.028
[[stages]]
name = "unload"
remove = true
"""
"""300 spheres, mu = 0.1, seed 2: its window at 1e-4 and at 1e-3 both have one large event,
at p ~ 0.0254 (found when this test was written)."""

STUDY = """
name = "mrtest"
base = "scene.toml"
window = "window"
target_rate = 1e-4
fast_factor = 10
match_p = 5e-4
[checkpoints]
count = 10
[forget]
tau = 0.01
min_strain = 1.5e-3
tau_prior = 10.0
[after_event]
tau = 0
min_strain = 1e-3
[baseline]
count = 0
[detector]
window = 51
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> mr.Outcome:
    d = tmp_path_factory.mktemp("mr")
    (d / "scene.toml").write_text(SCENE)
    (d / "study.toml").write_text(STUDY)
    return mr.run_study(mr.load_spec(d / "study.toml"), d / "out")


def test_event_found_again_at_the_target_rate(study):
    rec = study.record
    assert len(rec["events"]) >= 1
    ev = pd.read_csv(study.out / "events.csv")
    # the fast pass's event restarted from a checkpoint before it, at least the forgetting
    # strain before its onset, is found again at nearly the same p
    big = ev.loc[ev["peak_ratio"].idxmax()]
    assert bool(big["found"])
    assert abs(big["p_onset_target"] - big["p_onset"]) <= 5e-4
    seg = next(s for s in rec["segments"] if s["name"] == big["segment"])
    assert seg["strain_start"] <= big["strain_onset"] - rec["forget_strain"] + 1e-12 or \
        seg["fresh"]
    assert not seg["fresh"]  # restarted from a fast checkpoint, not the window's start
    # the spliced series: the event's samples are at the target rate
    s = pd.read_csv(study.out / "spliced.csv")
    near = s[(s["p"] - big["p_onset_target"]).abs() < 1e-4]
    assert (near["provenance"] == "target").any()
    assert set(s["provenance"]) <= set(sp.PROVENANCES)
    assert (study.out / "window.png").stat().st_size > 0
    json.loads((study.out / mr.RECORD).read_text())
    # what the validation and the claims read: the events at the target rate, matched
    res = mr.read(study.out)
    hit = res.segment_events[res.segment_events["fast_event"] == int(big["index"])]
    assert len(hit) == 1 and abs(hit["p_onset"].iloc[0] - big["p_onset"]) <= 5e-4
    assert np.isfinite(hit["decay_rate_t"].iloc[0]) and hit["peak_ratio"].iloc[0] > 10
    assert len(res.spliced) == len(s)


def test_rerun_reuses_every_run(study, monkeypatch):
    from lmpflow.simulate import runner

    def refuse(*a, **k):
        raise AssertionError("a finished run was run again")

    monkeypatch.setattr(runner, "run", refuse)
    again = mr.run_study(mr.load_spec(study.out.parent / "study.toml"), study.out)
    assert again.record["segments"] == study.record["segments"]
    text = mr.dry_run(mr.load_spec(study.out.parent / "study.toml"), study.out)
    assert "[finished]" in text and "cost:" in text


def test_a_killed_segment_resumes(study, tmp_path):
    """A study killed inside a segment's run (as by SIGKILL: an exception no handler of the
    runner catches) resumes that run from its last checkpoint on the rerun, and ends with
    the same segments and events as the study run in one go."""
    import shutil

    from lmpflow.io import store
    from lmpflow.simulate.hooks import RunHooks

    class Killed(BaseException):
        pass

    for f in ("scene.toml", "study.toml"):
        shutil.copy(study.out.parent / f, tmp_path / f)
    shutil.copytree(study.out / mr.FAST, tmp_path / "out" / mr.FAST)  # the fast pass: reused
    calls = {"n": 0}

    def record(row):  # a segment's row (the hooks reach the segments' runs only)
        calls["n"] += 1
        if calls["n"] == 60:
            raise Killed()

    with pytest.raises(Killed):
        mr.run_study(mr.load_spec(tmp_path / "study.toml"), tmp_path / "out",
                     hooks=RunHooks(after_record=record))
    done = mr.run_study(mr.load_spec(tmp_path / "study.toml"), tmp_path / "out")
    resumed = list((tmp_path / "out" / mr.SEGMENTS).rglob("deck.resume-*.lmp"))
    assert len(resumed) == 1, "the killed segment was not resumed"
    assert [g["name"] for g in done.record["segments"]] == [
        g["name"] for g in study.record["segments"]]
    assert done.record["events"] == study.record["events"]
    assert done.record["found"] == study.record["found"]
    s = store.read_series(resumed[0].parent)
    assert not s.duplicated(["branch", "step"]).any()
    ref = store.read_series(study.out / mr.SEGMENTS / resumed[0].parent.name)
    np.testing.assert_array_equal(s["step"], ref["step"])
    np.testing.assert_allclose(s["phi"], ref["phi"], rtol=0, atol=1e-12)


def test_cli(study, tmp_path):
    from click.testing import CliRunner

    from lmpflow.cli import main

    spec = str(study.out.parent / "study.toml")
    r = CliRunner().invoke(main, ["multirate", spec, "--out", str(study.out), "--dry-run"])
    assert r.exit_code == 0 and "cost:" in r.output and "[finished]" in r.output
    bad = tmp_path / "bad.toml"
    bad.write_text("target_rate = 1e-6\nfast_factor = 0.5\n")
    r = CliRunner().invoke(main, ["multirate", str(bad), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "fast_factor = 0.5" in r.output
    assert not (tmp_path / "o").exists()
    r = CliRunner().invoke(main, ["multirate", "default", "--out", str(tmp_path / "d"),
                                  "--dry-run"])
    assert r.exit_code == 0 and "full window at the target rate" in r.output
    assert not (tmp_path / "d").exists()


# --------------------------------------------------------------------------------------------
# Longer: against the full window at the target rate (make validate)

FULL_SCENE = """
name = "mrfull"
base = "default"
[output]
sample_every = 200
contacts_every = 0
checkpoint_every = 0
[[stages]]
name = "load_max"
remove = true
[[stages]]
name = "window"
strain_rate = 1e-5
[[stages]]
name = "unload"
remove = true
"""
"""The default scene (N = 500, mu = 0.1), its window at 1e-5."""


@pytest.mark.validate
def test_against_the_full_window(tmp_path):
    """Every event of the full window at 1e-5 that lies in a segment's target part is found
    there within match_p, and every fast event found again lies within match_p of a full
    window's event (minutes: the preparation and the full window of 500 spheres)."""
    from lmpflow.io import store
    from lmpflow.model import config
    from lmpflow.simulate import runner

    (tmp_path / "scene.toml").write_text(FULL_SCENE)
    (tmp_path / "study.toml").write_text(
        'name = "v"\nbase = "scene.toml"\ntarget_rate = 1e-5\nfast_factor = 10\n'
        "[checkpoints]\ncount = 20\n[forget]\nmin_strain = 2e-4\n")
    res = mr.run_study(mr.load_spec(tmp_path / "study.toml"), tmp_path / "study")
    full = tmp_path / "full"
    runner.run(config.load(tmp_path / "scene.toml"), full, progress=False)
    s = store.read_series(full)
    s = s[s["stage"] == [x.name for x in config.load(tmp_path / "scene.toml").stages
                         ].index("window")]
    ref = tr.counted(tr.detect(s["ek_ep"].to_numpy(), s["time"].to_numpy(),
                               s["p"].to_numpy()).events)
    out = mr.read(tmp_path / "study")
    for seg in res.record["segments"]:
        lo = np.interp(seg["target_from"], s["strain_v"], s["p"])
        hi = np.interp(seg["strain_stop"], s["strain_v"], s["p"])
        inside = ref[(ref["p_onset"] > lo) & (ref["p_onset"] < hi)]
        got = out.segment_events[out.segment_events["segment"] == seg["name"]]
        for p in inside["p_onset"]:
            assert len(got) and np.min(np.abs(got["p_onset"] - p)) <= 5e-4, (seg["name"], p)
    for _, e in out.events[out.events["found"].astype(bool)].iterrows():
        assert np.min(np.abs(ref["p_onset"] - e["p_onset_target"])) <= 5e-4
