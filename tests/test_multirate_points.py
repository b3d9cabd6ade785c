"""A multi-rate window per parameter point (lmpflow.studies.multirate_points) and its
figure (lmpflow.figures.spliced.draw_parameter)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import matplotlib.colors as mcolors
import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from test_multirate import SCENE as MR_SCENE

from lmpflow.cli import main
from lmpflow.errors import ConfigError
from lmpflow.figures import spliced as fs
from lmpflow.figures.chapter import CAPTION_COLOURS
from lmpflow.io.folder import RunFolder
from lmpflow.studies import multirate as mr
from lmpflow.studies import multirate_points as mp

AXES = """
name = "pts"
target_rate = 1e-6
set = ["particles.n=400"]
[axes]
"material.mu" = [0.1, 1.0]
"material.kt_over_kn" = [0.01, 0.5]
"""


def _spec(tmp_path: Path, text: str, name: str = "m.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_points_are_the_product_of_the_axes(tmp_path):
    spec = mr.load_spec(_spec(tmp_path, AXES))
    pts = mp.points(spec)
    assert [p.label for p in pts] == ["mu0.1_kt_over_kn0.01", "mu0.1_kt_over_kn0.5",
                                      "mu1_kt_over_kn0.01", "mu1_kt_over_kn0.5"]
    for p in pts:
        scene = mr.base_scene(p.spec)
        assert not p.spec.axes and p.spec.name == f"pts-{p.label}"
        assert scene.particles.n == 400  # the file's set, then the point's values
        assert scene.material.mu == p.values["material.mu"]
        assert scene.material.kt_over_kn == p.values["material.kt_over_kn"]
        assert p.folder(tmp_path) == tmp_path / "points" / p.label
    assert mp.curve_key(spec) == "material.kt_over_kn"
    assert [p.label for p in mp.select(pts, "mu1_kt_over_kn0.5")] == ["mu1_kt_over_kn0.5"]
    with pytest.raises(ConfigError, match="no such point.*mu0.1_kt_over_kn0.01"):
        mp.select(pts, "mu2")


@pytest.mark.parametrize("axes, words", [
    ('"stages.window.strain_rate" = [1e-6]', ["stages.window.strain_rate", "target_rate"]),
    ('"material.mu" = []', ["axes.material.mu = []", "at least one value"]),
    ('"material.mu" = [0.1, 0.1]', ["axes.material.mu", "repeated"]),
])
def test_bad_axes_are_named(tmp_path, axes, words):
    with pytest.raises(ConfigError) as err:
        mr.load_spec(_spec(tmp_path, f"target_rate = 1e-6\n[axes]\n{axes}\n"))
    for w in words:
        assert w in str(err.value)


def test_a_point_that_breaks_the_scene_is_refused_before_any_work(tmp_path):
    spec = mr.load_spec(_spec(tmp_path, 'target_rate = 1e-6\n[axes]\n"particles.n" = [300, -5]\n'))
    with pytest.raises(ConfigError, match="particles.n"):
        mp.points(spec)


def test_a_file_with_axes_is_not_one_window(tmp_path):
    spec = mr.load_spec(_spec(tmp_path, AXES))
    with pytest.raises(ConfigError, match="one window per point"):
        mr.resolve(spec)
    with pytest.raises(ConfigError, match="no \\[axes\\]"):
        mp.points(mr.load_spec(_spec(tmp_path, "target_rate = 1e-6\n", "one.toml")))


def test_cli_lists_points_and_names_a_bad_one(tmp_path):
    f = str(_spec(tmp_path, AXES))
    r = CliRunner().invoke(main, ["multirate", f, "--out", str(tmp_path / "o"), "--dry-run"])
    assert r.exit_code == 0, r.output
    assert r.output.count("multirate study pts-") == 4 and "point mu1_kt_over_kn0.5" in r.output
    r = CliRunner().invoke(main, ["multirate", f, "--out", str(tmp_path / "o"),
                                  "--point", "mu3", "--dry-run"])
    assert r.exit_code == 2 and "no such point" in r.output
    r = CliRunner().invoke(main, ["multirate", f, "--list-points"])
    assert r.exit_code == 0 and r.output.split() == [p.label for p in mp.points(
        mr.load_spec(f))]
    one = str(_spec(tmp_path, "target_rate = 1e-6\n", "one.toml"))
    r = CliRunner().invoke(main, ["multirate", one, "--out", str(tmp_path / "p"),
                                  "--point", "mu1"])
    assert r.exit_code == 2 and "has no [axes]" in r.output
    assert not (tmp_path / "o").exists() and not (tmp_path / "p").exists()


def _spliced(level: float, fast_until: float) -> pd.DataFrame:
    p = np.linspace(0.022, 0.026, 200)
    prov = np.where(p < fast_until, "fast", "target")
    return pd.DataFrame({"p": p, "ek_ep": level * (1 + 0 * p), "provenance": prov})


def test_parameter_figure_colours_values_in_caption_order_and_marks_non_target_parts():
    """Values take the caption's colours in sorted order whatever the order given; a panel
    per mu; the fast-pass stretch is drawn faded with the NOT_TARGET gid; a flagged window
    says so in its label."""
    series = [(0.5, fs.series_spliced(_spliced(1e-12, 0.023), 0.1, 1e-8, 1e-7), False),
              (0.01, fs.series_spliced(_spliced(1e-11, 0.022), 0.1, 1e-8, 1e-7), True),
              (0.01, fs.series_spliced(_spliced(1e-11, 0.022), 1.0, 1e-8, 1e-7), False)]
    fig = fs.draw_parameter(series, "kt_over_kn", missing=["mu1_kt_over_kn0.5"])
    axes = [a for a in fig.axes if a.get_title()]
    assert len(axes) == 2 and "mu = 0.1" in axes[0].get_title()
    assert "10^{-8}" in axes[0].get_title() and "fast pass" in axes[0].get_title()
    solid = {line.get_label(): line for line in axes[0].lines if line.get_gid() != fs.NOT_TARGET
             and not line.get_label().startswith("_")}
    assert set(solid) == {"$k_t/k_n = 0.01$ (flagged)", "$k_t/k_n = 0.5$"}
    assert mcolors.same_color(solid["$k_t/k_n = 0.01$ (flagged)"].get_color(), CAPTION_COLOURS[0])
    assert mcolors.same_color(solid["$k_t/k_n = 0.5$"].get_color(), CAPTION_COLOURS[1])
    faded = [line for line in axes[0].lines if line.get_gid() == fs.NOT_TARGET]
    assert len(faded) == 1 and faded[0].get_alpha() == fs.FADED_ALPHA
    assert max(faded[0].get_xdata()) == pytest.approx(0.023, abs=5e-5)
    assert any("mu1_kt_over_kn0.5" in t.get_text() for t in fig.texts)


# --------------------------------------------------------------------------------------------
# Through LAMMPS: two points of a small packing, then the figure, then a rerun that reuses

SCENE = (MR_SCENE.replace('name = "mrtest"', 'name = "ptscene"')
         .replace("n = 300\nseed = 2", "n = 200\nseed = 3")
         .replace("until_p = 0.028", "until_p = 0.0235"))
"""test_multirate's small scene, smaller: 200 spheres, the window to p = 0.0235."""

STUDY = """
name = "ptstudy"
base = "scene.toml"
window = "window"
target_rate = 1e-4
fast_factor = 10
[checkpoints]
count = 4
[forget]
tau = 0.01
min_strain = 5e-4
tau_prior = 10.0
[after_event]
tau = 0
min_strain = 5e-4
[baseline]
count = 0
[detector]
window = 51
[axes]
"material.kt_over_kn" = [0.1, 0.5]
"""


REUSE = (STUDY.replace('"material.kt_over_kn" = [0.1, 0.5]', '"material.gamma_n" = [500.0, 1000.0]')
         .replace("[checkpoints]", 'reuse_prepared = ["material.gamma_n"]\n[checkpoints]', 1))
"""The same points over gamma_n, sharing one preparation."""


def _files(folder: Path, study: str = STUDY) -> Path:
    """The scene and the study file in ``folder``; the study file's path."""
    (folder / "scene.toml").write_text(SCENE)
    f = folder / "study.toml"
    f.write_text(study)
    return f


def test_points_run_through_lammps_and_draw(tmp_path):
    f = _files(tmp_path)
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["multirate", str(f), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "point kt_over_kn0.1:" in r.output and "point kt_over_kn0.5:" in r.output
    assert (out / "points.png").stat().st_size > 10_000
    spec = mr.load_spec(f)
    got = mp.finished(spec, out)
    assert [p.label for p, _ in got] == ["kt_over_kn0.1", "kt_over_kn0.5"]
    for pt, res in got:
        fast = mr.base_scene(pt.spec)
        assert fast.material.kt_over_kn == pt.values["material.kt_over_kn"]
        assert (res.spliced["provenance"] == "target").any()
        # no fast event here: events.csv still has its header (it used to be empty, and
        # unreadable by mr.read)
        assert len(res.events) == 0 and {"found", "p_onset"} <= set(res.events.columns)
        # each point prepared its own packing: its fast pass holds its k_t
        scene = json.loads((pt.folder(out) / "fast" / "scene.json").read_text())
        assert scene["material"]["kt_over_kn"] == pt.values["material.kt_over_kn"]
    s0 = [p.folder(out) / "fast" / "state.json" for p, _ in got]
    before = [x.stat().st_mtime_ns for x in s0]
    r = CliRunner().invoke(main, ["multirate", str(f), "--out", str(out), "--point",
                                  "kt_over_kn0.5"])
    assert r.exit_code == 0, r.output
    assert "kt_over_kn0.1" not in r.output.replace("points.png", "")
    assert [x.stat().st_mtime_ns for x in s0] == before  # reused, not rerun
    r = CliRunner().invoke(main, ["status", str(out)])  # a points folder, then one study
    assert r.exit_code == 0 and "multirate points in" in r.output
    assert "kt_over_kn0.1: finished: 0 fast event(s)" in r.output
    r = CliRunner().invoke(main, ["status", str(out / "points" / "kt_over_kn0.5")])
    assert r.exit_code == 0 and r.output.startswith("multirate study in")
    # the file changed (another detector window): its finished points are not this spec's
    f.write_text(STUDY.replace("window = 51", "window = 31"))
    stale: list[str] = []
    assert mp.finished(mr.load_spec(f), out, stale) == [] and stale == ["kt_over_kn0.1",
                                                                        "kt_over_kn0.5"]


def test_reused_preparation_is_run_once_and_each_window_starts_from_it(tmp_path):
    """With ``reuse_prepared`` the points that differ only in those keys share one
    preparation (``prepare/base``, ending with the window's start checkpoint); each point's
    fast pass is a restart from it with the point's values, and p_start comes from the
    stages (0.022 here, their last until_p before the window)."""
    f = _files(tmp_path, REUSE)
    spec = mr.load_spec(f)
    out = tmp_path / "out"
    pts = mp.points(spec, out)
    assert [p.label for p in pts] == ["gamma_n500", "gamma_n1000"]
    prep = mp.prepare_of(spec, pts[0].values)
    assert prep.label == "base" and mp.prepare_of(spec, pts[1].values) == prep
    assert prep.scene.stages[-1].name == mp.WINDOW_START
    assert "window" not in [s.name for s in prep.scene.stages]
    for p in pts:
        assert p.spec.prepared == str(prep.restart(out.resolve()))
        assert p.spec.p_start == pytest.approx(0.022)
        first = mr.resolve(p.spec).fast_scene().stages[0]
        assert first.type == "restart" and first.path == p.spec.prepared
    r = CliRunner().invoke(main, ["multirate", str(f), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert r.output.count("shared preparation base") == 2  # one folder, reused by both
    assert (RunFolder(prep.folder(out)).read_state() or {}).get("status") == "finished"
    assert sorted(x.name for x in (out / mp.PREPARE).iterdir()) == ["base"]
    assert (prep.restart(out)).exists()
    for p, res in mp.finished(spec, out):
        scene = json.loads((p.folder(out) / "fast" / "scene.json").read_text())
        assert scene["material"]["gamma_n"] == p.values["material.gamma_n"]
        assert scene["stages"][0]["type"] == "restart"


@pytest.mark.parametrize("extra, words", [
    ('reuse_prepared = ["material.gamma_n"]\n', ["material.gamma_n", "is not an axis"]),
    ('reuse_prepared = ["particles.seed"]\n[axes]\n"particles.seed" = [1, 2]\n',
     ["particles.seed", "cannot change after the packing is prepared"]),
])
def test_reuse_prepared_keys_are_checked(tmp_path, extra, words):
    with pytest.raises(ConfigError) as err:
        mr.load_spec(_spec(tmp_path, "target_rate = 1e-6\n" + extra))
    for w in words:
        assert w in str(err.value)


@pytest.mark.parametrize("name", sorted(p.stem for p in (Path(__file__).parents[1] / "inputs"
                                                         / "multirate").glob("*.toml")))
def test_every_shipped_multirate_file_loads_and_its_points_resolve(name, tmp_path):
    """The shipped files (a single window, or one per point) are valid against their scenes
    before any work; the figures' files vary what their captions vary."""
    spec = mr.load_spec(name)
    if not spec.axes:
        mr.resolve(spec)
        return
    pts = mp.points(spec, tmp_path)
    assert len(pts) == int(np.prod([len(v) for v in spec.axes.values()]))
    assert not list(tmp_path.iterdir())  # expanding writes nothing
    caption = {"fig12_4": "material.kt_over_kn", "fig12_5": "material.gamma_n",
               "fig12_6": "material.gammat_over_gamman"}
    for prefix, key in caption.items():
        if name.startswith(prefix):
            assert mp.curve_key(spec) == key


@pytest.mark.parametrize("axes, words", [
    ('"material.mu" = [1, 1.0]', ["axes.material.mu", "repeated"]),
    ('"material.mu" = [0.1, true]', ["material.mu = True"]),
])
def test_equal_values_and_wrong_types_are_refused(tmp_path, axes, words):
    with pytest.raises(ConfigError) as err:
        mp.points(mr.load_spec(_spec(tmp_path, f"target_rate = 1e-6\n[axes]\n{axes}\n")))
    for w in words:
        assert w in str(err.value)


def test_labels_tell_close_values_apart_and_a_collision_is_refused(tmp_path):
    spec = mr.load_spec(_spec(tmp_path, 'target_rate = 1e-6\n[axes]\n'
                                        '"material.mu" = [0.1000001, 0.1000002]\n'))
    assert [p.label for p in mp.points(spec)] == ["mu0.1000001", "mu0.1000002"]
    same = mr.load_spec(_spec(tmp_path, 'target_rate = 1e-6\n[axes]\n"material.mu" = '
                                        '[0.1, 0.1000000000001]\n', "same.toml"))
    with pytest.raises(ConfigError, match="would share a folder"):
        mp.points(same)


def test_a_boolean_axis_stays_a_boolean(tmp_path):
    spec = mr.load_spec(_spec(tmp_path, 'target_rate = 1e-6\n[axes]\n'
                                        '"integration.force_unstable" = [true, false]\n'))
    pts = mp.points(spec)
    assert [mr.base_scene(p.spec).integration.force_unstable for p in pts] == [True, False]


def test_out_that_is_a_file_is_refused(tmp_path):
    f = str(_spec(tmp_path, AXES))
    (tmp_path / "afile").write_text("mine")
    for extra in ([], ["--dry-run"]):
        r = CliRunner().invoke(main, ["multirate", f, "--out", str(tmp_path / "afile"), *extra])
        assert r.exit_code == 2 and "a file, not a folder" in r.output
    assert (tmp_path / "afile").read_text() == "mine"


# --------------------------------------------------------------------------------------------
# Through LAMMPS, in processes: a signal stops every point; a busy point is refused; a
# shared preparation another process runs is waited for

BIN = Path(sys.executable).parent


def _popen(*args: str) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / "lmpflow"), "multirate", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _wait_busy(folder: Path, proc: subprocess.Popen, timeout: float = 120) -> None:
    from lmpflow.io import runstate

    deadline = time.time() + timeout
    while not runstate.busy(folder) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
    assert runstate.busy(folder), f"{folder} not busy within {timeout} s"


def test_a_signal_stops_every_point_and_a_busy_point_is_refused(tmp_path):
    f = _files(tmp_path)
    out = tmp_path / "out"
    a = _popen(str(f), "--out", str(out))  # every point, in turn
    first = out / "points" / "kt_over_kn0.1" / "fast"
    _wait_busy(first, a)
    b = subprocess.run([str(BIN / "lmpflow"), "multirate", str(f), "--out", str(out),
                        "--point", "kt_over_kn0.1"], capture_output=True, text=True, timeout=120)
    assert b.returncode == 3, b.stdout + b.stderr  # busy: one line, nothing done
    assert "busy" in b.stdout and "Traceback" not in b.stdout + b.stderr
    a.send_signal(signal.SIGTERM)
    text, _ = a.communicate(timeout=120)
    assert a.returncode == 128 + signal.SIGTERM, text
    assert "the points resume with: lmpflow multirate" in text and "Traceback" not in text
    assert not (out / "points" / "kt_over_kn0.5").exists()  # the next point never started
    r = subprocess.run([str(BIN / "lmpflow"), "status", str(out)], capture_output=True,
                       text=True, timeout=60)
    assert "kt_over_kn0.1: fast pass stopped (a rerun resumes it)" in r.stdout, r.stdout


def test_a_point_waits_for_the_shared_preparation_another_process_runs(tmp_path):
    f = _files(tmp_path, REUSE)
    out = tmp_path / "out"
    a = _popen(str(f), "--out", str(out), "--point", "gamma_n500")
    _wait_busy(out / mp.PREPARE / "base", a)
    b = _popen(str(f), "--out", str(out), "--point", "gamma_n1000")
    text_b, _ = b.communicate(timeout=300)
    text_a, _ = a.communicate(timeout=300)
    assert a.returncode == 0 and b.returncode == 0, text_a + text_b
    assert "waiting for" in text_b and "Traceback" not in text_a + text_b
    spec = mr.load_spec(f)
    assert [p.label for p, _ in mp.finished(spec, out)] == ["gamma_n500", "gamma_n1000"]


def test_a_record_with_set_as_text_is_the_same_spec(tmp_path):
    """A point recorded with ``set`` as "key=value" strings (as the first version of this
    module wrote it) is the same spec as one with a table: it is drawn, not called stale."""
    spec = mr.load_spec(_spec(tmp_path, AXES))
    pt = mp.points(spec)[0]
    text = pt.spec.model_copy(update={"set": [f"{k}={v}" for k, v in pt.spec.set.items()]})
    assert mp.comparable(text.model_dump()) == mp.comparable(pt.spec.model_dump())
    other = pt.spec.model_copy(update={"fast_factor": 5.0})
    assert mp.comparable(other.model_dump()) != mp.comparable(pt.spec.model_dump())


def test_parameter_figure_draws_each_event_at_the_target_rate_against_time_from_its_peak():
    """A second row holds every target-rate stretch with an event, on its own clock from
    the peak (the window's p axis folds back in an event, and a 1e-8 segment is too short in
    p to be seen there); a stretch without one is not drawn."""
    n = 400
    p = np.linspace(0.022, 0.026, n)
    t = np.arange(n, dtype=float) * 10.0
    y = np.full(n, 1e-12)
    y[200:260] = 1e-12 * (1 + 1e6 * np.exp(-0.05 * (t[200:260] - t[200])))
    at = np.zeros(n, dtype=bool)
    at[150:300] = True  # the event's segment at the target rate
    at[350:380] = True  # a baseline segment
    s = fs.RateSeries(0.1, 1e-8, p, y, at, "multirate", 1e-7, t)
    fig = fs.draw_parameter([(0.5, s, False)], "kt_over_kn")
    rows = [a for a in fig.axes if a.get_title()]
    assert len(rows) == 2 and "events at the target rate" in rows[1].get_title()
    assert rows[1].get_xlabel().startswith("$t - t_{peak}$")
    (line,) = rows[1].lines
    x = line.get_xdata()
    assert x[np.argmax(line.get_ydata())] == 0 and x.min() == -500 and x.max() == 990
    with pytest.raises(ValueError, match="time has"):
        fs.RateSeries(0.1, 1e-8, p, y, at, "multirate", 1e-7, t[:-1])


def test_the_figure_refuses_what_it_cannot_draw_before_reading_any_point(tmp_path):
    three = mr.load_spec(_spec(tmp_path, AXES + '"particles.seed" = [1, 2]\n'))
    with pytest.raises(ConfigError, match="one more axis besides mu"):
        mp.figure(three, tmp_path / "none")
    words = mr.load_spec(_spec(tmp_path, 'target_rate = 1e-6\n[axes]\n"integration.'
                                         'force_unstable" = [true, false]\n', "w.toml"))
    with pytest.raises(ConfigError, match="allowed: numeric values"):
        mp.figure(words, tmp_path / "none")


def test_a_prepared_file_not_there_is_named_with_its_key(tmp_path):
    spec = mr.load_spec(_spec(tmp_path, 'target_rate = 1e-6\nprepared = "nope.restart"\n'))
    with pytest.raises(ConfigError, match="multirate key prepared = 'nope.restart'.*p_start"):
        mr.resolve(spec)
    first = mr.resolve(spec.model_copy(update={"p_start": 0.022})).fast_scene().stages[0]
    assert first.type == "restart" and first.path == str(tmp_path / "nope.restart")


def test_events_row_cuts_where_the_clock_runs_back_and_letters_go_past_f():
    """Two segments spliced end to end (each on its own clock) are two stretches; four mus
    and more panels than 'abcdef' draw."""
    n = 200
    t = np.concatenate([np.arange(100.0), np.arange(100.0)]) * 10
    y = np.full(n, 1e-12)
    for a in (30, 130):
        y[a:a + 40] = 1e-12 * (1 + 1e5 * np.exp(-0.1 * (t[a:a + 40] - t[a])))
    s = fs.RateSeries(0.1, 1e-8, np.linspace(0.022, 0.026, n), y, np.ones(n, dtype=bool),
                      "multirate", 1e-7, t)
    parts = fs.event_stretches(s)
    assert len(parts) == 2 and all(np.all(np.diff(x) > 0) for x, _ in parts)
    many = [(0.5, fs.RateSeries(mu, 1e-8, s.p, y, s.at_target, "multirate", 1e-7, t), False)
            for mu in (1e-4, 0.01, 0.1, 1.0)]
    fig = fs.draw_parameter(many, "kt_over_kn")
    assert sum(1 for a in fig.axes if a.get_title().startswith("(h)")) == 1
