"""The validation front's estimators (benchmarks/multirate/validate.py, issue 28 item 2):
the baseline samples, the contact changes per event, the one-to-one matching of events, and
a full window's baseline and peak on a synthetic series through the real detector."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks" / "multirate"))

import validate as va  # noqa: E402

from lmpflow.post import transitions as tr  # noqa: E402


def test_baseline_mask_drops_each_event_to_its_end_or_return():
    ev = pd.DataFrame({"onset": [2, 10], "end": [4, 12], "return_index": [6, 11]})
    m = va.baseline_mask(20, ev)
    out = set(np.flatnonzero(~m))
    assert out == {2, 3, 4, 5, 6, 10, 11, 12}


def test_level_stats_are_the_quantiles_of_the_finite_samples():
    x = np.concatenate([np.arange(1.0, 101.0), [np.nan]])
    st = va.level_stats(x, 2 * x)
    assert st["baseline_median"] == pytest.approx(50.5)
    assert st["baseline_q16"] == pytest.approx(np.quantile(np.arange(1.0, 101.0), 0.16))
    assert st["baseline_q84"] == pytest.approx(np.quantile(np.arange(1.0, 101.0), 0.84))
    assert st["ekrot_baseline_median"] == pytest.approx(101.0)
    assert np.isnan(va.level_stats(np.array([np.nan]), np.array([]))["baseline_median"])


def test_contact_changes_count_the_unordered_pairs_against_sets():
    rng = np.random.default_rng(3)
    a = rng.integers(1, 40, size=(120, 2))
    b = np.concatenate([a[30:], rng.integers(1, 40, size=(25, 2))])
    b = b[:, ::-1]  # the same contact with its ids swapped is the same contact
    snap_a = {"id1": a[:, 0], "id2": a[:, 1]}
    snap_b = {"id1": b[:, 0], "id2": b[:, 1]}
    ka, kb = va.pair_keys(snap_a), va.pair_keys(snap_b)
    sa = {frozenset(p) for p in a.tolist()}
    sb = {frozenset(p) for p in b.tolist()}
    assert len(np.setdiff1d(kb, ka)) == len(sb - sa)
    assert len(np.setdiff1d(ka, kb)) == len(sa - sb)
    assert len(ka) == len(sa)


def test_bracket_takes_the_snapshots_around_the_event():
    steps = np.array([0, 5000, 10000, 15000])
    assert va.bracket(steps, 7000, 9000) == (1, 2)
    assert va.bracket(steps, 5000, 10000) == (1, 2)
    assert va.bracket(steps, -1, 100) is None
    assert va.bracket(steps, 100, 20000) is None


def _windows(rate_other: float, method: str, f: int, target: float = 1e-6,
             partial: bool = False, p_end: float = 0.026) -> pd.DataFrame:
    head = dict(target=target, mu=0.1, seed=1, n=200, n_events=0, baseline_median=1.0,
                baseline_q16=1.0, baseline_q84=1.0, ekrot_baseline_median=1.0, check_ok=True,
                flags="", partial=False, p_end=0.026)
    ref = {**head, "partial": partial, "p_end": p_end}
    return pd.DataFrame([{**ref, "rate": target, "method": "full", "fast_factor": 1,
                          "steps": 100.0, "cpu_s": 10.0},
                         {**head, "rate": rate_other, "method": method, "fast_factor": f,
                          "steps": 50.0, "cpu_s": 4.0, "baseline_median": 2.0}])


def _events(rate: float, method: str, f: int, ps: list[float], target: float = 1e-6
            ) -> pd.DataFrame:
    return pd.DataFrame([dict(target=target, mu=0.1, seed=1, n=200, rate=rate, method=method,
                              fast_factor=f,
                              event=k, p_onset=p, peak_over_baseline=100.0 * (k + 1),
                              decay_rate=0.02, undershoot=False, undershoot_depth=np.nan,
                              undershoot_duration=np.nan, gained=10.0, lost=20.0,
                              at_target=True) for k, p in enumerate(ps)])


def test_compare_matches_one_to_one_nearest_first():
    wins = _windows(1e-6, "multirate", 10)
    ref = _events(1e-6, "full", 1, [0.0230, 0.0240, 0.0250])
    # 0.02380 and 0.02401 are both within match_p of the second reference event, which
    # takes the nearer; 0.02380 and 0.0259 are extra, the third is not found
    oth = _events(1e-6, "multirate", 10, [0.02301, 0.02380, 0.02401, 0.0259])
    cmp = va.compare(wins, pd.concat([ref, oth], ignore_index=True), 1e-6)
    ev = cmp[cmp["ref_event"] >= 0].set_index("ref_event")
    assert list(ev["found"]) == [True, True, False]
    assert ev.loc[0, "dp_onset"] == pytest.approx(1e-5)
    assert ev.loc[1, "dp_onset"] == pytest.approx(1e-5)
    assert int(cmp.loc[cmp["ref_event"] < 0, "extra"].iloc[0]) == 2
    summ = va.summary(wins, cmp, 1e-6)
    (r,) = summ.to_dict("records")
    assert (r["n_ref"], r["found"], r["extra"]) == (3, 2, 2)
    assert r["miss_frac"] == pytest.approx((1 + 2) / 3)
    # the matched peaks: 100 vs 100 and 300 vs 200 (log10 1.5)
    assert r["log_peak_err"] == pytest.approx(np.median([0.0, np.log10(1.5)]))
    assert r["baseline_ratio"] == pytest.approx(2.0)
    assert r["speedup_cpu"] == pytest.approx(2.5)


def test_a_partial_reference_is_compared_where_it_got_to_and_targets_apart():
    # the 1e-7 reference reached p 0.0245: its events and the multi-rate window's above
    # 0.0245 - PARTIAL_MARGIN_P are not compared (neither missed nor extra)
    w7 = _windows(1e-7, "multirate", 10, target=1e-7, partial=True, p_end=0.0245)
    ref7 = _events(1e-7, "full", 1, [0.0230, 0.0240], target=1e-7)
    mr7 = _events(1e-7, "multirate", 10, [0.02301, 0.0252], target=1e-7)
    # a 1e-6 front of the same packing: its rows must not enter the 1e-7 comparison
    w6 = _windows(1e-6, "multirate", 10)
    e6 = pd.concat([_events(1e-6, "full", 1, [0.0240]),
                    _events(1e-6, "multirate", 10, [0.0241, 0.0242])])
    wins = pd.concat([w7, w6], ignore_index=True)
    evs = pd.concat([ref7, mr7, e6], ignore_index=True)
    cmp = va.compare(wins, evs, 1e-7)
    ev = cmp[cmp["ref_event"] >= 0].set_index("ref_event")
    assert list(ev["found"]) == [True, False]  # 0.0240 is below the cut, and not found
    assert int(cmp.loc[cmp["ref_event"] < 0, "extra"].iloc[0]) == 0  # 0.0252 is past it
    assert set(cmp["rate"]) == {1e-7}
    # without the cut the event at 0.0252 would be extra
    full = va.compare(pd.concat([_windows(1e-7, "multirate", 10, target=1e-7)]), evs, 1e-7)
    assert int(full.loc[full["ref_event"] < 0, "extra"].iloc[0]) == 1


def test_targets_have_their_own_folders_and_keys(tmp_path):
    c6 = va.Case(tmp_path, 1000, 0.1, 1, 1e-6)
    c7 = va.Case(tmp_path, 1000, 0.1, 1, 1e-7, 30.0)
    assert c6.prep == c7.prep  # one preparation per packing
    assert c6.dir != c7.dir and c6.reference != c7.reference
    assert c6.study_dir(10) != c7.study_dir(10)
    for kind in ("fast", "full", "study"):
        assert va.Job(kind, c6, 10).key != va.Job(kind, c7, 10).key
    assert va.Job("prep", c6).key == va.Job("prep", c7).key
    assert va.Job("study", c6, 10).key == "study:0.1:1:10"  # the 1e-6 front's keys stay
    assert va.Job("study", c7, 10).key == "study:0.1:1:10:t1e-07:lt30"
    assert not c6.staged_reference and c7.staged_reference


def test_full_window_measures_a_spike_over_the_event_free_baseline():
    rng = np.random.default_rng(1)
    n = 600
    ek = 1e-6 * np.exp(rng.normal(0, 0.05, n))
    ek[300:320] = 1e-6 * 1e4 * np.exp(-0.3 * np.arange(20))  # an event: 1e4 x, then decays
    t = np.arange(n) * 10.0
    s = pd.DataFrame({"ek_ep": ek, "time": t, "p": 0.022 + 4e-3 * np.arange(n) / n,
                      "step": np.arange(n) * 500, "branch": 0, "ek_trans": 2 * ek,
                      "ek_rot": ek})
    stats, rows = va.full_window(None, s, tr.Detector())
    assert stats["baseline_median"] == pytest.approx(1e-6, rel=0.02)
    assert stats["ekrot_baseline_median"] == pytest.approx(0.5e-6, rel=0.02)
    (e,) = rows
    assert e["p_onset"] == pytest.approx(0.022 + 4e-3 * 300 / n, abs=2e-5)
    assert e["peak_over_baseline"] == pytest.approx(1e4, rel=0.05)
    assert e["decay_rate"] == pytest.approx(0.03, rel=0.1)  # 0.3 per sample of 10 time units


def test_checkpoints_only_where_the_target_sets_them_for_that_mu_and_factor():
    """As they were run: 200 checkpoints for the 1e-7 front's 10x pass of mu = 0.1 (it is
    the 1e-8 front's 100x pass) and for the 1e-8 front's 100x passes of mu = 0.1 and 1; the
    shipped 40 elsewhere, so that the 1e-8 front's 10x pass is the 1e-7 front's staged
    reference (40 checkpoints) and is shared, not run again."""
    assert va.case_extra(1e-7) == va.TARGETS[1e-7]["extra"]
    assert va.case_extra(1e-6) == ""
    assert va.checkpoint_lines(1e-7, 1e-4, 10) == ""
    assert va.checkpoint_lines(1e-7, 0.1, 10) == "[checkpoints]\ncount = 200\n"
    assert va.checkpoint_lines(1e-8, 1.0, 100) == "[checkpoints]\ncount = 200\n"
    assert va.checkpoint_lines(1e-8, 0.1, 10) == ""
    assert va.checkpoint_lines(1e-6, 0.1, 10) == ""
    assert va.target_options(1e-8)["factors"] == (10, 100)
    assert va.target_options(3e-7)["checkpoints"] == {}


def test_no_reference_plans_no_full_window(tmp_path):
    keys = [j.key for j in va.plan_jobs(tmp_path, 1000, (0.1, 1.0), (1,), 1e-7, (1,), (10,),
                                         30.0, reference=False)]
    assert not [k for k in keys if k.startswith("full:")]
    assert "study:1:1:10:t1e-07:lt30" in keys and "fast:0.1:1:10:t1e-07:lt30" in keys
    keys = [j.key for j in va.plan_jobs(tmp_path, 1000, (0.1,), (1,), 1e-7, (1,), (10,), 30.0)]
    assert "full:0.1:1:1:t1e-07" in keys


def _finished_fast(folder: Path, scene: dict) -> None:
    folder.mkdir(parents=True)
    (folder / "scene.json").write_text(json.dumps(scene))
    (folder / "state.json").write_text(json.dumps({"status": "finished"}))


def test_share_fast_links_only_a_finished_pass_of_the_same_scene(tmp_path):
    c7 = va.Case(tmp_path, 1000, 0.1, 1, 1e-7, 30.0)
    c8 = va.Case(tmp_path, 1000, 0.1, 1, 1e-8, 30.0)
    scene = {"name": "window", "stages": [{"strain_rate": 1e-6}]}
    src = c7.study_dir(10) / "fast"
    _finished_fast(src, scene)
    other = va.Case(tmp_path, 1000, 1.0, 1, 1e-7, 30.0).study_dir(10) / "fast"
    _finished_fast(other, {**scene, "name": "another packing"})
    dst = c8.study_dir(100) / "fast"
    assert va.share_fast(c8, {**scene, "stages": [{"strain_rate": 1e-7}]}, dst) is None
    assert not dst.exists()  # another scene: run it
    assert va.share_fast(c8, scene, dst) == src
    assert dst.is_symlink() and dst.resolve() == src.resolve()
    assert not Path(str(dst.readlink())).is_absolute()  # the work folder may move
    assert va.finished(dst)
    assert va.share_fast(c8, scene, dst) is None  # there already: left alone
    ref7 = c7.reference  # the 1e-7 front's staged reference is the 1e-8 front's 10x pass
    slow = {"name": "window", "stages": [{"strain_rate": 1e-7}]}
    _finished_fast(ref7, slow)
    dst10 = c8.study_dir(10) / "fast"
    assert va.share_fast(c8, slow, dst10) == ref7
    assert dst10.resolve() == ref7.resolve() and not Path(str(dst10.readlink())).is_absolute()
    unfinished = va.Case(tmp_path, 1000, 0.1, 2, 1e-8, 30.0)
    (tmp_path / f"{unfinished.base.name}_t1e-07" / "study_f10_lt30" / "fast").mkdir(parents=True)
    assert va.share_fast(unfinished, scene, unfinished.study_dir(100) / "fast") is None


def test_the_report_keeps_the_committed_rows_of_packings_not_run_here(tmp_path):
    cols = {"target": 1e-7, "n": 1000, "rate": 1e-7, "method": "multirate"}
    pd.DataFrame([{**cols, "mu": 1e-4, "seed": 1, "n_events": 2},
                  {**cols, "mu": 0.1, "seed": 1, "n_events": 9},
                  {**cols, "target": 1e-6, "mu": 1.0, "seed": 1, "n_events": 1}]
                 ).to_csv(tmp_path / "front_windows.csv", index=False)
    pd.DataFrame([{**cols, "mu": 1e-4, "seed": 1, "event": 0},
                  {**cols, "mu": 0.1, "seed": 1, "event": 0}]
                 ).to_csv(tmp_path / "front_events.csv", index=False)
    here_w = pd.DataFrame([{**cols, "mu": 0.1, "seed": 1, "n_events": 3}])
    here_e = pd.DataFrame([{**cols, "mu": 0.1, "seed": 1, "event": k} for k in range(3)])
    wins, evs, kept = va.keep_committed(here_w, here_e, tmp_path, 1e-7)
    assert kept == {(1e-4, 1)}  # mu = 0.1 was measured here: its old rows go
    assert sorted(zip(wins["mu"], wins["n_events"])) == [(1e-4, 2), (0.1, 3)]
    assert len(evs) == 4 and set(evs["target"]) == {1e-7}  # another target's rows stay out
    assert va.keep_committed(here_w, here_e, tmp_path / "none", 1e-7)[2] == set()


def test_a_committed_section_is_found_by_its_target():
    text = ("## front 1e-6\nbody\n### Target 1e-07 (N = 1000)\nseven\n"
            "### Target 1e-08 (N = 1000)\neight\n")
    assert va.committed_section(text, 1e-6) == "## front 1e-6\nbody\n"
    assert va.committed_section(text, 1e-7) == "### Target 1e-07 (N = 1000)\nseven\n"
    assert va.committed_section(text, 1e-8).endswith("eight\n")
    assert va.committed_section(text, 1e-9) is None
