"""A multi-rate window per parameter point: the chapter's Figures 12.4-12.6 at its rates.

A multirate file with an ``[axes]`` table (e.g. ``inputs/multirate/fig12_4_1e-8.toml``)::

    name = "fig12_4_1e-8"
    base = "default"
    set = ["particles.n=1000"]
    window = "window"
    target_rate = 1e-8
    fast_factor = 10
    [axes]                       # every combination is one point
    "material.mu" = [0.0001, 0.1, 1.0]
    "material.kt_over_kn" = [0.001, 0.01, 0.1, 0.5, 0.8]

is one multi-rate window (:mod:`lmpflow.studies.multirate`) per combination of the axes'
values: the point's spec is the file's with ``set`` extended by the point's values and no
axes, run into ``DIR/points/LABEL`` (LABEL: each key's last part and value, e.g.
``mu0.1_kt_over_kn0.5``). Each point prepares its own packing (its fast pass is the whole
base scene up to the window), as the chapter does for mu and k_t ("we repeat the
preparation step"). Points run one after the other; each resumes and is reused like any
multi-rate study, so a killed sweep loses only the run it stopped, and ``--point LABEL``
runs one point (a Slurm array task per point). A point that fails is reported and the others
go on.

:func:`points` expands the file; :func:`run` runs them; :func:`figure` draws the finished
ones as the chapter's parameter figure (:func:`lmpflow.figures.spliced.draw_parameter`:
a panel per mu, a curve per value of the other axis, the stretches not simulated at the
target rate faded).
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from lmpflow.errors import ConfigError
from lmpflow.figures import spliced as fs
from lmpflow.io import runstate
from lmpflow.io.folder import RunFolder
from lmpflow.io.runstate import BusyError
from lmpflow.model import config
from lmpflow.model.config import Scene
from lmpflow.studies import multirate as mr

POINTS = "points"
PREPARE = "prepare"
WINDOW_START = "window_start"
"""The checkpoint a shared preparation ends with: the window's start state."""
MU = "material.mu"
MAX_POINTS = 1000
"""More points than this is a typo, not a study (each is hours at the chapter's rates)."""


@dataclass(frozen=True)
class Point:
    """One combination of the axes' values and its multi-rate spec."""

    label: str
    values: dict[str, Any]
    spec: mr.MultirateSpec

    def folder(self, out: str | Path) -> Path:
        return Path(out) / POINTS / self.label


def _short(key: str, value: Any) -> str:
    """A key's last part and its value, to 12 digits (labels that tell values apart)."""
    return f"{key.rsplit('.', 1)[-1]}{value:.12g}" if isinstance(value, float) else \
        f"{key.rsplit('.', 1)[-1]}{value}"


def _label(values: dict[str, Any]) -> str:
    return "_".join(_short(k, v) for k, v in values.items()) or "base"


def _with(spec: mr.MultirateSpec, values: dict[str, Any]) -> dict[str, Any]:
    """The file's ``set`` then ``values``, as typed overrides (no round trip through text:
    a boolean stays a boolean)."""
    return {**dict(config.typed(spec.set)), **values}


@dataclass(frozen=True)
class Prepare:
    """A preparation the points of one group share (``reuse_prepared``): the base scene's
    stages before the window, then a checkpoint of the window's start state."""

    label: str
    scene: Scene

    def folder(self, out: str | Path) -> Path:
        return Path(out) / PREPARE / self.label

    def restart(self, out: str | Path) -> Path:
        return RunFolder(self.folder(out)).checkpoint(WINDOW_START)


def prepare_of(spec: mr.MultirateSpec, values: dict[str, Any]) -> Prepare:
    """The shared preparation of the point with ``values``: the file's scene with the
    values of the axes not in ``reuse_prepared``, cut before the window."""
    kept = {k: v for k, v in values.items() if k not in spec.reuse_prepared}
    one = spec.model_copy(update={"axes": {}, "reuse_prepared": [], "prepared": None,
                                  "set": _with(spec, kept)})
    raw = mr.base_scene(one).to_dict()
    names = [st["name"] for st in raw["stages"]]
    if spec.window not in names:
        raise ConfigError(f"multirate key window = {spec.window!r}: no such stage in "
                          f"{spec.base!r}; allowed: {names}")
    raw["stages"] = [*raw["stages"][:names.index(spec.window)],
                     {"type": "checkpoint", "name": WINDOW_START}]
    raw["name"] = f"{spec.name}-prepare-{_label(kept)}"[:80]
    return Prepare(_label(kept), config.from_dict(raw))


def points(spec: mr.MultirateSpec, out: str | Path = ".") -> list[Point]:
    """Every combination of ``spec.axes`` (the product, in the file's order) as a
    :class:`Point` whose study goes to ``out/points/LABEL``; with ``reuse_prepared``, each
    point's window starts from its group's shared preparation in ``out/prepare/GROUP``
    (``prepared``). ConfigError where the file has no axes or a point's scene is invalid."""
    if not spec.axes:
        raise ConfigError(f"multirate {spec.name!r}: no [axes] table (a single window: run "
                          "it with lmpflow multirate FILE)")
    keys = list(spec.axes)
    p_start = spec.p_start
    if spec.reuse_prepared and p_start is None:  # the window's start p, from the stages
        one = spec.model_copy(update={"axes": {}, "reuse_prepared": []})
        scene = mr.base_scene(one)
        names = [st.name for st in scene.stages]
        if spec.window in names:
            p_start = mr.start_pressure(scene, names.index(spec.window))
    combos = list(itertools.product(*(spec.axes[k] for k in keys)))
    if len(combos) > MAX_POINTS:
        raise ConfigError(f"multirate [axes]: {len(combos)} points; allowed: at most "
                          f"{MAX_POINTS} (each is a multi-rate study)")
    labels = [_label(dict(zip(keys, c))) for c in combos]
    twice = sorted({x for x in labels if labels.count(x) > 1})
    if twice:
        raise ConfigError(f"multirate [axes]: the points {twice} would share a folder (values "
                          "equal to 12 digits); allowed: distinct values")
    found = []
    for combo, label in zip(combos, labels):
        values = dict(zip(keys, combo))
        update: dict[str, Any] = {
            "axes": {}, "reuse_prepared": [], "name": f"{spec.name}-{label}"[:80],
            "set": _with(spec, values)}
        if spec.reuse_prepared:
            prep = prepare_of(spec, values)
            update.update(prepared=str(prep.restart(Path(out).resolve())), p_start=p_start)
        child = spec.model_copy(update=update)
        mr.resolve(child)  # the point's scene, checked before any work
        found.append(Point(label, values, child))
    return found


def select(pts: list[Point], label: str | None) -> list[Point]:
    """All points, or the one named ``label`` (ConfigError naming the labels otherwise)."""
    if label is None:
        return pts
    hit = [p for p in pts if p.label == label]
    if not hit:
        raise ConfigError(f"multirate --point {label!r}: no such point; allowed: "
                          f"{[p.label for p in pts]}")
    return hit


@dataclass
class PointOutcome:
    point: Point
    outcome: mr.Outcome | None
    error: str | None = None
    busy: bool = False
    """The point's folder was being written by another process (nothing done here)."""


def run(spec: mr.MultirateSpec, out: str | Path, label: str | None = None,
        progress: bool = False, say: Callable[[str], None] = lambda m: None
        ) -> list[PointOutcome]:
    """Run (or resume, or reuse) every point, or the one named ``label``, into
    ``out/points/LABEL``. A point whose run fails (RunError) is reported with its reason and
    the others go on; a signal (RunInterrupted) stops them all."""
    from lmpflow.simulate.runner import RunError, RunInterrupted

    done = []
    for pt in select(points(spec, out), label):
        say(f"multirate point {pt.label} -> {pt.folder(out)}")
        try:
            if spec.reuse_prepared:
                shared_prepare(spec, pt, out, progress, say)
            res = mr.run_study(pt.spec, pt.folder(out), progress=progress, say=say)
        except RunInterrupted:  # a signal stops every point (before RunError: its base)
            raise
        except BusyError as err:
            say(f"multirate point {pt.label} skipped: {err}")
            done.append(PointOutcome(pt, None, str(err), busy=True))
            continue
        except (RunError, ConfigError) as err:
            say(f"multirate point {pt.label} failed: {err}")
            done.append(PointOutcome(pt, None, str(err)))
            continue
        done.append(PointOutcome(pt, res))
    return done


POLL_SECONDS = 2.0
"""How often a point waits for its shared preparation while another process runs it."""


def shared_prepare(spec: mr.MultirateSpec, pt: Point, out: str | Path, progress: bool,
                   say: Callable[[str], None]) -> None:
    """Run (or reuse) the preparation ``pt`` shares; while another process runs it (the
    Slurm tasks of one group start together), wait for it to finish, then reuse it."""
    prep = prepare_of(spec, pt.values)
    folder = prep.folder(out)
    say(f"multirate: shared preparation {prep.label} -> {folder}")
    told = False
    while True:
        if runstate.busy(folder):
            if not told:
                say(f"multirate: waiting for {folder} (another process runs it)")
                told = True
            time.sleep(POLL_SECONDS)
            continue
        try:
            mr.ensure_run(prep.scene, folder, progress)
            return
        except BusyError:  # taken between the probe and the lock: wait for it
            continue


def comparable(spec_dump: dict[str, Any]) -> dict[str, Any]:
    """A spec as its record stores it, without the keys that do not change a result, its
    ``set`` as one mapping (a list of "key=value" or a table give the same scene)."""
    d = dict(spec_dump)
    d["set"] = dict(config.typed(d.get("set") or []))
    try:  # through the model: keys added since the record was written take their defaults
        d = mr.MultirateSpec.model_validate(d, strict=False).model_dump()
    except ValidationError:
        pass  # compared as it is (and found stale)
    d = json.loads(json.dumps(mr.jsonable(d)))
    for key in ("folder", "description", "name"):
        d.pop(key, None)
    return d


def finished(spec: mr.MultirateSpec, out: str | Path, stale: list[str] | None = None,
             pts: list[Point] | None = None) -> list[tuple[Point, mr.Result]]:
    """The points of ``spec`` (``pts``, if already expanded) whose study in ``out`` has
    finished with this point's spec, with their results; the labels of those finished with
    another spec (a changed file) are appended to ``stale``."""
    got = []
    for pt in points(spec, out) if pts is None else pts:
        if not (pt.folder(out) / mr.RECORD).exists():
            continue
        res = mr.read(pt.folder(out))
        if comparable(res.record.get("spec", {})) != comparable(pt.spec.model_dump()):
            if stale is not None:
                stale.append(pt.label)
            continue
        got.append((pt, res))
    return got


def curve_key(spec: mr.MultirateSpec) -> str:
    """The axis the figure's curves stand for: the last axis that is not mu."""
    others = [k for k in spec.axes if k != MU]
    if not others:
        return MU
    return others[-1]


def figure(spec: mr.MultirateSpec, out: str | Path, path: str | Path | None = None) -> Path:
    """The chapter's parameter figure of the finished points (``out/points.png`` by
    default): a panel per mu, a curve per value of :func:`curve_key`, each point's spliced
    series faded where not simulated at the target rate (ConfigError when none finished)."""
    key = curve_key(spec)
    others = [k for k in spec.axes if k not in (MU, key) and len(spec.axes[k]) > 1]
    if others:
        raise ConfigError(f"multirate axes {others}: the figure draws a curve per value of "
                          f"{key} in a panel per mu; allowed: one more axis besides mu")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool)
               for v in spec.axes[key]):
        raise ConfigError(f"multirate axes.{key} = {spec.axes[key]!r}: the figure draws a "
                          "curve per number; allowed: numeric values")
    stale: list[str] = []
    pts = points(spec, out)  # expanded once: each point resolves its scene
    got = finished(spec, out, stale, pts)
    if not got:
        raise ConfigError(f"{out}: no finished point of {spec.name!r} to draw; run lmpflow "
                          f"multirate FILE --out {out} first")
    series = []
    for pt, res in got:
        mu = float(pt.values.get(MU, mr.base_scene(pt.spec).material.mu))
        s = fs.series_spliced(res.spliced, mu, pt.spec.target_rate, pt.spec.fast_rate)
        series.append((float(pt.values[key]), s, bool(res.flagged)))
    missing = [pt.label + (" (run with another spec)" if pt.label in stale else "")
               for pt in pts if pt.label not in {p.label for p, _ in got}]
    study = mr.resolve(got[0][0].spec)  # the window's p range, as the points share it
    return fs.figure_parameter(series, key.rsplit(".", 1)[-1], Path(path or Path(out) /
                                                                    "points.png"),
                               missing=missing, p_range=(study.p0, study.p1))
