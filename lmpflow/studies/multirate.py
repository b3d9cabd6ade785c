"""The event-located multi-rate window: a study mode that runs a window's events at a slow
target rate without running the whole window at it.

A multirate file (TOML, e.g. ``inputs/multirate/default.toml``)::

    name = "default_1e-6"
    base = "default"          # a scene: a shipped name or a path (relative to this file)
    set = ["particles.n=1000"]  # overrides of the scene
    window = "window"         # the window stage: a compress stage with until_p, fixed rate
    target_rate = 1e-6        # the rate the window is studied at
    fast_factor = 10          # the fast pass runs at fast_factor * target_rate
    match_p = 5e-4            # an event found again within this of its fast-pass onset p
    lead_p = 5e-4             # restart to see it this much earlier in p (default match_p)
    # lead_time = 30          # or this much earlier in time at the fast rate (not both)
    [checkpoints]
    count = 40                # checkpoints across the fast window, evenly spaced in p
    [forget]
    tau = 10                  # forgetting span: tau relaxation times of the rate drop ...
    min_strain = 1e-5         # ... and at least this strain
    tau_prior = 8.4           # tau until measured (default m/gamma_n of the mean sphere)
    [after_event]
    cover_fast = true         # to the fast event's end in strain (hidden events), or
    duration_factor = 2       # an event lasts this x its fast-pass duration in time ...
    tau = 20                  # ... then run tau relaxation times past its end ...
    min_strain = 2e-4         # ... and at least this strain
    [baseline]
    count = 2                 # baseline segments between events
    strain = 3e-4             # strain each measures past its forgetting span
    [detector]                # lmpflow.post.transitions.Detector keys
    factor = 10

Steps (:func:`run_study`; the planning, splice and check are :mod:`lmpflow.post.splice`):

1. The fast pass: the base scene up to its window, the window cut into ``count + 1`` compress
   stages at :math:`f\\dot\\varepsilon` ending at evenly spaced pressures, a checkpoint stage
   before each (``WINDOW_c00`` is the window's start), the stages after the window dropped.
2. Its events (:func:`lmpflow.post.transitions.detect`, the counted ones); the checkpoints a
   segment may restart from: the window's start and those past the fast pass's own start
   transient (:func:`usable_points`).
3. A probe: one baseline segment at the target rate from a fast checkpoint, of
   :math:`3\\varepsilon_f(\\tau_0) + \\varepsilon_b` at the prior :math:`\\tau_0`; its rate-drop
   transient gives :math:`\\tau` (:func:`lmpflow.post.splice.rate_drop_tau`). A probe shorter
   than :math:`\\varepsilon_f(\\tau) + \\varepsilon_b` (or not fitted) is run again twice as
   long, at most ``PROBE_TRIES`` times; the prior is used, and flagged, where none fits.
4. The plan with that :math:`\\tau` (:func:`lmpflow.post.splice.plan`) and its segments, each a
   run folder ``segments/NAME`` whose name comes from its checkpoint, rate and end: a rerun
   skips finished runs and resumes killed ones (the probe is kept as a segment).
5. The splice (``spliced.csv``: every sample with its ``provenance``), the check (flags in
   ``multirate.json``), ``events.csv`` (the fast events, found again or not),
   ``segment_events.csv`` (every event at the target rate, all the detector's columns) and
   the figure ``window.png`` (non-target parts grey; :func:`shade` for other figures).
   :func:`read` returns them.

Study folder: ``DIR/multirate.json`` (spec, plan, tau, costs, flags), ``DIR/fast`` (the fast
pass), ``DIR/segments/*``. A run folder that holds another scene than planned is refused.

Measured (``benchmarks/multirate/first_case.md``, N = 1000, mu = 0.1, 1e-6 from 1e-5 and
1e-4): both events of the full window found again within 7e-5 in p, 1.4-1.5x cheaper; the
event segments through the fast decay (``after_event.cover_fast``) are most of the cost.

Cost of the window: the fast pass's window steps plus the segments' steps, against the full
window at the target rate, :math:`\\Delta\\varepsilon_w/(\\dot\\varepsilon\\,\\Delta t)` steps.

Lead (``lead_time`` or ``lead_p``): the 1e-6 front's fast passes saw events up to 10.6 time
units late at 10x and 100x alike (``benchmarks/multirate/lead.md``); ``lead_time = 30``
(:data:`LEAD_TIME_MEASURED`) covers them at both, a few checkpoint spacings less than the
default lead_p at 10x.

Size (over 500 lines): the declaration, fast pass, probe, run, dry run and figure are the
steps of one study sharing its :class:`Study` layout; the splice and plan are in
:mod:`lmpflow.post.splice`.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from lmpflow.errors import ConfigError
from lmpflow.io import runstate, store
from lmpflow.io.folder import RunFolder, write_json
from lmpflow.model import config
from lmpflow.model.config import Compress, Restart, Scene
from lmpflow.post import splice as sp
from lmpflow.post import transitions as tr
from lmpflow.simulate.hooks import RunHooks

log = logging.getLogger("lmpflow.studies.multirate")

RECORD = "multirate.json"

LEAD_TIME_MEASURED = 30.0
"""A ``lead_time`` the 1e-6 front supports (``benchmarks/multirate/lead.md``): the fast
passes at 10x and 100x saw each event they found at most 10.6 time units later than the full
1e-6 window (9 late of 13; the late shift is the same in time at both factors, 2.8-9.8 at
10x, 6.0 and 10.6 at 100x, not in p); 30 is 2.8x that. Not the default: the front at 1e-6
was measured with the default ``lead_p`` (``match_p``)."""
FAST = "fast"
SEGMENTS = "segments"


# --------------------------------------------------------------------------------------------
# The declaration


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class Checkpoints(_Strict):
    """Checkpoints of the fast pass across its window."""

    count: int = Field(40, ge=1, le=2000, description="checkpoints inside the window (the "
                       "window's start is one more)")
    spacing: Literal["p"] = Field("p", description="evenly spaced in p (in the jammed window "
                                  "p is close to linear in the strain)")


class Forget(_Strict):
    """How long a segment runs at the target rate before its samples count as at it."""

    tau: float = Field(10.0, gt=0, le=1e4, description="forgetting span in relaxation times")
    min_strain: float = Field(1e-5, ge=0, le=0.1, description="floor of the span (strain)")
    tau_prior: float | None = Field(None, gt=0, le=1e12, description="tau (time units) "
                                    "until measured; default m/gamma_n of the mean sphere")


class AfterEvent(_Strict):
    """How far past an event's end (its return from any undershoot) a segment runs.

    The end at the target rate is put where the fast pass's event, as long in time (the
    decay in time is the same at every rate: the chapter, Section 12.3.2.1) times
    ``duration_factor``, would end, and never beyond its end in strain at the fast rate:
    :math:`\\varepsilon_z = \\min(\\varepsilon_z^{fast}, \\varepsilon_a + k\\,(t_z - t_a)^{fast}
    \\dot\\varepsilon)`; then ``tau`` relaxation times or ``min_strain`` more. An event whose
    decay or undershoot reaches its segment's end is flagged (``truncated``).

    With ``cover_fast`` (the default) the segment runs to the fast event's end in strain
    all the same: the fast pass's decay spans ``fast_factor`` times the strain of the target
    rate's, and an event in it is not seen in the fast pass (measured: N = 1000, mu = 0.1, the
    full window at 1e-6 has events at p 0.02450 and 0.02552, the 1e-5 and 1e-4 passes only
    the first); its cost in steps, :math:`f\\,(t_z - t_a)^{fast}/\\Delta t`, does not grow as
    the target rate falls."""

    tau: float = Field(20.0, ge=0, le=1e5, description="in relaxation times")
    min_strain: float = Field(2e-4, ge=0, le=0.1, description="and at least this strain")
    duration_factor: float = Field(2.0, gt=0, le=1e6, description="k: the event's duration "
                                   "at the target rate in units of the fast pass's, in time")
    cover_fast: bool = Field(True, description="run to the fast event's end in strain (its "
                             "decay at the fast rate) all the same: an event there is hidden "
                             "in the fast pass (N = 1000, 1e-6: one of two) and seen only so")


class Baseline(_Strict):
    """Short segments between events that measure the target rate's baseline."""

    count: int = Field(2, ge=0, le=100)
    strain: float = Field(3e-4, gt=0, le=0.1, description="strain past the forgetting span")


class DetectorKeys(_Strict):
    """:class:`lmpflow.post.transitions.Detector` keys (its defaults)."""

    factor: float = Field(10.0, gt=1)
    noise_sigmas: float = Field(6.0, gt=0)
    end_factor: float = Field(2.0, gt=1)
    undershoot_factor: float = Field(1.5, gt=1)
    window: int = Field(101, ge=1, le=10**6)
    iterations: int = Field(3, ge=1, le=100)
    smooth: int = Field(5, ge=1, le=10**4)
    return_hold: int = Field(1, ge=1, le=10**4)

    def detector(self) -> tr.Detector:
        return tr.Detector(**self.model_dump())


class MultirateSpec(_Strict):
    """A multi-rate window study (see the module doc); ``folder``: where its file lives."""

    name: str = Field("multirate", pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,79}$")
    description: str = ""
    base: str = Field("default", min_length=1)
    set: Any = Field(default_factory=list)
    window: str = Field("window", min_length=1)
    target_rate: float = Field(gt=0, le=1.0)
    fast_factor: float = Field(10.0, gt=1, le=1e4)
    p_start: float | None = Field(None, gt=0, le=1.0, description="p at the window's start, "
                                  "where the stages do not say it")
    match_p: float = Field(5e-4, gt=0, le=1.0, description="an event found again within "
                           "this of its fast-pass onset p")
    lead_p: float | None = Field(None, ge=0, le=1.0, description="segments restart to see an "
                                 "event up to this much earlier in p than the fast pass "
                                 "(default match_p: the events it may match)")
    lead_time: float | None = Field(None, gt=0, le=1e9, description="instead of lead_p: "
                                    "the lead in time units of the fast pass, "
                                    ":data:`LEAD_TIME_MEASURED` validated at 10x and 100x")
    checkpoints: Checkpoints = Field(default_factory=Checkpoints)
    forget: Forget = Field(default_factory=Forget)
    after_event: AfterEvent = Field(default_factory=AfterEvent)
    baseline: Baseline = Field(default_factory=Baseline)
    detector: DetectorKeys = Field(default_factory=DetectorKeys)
    axes: dict[str, list[Any]] = Field(default_factory=dict, description="scene keys and "
                                       "their values: one window per combination "
                                       "(:mod:`lmpflow.studies.multirate_points`)")
    reuse_prepared: list[str] = Field(default_factory=list, description="axes keys (material "
                                      "or output) the points change after one shared "
                                      "preparation, as the chapter does for gamma_n, gamma_t")
    prepared: str | None = Field(None, min_length=1, description="a restart file of lmpflow "
                                 "(a checkpoint) the window starts from, in place of the "
                                 "stages before it (relative to this file)")
    folder: str = "."

    @model_validator(mode="after")
    def _one_lead(self) -> MultirateSpec:
        if self.lead_p is not None and self.lead_time is not None:
            raise ValueError(f"lead_p = {self.lead_p!r} and lead_time = {self.lead_time!r}: "
                             "give one of them (the lead in p, or in time at the fast rate)")
        return self

    def lead_strain(self, strain_onset: float, p_onset: float, strain_of_p: Any) -> float:
        """The earliest onset expected at the target rate, in strain: ``lead_time`` x the
        fast rate before the fast pass's onset, or the strain where p was ``lead_p``
        (default ``match_p``) lower (``strain_of_p``: p -> strain of the fast window)."""
        if self.lead_time is not None:
            return strain_onset - self.lead_time * self.fast_rate
        lead = self.match_p if self.lead_p is None else self.lead_p
        return min(float(strain_of_p(p_onset - lead)), strain_onset)

    @field_validator("axes")
    @classmethod
    def _axes(cls, axes: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for k, v in axes.items():
            if not v:
                raise ValueError(f"axes.{k} = []: an axis needs at least one value")
            if k.startswith("stages."):
                raise ValueError(f"axes.{k}: a stage key changes the fast pass's stages; "
                                 "the window's rate is target_rate (allowed: material, "
                                 "particles, integration, output keys)")
            same = [float(x) if isinstance(x, (int, float)) and not isinstance(x, bool)
                    else repr(x) for x in v]
            if len(set(same)) != len(v):
                raise ValueError(f"axes.{k} = {v!r}: a value is repeated")
        return axes  # each value is checked against the scene when the points expand

    @model_validator(mode="after")
    def _reuse_axes(self) -> MultirateSpec:
        for k in self.reuse_prepared:
            if k not in self.axes:
                raise ValueError(f"reuse_prepared = {self.reuse_prepared!r}: {k!r} is not an "
                                 f"axis (allowed: {sorted(self.axes)})")
            if not k.startswith(("material.", "output.")):
                raise ValueError(f"reuse_prepared: {k!r} cannot change after the packing is "
                                 "prepared (allowed: material and output keys)")
        return self

    @field_validator("set")
    @classmethod
    def _overrides(cls, v: Any) -> Any:
        try:
            config.typed(v)
        except ConfigError as err:
            raise ValueError(str(err)) from None
        return v

    @property
    def fast_rate(self) -> float:
        """fast_factor x target_rate, to 12 digits (10 x 1e-6 is 1e-5, not 9.999...e-06)."""
        return float(f"{self.fast_factor * self.target_rate:.12g}")


def _message(err: ValidationError) -> str:
    lines = []
    for e in err.errors():
        key = ".".join(str(x) for x in e["loc"])
        value = e.get("input")
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        if e["type"] in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
            msg = "out of range"
        ctx = e.get("ctx") or {}
        bound = ", ".join(f"{k} {v}" for k, v in ctx.items()
                          if k in ("gt", "ge", "lt", "le", "expected", "pattern"))
        shown = "" if isinstance(value, dict) or e["type"] == "missing" else f" = {value!r}"
        head = f"multirate key {key}{shown}" if key else "multirate"  # a rule on two keys
        lines.append(f"{head}: {msg}" + (f" (allowed: {bound})" if bound else ""))
    return "; ".join(lines)


def parse(raw: Any, folder: str | Path = ".") -> MultirateSpec:
    """``raw`` (a multirate TOML's table) as a spec; ConfigError naming key, value and range."""
    if not isinstance(raw, dict):
        raise ConfigError(f"multirate: a table of keys, not {type(raw).__name__}")
    if "folder" in raw:
        raise ConfigError("multirate key folder: unknown key (the file's own folder)")
    try:
        return MultirateSpec.model_validate({"folder": str(folder), **raw})
    except ValidationError as err:
        raise ConfigError(_message(err)) from None


def load_spec(path: str | Path) -> MultirateSpec:
    """Read a multirate TOML (a path, or a shipped name from ``inputs/multirate``)."""
    p = Path(path)
    if not p.exists():
        from lmpflow.resources import inputs_dir

        shipped = inputs_dir() / "multirate" / f"{p.name}.toml"
        if not shipped.exists():
            names = sorted(x.stem for x in (inputs_dir() / "multirate").glob("*.toml"))
            raise ConfigError(f"multirate {str(path)!r}: no such file; shipped: {names}")
        p = shipped
    try:
        raw = tomllib.loads(p.read_text())
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{p}: cannot be read ({err})") from None
    except ValueError as err:
        raise ConfigError(f"{p}: not valid TOML: {err}") from None
    return parse(raw, p.resolve().parent)


# --------------------------------------------------------------------------------------------
# The fast pass's scene


def base_scene(spec: MultirateSpec) -> Scene:
    """The base scene with ``set`` applied (ConfigError if invalid); with ``prepared``, its
    stages before the window replaced by a restart from that file."""
    beside = Path(spec.folder) / spec.base
    raw = config.apply_overrides(config.read_raw(beside if beside.is_file() else spec.base),
                                 config.typed(spec.set))
    if spec.prepared is not None:
        names = [st.get("name", st.get("type")) for st in raw["stages"]]
        if spec.window not in names:
            raise ConfigError(f"multirate key window = {spec.window!r}: no such stage in "
                              f"{spec.base!r}; allowed: {names}")
        path = (Path(spec.folder) / spec.prepared).resolve()
        raw["stages"] = [{"type": "restart", "name": "prepared", "path": str(path)},
                         *raw["stages"][names.index(spec.window):]]
    return config.from_dict(raw)


def start_pressure(scene: Scene, index: int) -> float | None:
    """p at the start of stage ``index`` where the stages say it: the last ``until_p`` of a
    compression, carried through checkpoints and restarts (a restart file's sidecar ``p``);
    None after a stage that ends at another p (until_phi, relax, decompress)."""
    p: float | None = None
    saved: dict[str, float | None] = {}
    for s in scene.stages[:index]:
        if isinstance(s, Compress):
            p = s.until_p
        elif isinstance(s, Restart):
            if s.checkpoint is not None:
                p = saved.get(s.checkpoint)
            else:
                meta = runstate.restart_metadata(s.path)  # type: ignore[arg-type]
                p = float(meta["p"]) if isinstance(meta.get("p"), (int, float)) else None
        elif s.type == "checkpoint":
            saved[s.name] = p
        else:
            p = None
    return p


@dataclass(frozen=True)
class Study:
    """A spec resolved against its scene: everything known before any run."""

    spec: MultirateSpec
    scene: Scene
    window_index: int
    p0: float
    p1: float

    @property
    def window(self) -> Compress:
        return self.scene.stages[self.window_index]  # type: ignore[return-value]

    def pressures(self) -> list[float]:
        """End pressures of the fast window's compress stages (the last is until_p)."""
        k = self.spec.checkpoints.count + 1
        return [self.p0 + (self.p1 - self.p0) * i / k for i in range(1, k + 1)]

    def stage_names(self) -> tuple[list[str], list[str]]:
        """(compress stage names, checkpoint stage names) of the fast window."""
        w, k = self.window.name, self.spec.checkpoints.count + 1
        width = len(str(k))
        return ([f"{w}_f{i:0{width}d}" for i in range(1, k + 1)],
                [f"{w}_c{i:0{width}d}" for i in range(k)])

    def fast_scene(self) -> Scene:
        """The fast pass (see the module doc), validated."""
        raw = self.scene.to_dict()
        stages = raw["stages"][:self.window_index]
        comp, ckpt = self.stage_names()
        win = raw["stages"][self.window_index]
        for c, f, p in zip(ckpt, comp, self.pressures()):
            stages.append({"type": "checkpoint", "name": c})
            stages.append({**win, "name": f, "strain_rate": self.spec.fast_rate, "until_p": p})
        raw["stages"] = stages
        raw["name"] = f"{self.scene.name}-fast"
        return config.from_dict(raw)

    def segment_scene(self, restart: Path, seg: sp.Segment, phi0: float) -> Scene:
        """One segment: restart from the fast checkpoint, compress at the target rate to the
        segment's end strain, :math:`\\phi = \\phi_0 e^{\\Delta\\varepsilon}`."""
        raw = self.scene.to_dict()
        win = dict(raw["stages"][self.window_index])
        win.pop("until_p", None)
        phi1 = phi0 * math.exp(seg.strain)
        raw["stages"] = [{"type": "restart", "name": "start", "path": str(restart)},
                         {**win, "name": "segment", "strain_rate": self.spec.target_rate,
                          "until_phi": phi1, "max_phi": max(win.get("max_phi", 0.95),
                                                            min(0.99, phi1 + 1e-3))}]
        raw["name"] = f"{self.scene.name}-{seg.start}"
        return config.from_dict(raw)

    def tau_prior(self) -> float:
        """:math:`m/\\gamma_n` of the mean sphere, :math:`m = \\frac43\\pi\\langle r\\rangle^3\\rho`
        (the time the contact damping takes to relax its velocity relative to its neighbours;
        8.4 at Table 12.1's values, where the probe measured 31 at N = 1000 and 6 at N = 300),
        unless given; :math:`m/\\gamma_b` without contact damping."""
        if self.spec.forget.tau_prior is not None:
            return self.spec.forget.tau_prior
        m = self.scene.material
        mass = 4 / 3 * math.pi * self.scene.particles.mean_radius ** 3 * m.density
        gamma = m.gamma_n if m.gamma_n > 0 else m.gamma_b
        return mass / gamma if gamma > 0 else 100.0

    def forget(self, tau: float) -> float:
        f = self.spec.forget
        return sp.forget_strain(tau, self.spec.target_rate, f.tau, f.min_strain)

    def after(self, tau: float) -> float:
        a = self.spec.after_event
        return max(a.tau * tau * self.spec.target_rate, a.min_strain)

    def window_strain_estimate(self) -> float:
        """Strain of the window before it is run: phi(p) = 0.64 + p/0.45 as
        :mod:`lmpflow.model.estimate` assumes."""
        return math.log((0.64 + self.p1 / 0.45) / (0.64 + self.p0 / 0.45))

    def steps(self, strain: float, rate: float) -> float:
        return strain / (rate * self.scene.integration.dt)


def resolve(spec: MultirateSpec) -> Study:
    """Check the spec against its scene before any work (ConfigError naming the key)."""
    if spec.axes:
        raise ConfigError(f"multirate {spec.name!r}: its [axes] make it one window per "
                          "point (lmpflow.studies.multirate_points); run each point's spec")
    scene = base_scene(spec)
    names = [s.name for s in scene.stages]
    if spec.window not in names:
        raise ConfigError(f"multirate key window = {spec.window!r}: no such stage in "
                          f"{spec.base!r}; allowed: {names}")
    i = names.index(spec.window)
    w = scene.stages[i]
    if not isinstance(w, Compress) or w.until_p is None:
        raise ConfigError(f"multirate key window = {spec.window!r}: a {w.type} stage"
                          f"{'' if not isinstance(w, Compress) else ' with until_phi'}; "
                          "allowed: a compress stage with until_p")
    if w.max_inertial is not None:
        raise ConfigError(f"multirate key window = {spec.window!r}: an adaptive rate "
                          "(max_inertial); allowed: a window at one fixed rate")
    if spec.fast_rate > 1.0:
        raise ConfigError(f"multirate keys target_rate = {spec.target_rate!r}, fast_factor = "
                          f"{spec.fast_factor!r}: the fast rate {spec.fast_rate:g} is above 1; "
                          "allowed: target_rate * fast_factor <= 1")
    try:
        p0 = spec.p_start if spec.p_start is not None else start_pressure(scene, i)
    except FileNotFoundError as err:  # a restart file (``prepared``) not written yet
        raise ConfigError(f"multirate key prepared = {spec.prepared!r}: {err}; allowed: an "
                          "lmpflow checkpoint with its .json beside it, or give p_start "
                          "(the window's start p)") from None
    if p0 is None:
        raise ConfigError(f"multirate key p_start: the stages before {spec.window!r} do not "
                          "say the window's start pressure; allowed: p_start = its p")
    if not p0 < w.until_p:
        raise ConfigError(f"multirate key p_start = {p0!r}: allowed range is below the "
                          f"window's until_p = {w.until_p!r}")
    study = Study(spec, scene, i, float(p0), float(w.until_p))
    study.fast_scene()  # validated here: the rates' step limits, names
    return study


# --------------------------------------------------------------------------------------------
# Running


@dataclass
class Outcome:
    """What :func:`run_study` produced."""

    out: Path
    record: dict[str, Any]
    spliced: pd.DataFrame | None = None
    flags: list[sp.Flag] = field(default_factory=list)


def ensure_run(scene: Scene, folder: Path, progress: bool = False,
               hooks: RunHooks | None = None) -> dict[str, Any]:
    """Run ``scene`` into ``folder`` unless it holds it finished; resume it if killed.
    Returns its ``state.json``. A folder holding another scene is refused. ``hooks``: the
    run's callbacks (:class:`lmpflow.simulate.hooks.RunHooks`)."""
    from lmpflow.simulate import runner

    rf = RunFolder(folder)
    state = rf.read_state() if rf.state.exists() else None
    if state is not None:
        stored = json.loads(rf.scene.read_text()) if rf.scene.exists() else state.get("config")
        if stored != scene.to_dict():
            raise ConfigError(f"{folder}: holds a run of another scene (this study's plan "
                              "changed); allowed: another --out, or delete the folder")
        if state.get("status") != "finished":
            log.info(f"multirate: resuming {folder}")
            runner.run(None, folder, resume=True, progress=progress, hooks=hooks)
    else:
        runner.run(scene, folder, progress=progress, redo_uncommitted=rf.uncommitted(),
                   hooks=hooks)
    return rf.read_state() or {}


def checkpoint_points(study: Study, fast: Path) -> list[sp.Point]:
    """The fast pass's window checkpoints, with :math:`\\varepsilon_v = \\ln(V_0\\phi/V_s)`."""
    pts = []
    for name in study.stage_names()[1]:
        meta = runstate.restart_metadata(str(RunFolder(fast).checkpoint(name)))
        strain = math.log(float(meta["v0"]) * float(meta["phi"]) / float(meta["vsolid"]))
        pts.append(sp.Point(name, strain, float(meta["p"]), float(meta["time"])))
    return pts


def fast_window(study: Study, fast: Path) -> pd.DataFrame:
    """The fast pass's window rows (its last branch, the window's compress stages)."""
    s = store.read_series(fast)
    comp = study.stage_names()[0]
    names = [x.name for x in study.fast_scene().stages]
    idx = [names.index(c) for c in comp]
    s = s[s["branch"] == s["branch"].max()]
    return s[s["stage"].isin(idx)].reset_index(drop=True)


def fast_events(study: Study, w: pd.DataFrame) -> tuple[list[sp.Event], tr.Transitions]:
    """Counted events of the fast window, in strain; the end is where the segment at the
    target rate must reach (:class:`AfterEvent`): the fast event's end (after the return from
    any undershoot) or, earlier, its duration in time x ``duration_factor`` at the target
    rate."""
    res = tr.detect(w["ek_ep"].to_numpy(), w["time"].to_numpy(), w["p"].to_numpy(),
                    study.spec.detector.detector(), w["step"].to_numpy())
    sv, t = w["strain_v"].to_numpy(), w["time"].to_numpy()
    k_dur = study.spec.after_event.duration_factor
    pmax = np.maximum.accumulate(w["p"].to_numpy())  # p(strain) made monotone

    def strain_of_p(p: float) -> float:
        return float(sv[min(int(np.searchsorted(pmax, p)), len(sv) - 1)])

    out = []
    for k, (_, e) in enumerate(tr.counted(res.events).iterrows()):
        a = int(e["onset"])
        end = min(max(int(e["end"]), int(e["return_index"])), len(sv) - 1)
        at_target = sv[a] + k_dur * (t[end] - t[a]) * study.spec.target_rate
        stop = sv[end] if study.spec.after_event.cover_fast else min(sv[end], at_target)
        out.append(sp.Event(k, float(sv[a]), float(stop),
                            float(e["p_onset"]), float(e["p_peak"]), float(e["peak_ratio"]),
                            float(sv[end]), study.spec.lead_strain(
                                float(sv[a]), float(e["p_onset"]), strain_of_p)))
    return out, res


def usable_points(points: list[sp.Point], res: tr.Transitions, w: pd.DataFrame
                  ) -> tuple[list[sp.Point], float]:
    """The checkpoints a segment may restart from: the window's start (its state is the
    full window's) and those past the fast pass's own start transient (the detector's
    ``initial`` run: the rate change from the preparation's rate), whose E_k still carries
    that earlier rate (measured at N = 1000: a checkpoint in it decays 3x slower, from a
    5x higher excess). Returns them and the strain where that transient ends."""
    ini = res.events[res.events["initial"].astype(bool)] if len(res.events) else res.events
    if not len(ini):
        return points, float(points[0].strain)
    sv = w["strain_v"].to_numpy()
    e = ini.iloc[0]
    end = float(sv[min(max(int(e["end"]), int(e["return_index"])), len(sv) - 1)])
    first = min(points, key=lambda c: c.strain)
    return [first] + [c for c in points if c is not first and c.strain >= end], end


def _segment_run(study: Study, fast: Path, seg: sp.Segment, points: dict[str, sp.Point],
                 out: Path, progress: bool, hooks: RunHooks | None = None
                 ) -> tuple[sp.Run, dict[str, Any]]:
    restart = RunFolder(fast).checkpoint(seg.start).resolve()
    phi0 = float(runstate.restart_metadata(str(restart))["phi"])
    scene = study.segment_scene(restart, seg, phi0)
    name = seg.name(study.spec.target_rate)
    folder = out / SEGMENTS / name
    state = ensure_run(scene, folder, progress, hooks)
    s = store.read_series(folder)
    s = s[s["stage"] == 1].reset_index(drop=True)
    return sp.Run(seg, name, s, 0.0), state


def _cost(state: dict[str, Any]) -> dict[str, float]:
    return {k: float(state.get(k, 0.0) or 0.0)
            for k in ("steps_run", "cpu_seconds", "wall_seconds")}


PROBE_TRIES = 4
"""Probes at most (each twice as long as the one before)."""


def probe_segment(study: Study, points: list[sp.Point], events: list[sp.Event],
                  window: tuple[float, float], tau: float, length: float | None = None
                  ) -> sp.Segment | None:
    """The baseline segment that measures tau: from a fast checkpoint (not the window's start),
    ``length`` (default 3 forgetting spans at ``tau`` plus a baseline's strain) in the largest
    event-free gap (else from the first fast checkpoint of the largest gap)."""
    fast_pts = [c for c in points if c.name != points[0].name] or points
    if length is None:
        length = 3 * study.forget(tau) + study.spec.baseline.strain
    segs = sp.plan(fast_pts, events, window, study.forget(tau), study.after(tau), 1, length)
    base = [s for s in segs if s.kind == "baseline"]
    if base:
        return sp.Segment("baseline", base[0].start, base[0].strain_start,
                          base[0].strain_start + length, (), False)
    # no gap holds it: from the first fast checkpoint of the largest gap between the event
    # segments (it may run into an event: its tau is then flagged by the check if unsettled)
    for a, z in sp.gaps_between([(s.strain_start, s.strain_stop) for s in segs], *window):
        inside = [c for c in fast_pts if a <= c.strain < z]
        if inside:
            c = inside[0]
            return sp.Segment("baseline", c.name, c.strain,
                              min(window[1], c.strain + length), (), False)
    return None


Probe = tuple[sp.Segment, tuple[sp.Run, dict[str, Any]] | None]
"""A probe segment, with its run and state (None where not run)."""


def measure_tau(study: Study, fast: Path, points: list[sp.Point], events: list[sp.Event],
                window: tuple[float, float], out: Path, progress: bool = False,
                say: Callable[[str], None] = lambda m: None, run: bool = True,
                hooks: RunHooks | None = None) -> tuple[float, list[Probe], sp.Flag | None]:
    """tau from the probes (see the module doc, step 3): (tau, [(probe, its run and state, or
    None where not run)], a flag where the prior was used). ``run = False`` (a dry run)
    stops at the first probe not finished."""
    spec = study.spec
    tau0 = study.tau_prior()
    tau, probes = tau0, list[Probe]()
    length = 3 * study.forget(tau0) + spec.baseline.strain
    by_name = {c.name: c for c in points}
    for _ in range(PROBE_TRIES):
        probe = probe_segment(study, points, events, window, tau0, length)
        if probe is None:
            break
        folder = RunFolder(out / SEGMENTS / probe.name(spec.target_rate))
        if not run and (folder.read_state() or {}).get("status") != "finished":
            probes.append((probe, None))
            return tau, probes, None
        say(f"multirate: probe segment {probe.name(spec.target_rate)} (tau)")
        got = _segment_run(study, fast, probe, by_name, out, progress, hooks)
        probes.append((probe, got))
        pr = got[0]
        fit, _ = sp.rate_drop_tau(pr.series["time"].to_numpy(), pr.series["ek_ep"].to_numpy())
        ok = bool(np.isfinite(fit) and fit > 0)
        if ok and study.forget(fit) + spec.baseline.strain <= probe.strain + 1e-15:
            return fit, probes, None
        if probe.strain < length - 1e-12:  # at the window's end: no longer probe fits
            tau = fit if ok else tau0
            break
        length *= 2
    if probes and tau == tau0:
        return tau0, probes, sp.Flag(
            "tau", None, probes[-1][0].name(spec.target_rate), "the rate-drop transient of "
            f"the probe could not be fitted within it: the prior tau = {tau0:.4g} was used")
    return tau, probes, None


def run_study(spec: MultirateSpec, out: str | Path, progress: bool = False,
              say: Callable[[str], None] = lambda m: None,
              hooks: RunHooks | None = None) -> Outcome:
    """Run (or resume, or reuse) the whole study into ``out`` (see the module doc).
    ``hooks``: callbacks of every segment's run (not the fast pass's)."""
    study = resolve(spec)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record: dict[str, Any] = {"spec": spec.model_dump(), "p_window": [study.p0, study.p1]}
    fast = out / FAST
    say(f"multirate: fast pass at {spec.fast_rate:g} -> {fast}")
    fstate = ensure_run(study.fast_scene(), fast, progress)
    w = fast_window(study, fast)
    points = checkpoint_points(study, fast)
    window = (points[0].strain, float(w["strain_v"].iloc[-1]))
    events, fres = fast_events(study, w)
    points, initial_end = usable_points(points, fres, w)
    say(f"multirate: {len(events)} event(s) in the fast window at p_onset "
        f"{[round(e.p_onset, 5) for e in events]}; {len(points)} checkpoints usable")
    tau0 = study.tau_prior()
    flags: list[sp.Flag] = []
    by_name = {c.name: c for c in points}
    runs: dict[str, tuple[sp.Run, dict[str, Any]]] = {}
    tau, probes, flag = measure_tau(study, fast, points, events, window, out, progress, say,
                                    hooks=hooks)
    for seg, got in probes:
        if got is not None:
            runs[got[0].name] = got  # at the target rate: kept as segments
    probe_names = {p.name(spec.target_rate) for p, _ in probes}
    if flag is not None:
        flags.append(flag)
    forget, after = study.forget(tau), study.after(tau)
    segs = sp.plan(points, events, window, forget, after, spec.baseline.count,
                   spec.baseline.strain, given=[p for p, _ in probes[-1:]])
    say(f"multirate: tau = {tau:.4g} (prior {tau0:.4g}), forgetting strain {forget:.3g}; "
        f"{len(segs)} segment(s)")
    for seg in segs:
        name = seg.name(spec.target_rate)
        if name not in runs:
            say(f"multirate: segment {name} ({seg.kind}, strain {seg.strain:.3g})")
            runs[name] = _segment_run(study, fast, seg, by_name, out, progress, hooks)
    seg_runs = [sp.Run(r.segment, r.name, r.series, forget) for r, _ in runs.values()]
    spliced = sp.splice(w, seg_runs, spec.target_rate, spec.fast_rate)
    base_parts = [r.series[r.series["strain_v"] >= r.target_from]["ek_ep"]
                  for r in seg_runs if r.segment.kind == "baseline"]
    base_parts = [b for b in base_parts if len(b)]
    level = float(np.median(pd.concat(base_parts))) if base_parts else math.nan
    checks, cflags = sp.check(events, seg_runs, spec.detector.detector(), spec.match_p, level)
    flags += cflags
    # costs: the fast window's steps (not its preparation) and the segments'
    win_steps = float(w["step"].iloc[-1] - w["step"].iloc[0]) if len(w) else 0.0
    seg_cost = {n: _cost(st) for n, (_, st) in runs.items()}
    seg_steps = sum(c["steps_run"] for c in seg_cost.values())
    full = study.steps(window[1] - window[0], spec.target_rate)
    fc = _cost(fstate)
    sec_per_step = fc["cpu_seconds"] / fc["steps_run"] if fc["steps_run"] else math.nan
    record.update({
        "tau": tau, "tau_prior": tau0, "forget_strain": forget, "after_strain": after,
        "fast_initial_end": initial_end,
        "target_level": level, "window_strain": [window[0], window[1]],
        "checkpoints": [vars(c) for c in points],
        "events": [vars(e) for e in events],
        "segments": [{**r.segment.to_dict(), "name": r.name, "forget": r.forget,
                      "target_from": r.target_from, "probe": r.name in probe_names,
                      **seg_cost[r.name]} for r in seg_runs],
        "found": {sc.name: {str(k): v for k, v in sc.found.items()} for sc in checks},
        "settle": {sc.name: sc.settle for sc in checks},
        "target_events": {sc.name: sc.events[["p_onset", "p_peak", "peak_ratio",
                                               "undershoot"]].to_dict("records")
                          for sc in checks if len(sc.events)},
        "cost": {"fast_window_steps": win_steps, "segment_steps": seg_steps,
                 "multirate_steps": win_steps + seg_steps, "full_window_steps": full,
                 "speedup": full / (win_steps + seg_steps) if win_steps + seg_steps else
                 math.nan, "fast_pass": fc, "cpu_seconds_per_step_fast": sec_per_step},
        "provenance_counts": spliced["provenance"].value_counts().to_dict(),
        "flags": [vars(f) for f in flags], "flagged": bool(flags),
    })
    _write_table(spliced, out / "spliced.csv")  # each whole: a reader never sees half
    _write_table(_events_table(events, checks, seg_runs), out / "events.csv")
    _write_table(segment_events(checks, seg_runs, out), out / "segment_events.csv")
    write_json(out / RECORD, jsonable(record))
    try:
        figure(spliced, w, out / "window.png", events)
    except Exception as err:  # a figure never fails the study
        log.warning(f"multirate: no figure: {err}")
    return Outcome(out, record, spliced, flags)


def _events_table(events: list[sp.Event], checks: list[sp.SegmentCheck],
                  runs: list[sp.Run]) -> pd.DataFrame:
    rows = []
    for e in events:
        row = {**vars(e), "segment": None, "found": False, "p_onset_target": math.nan,
               "peak_ratio_target": math.nan, "undershoot_target": None}
        for sc, r in zip(checks, runs):
            if e.index in sc.found:
                row["segment"] = sc.name
                j = sc.found[e.index]
                if j is not None:
                    hit = sc.events.iloc[j]
                    row.update(found=True, p_onset_target=float(hit["p_onset"]),
                               peak_ratio_target=float(hit["peak_ratio"]),
                               undershoot_target=bool(hit["undershoot"]))
        rows.append(row)
    cols = [f.name for f in dataclasses.fields(sp.Event)] + [
        "segment", "found", "p_onset_target", "peak_ratio_target", "undershoot_target"]
    return pd.DataFrame(rows, columns=cols)  # the header also without events


def segment_events(checks: list[sp.SegmentCheck], runs: list[sp.Run], out: Path
                   ) -> pd.DataFrame:
    """Every counted event of every segment's target part, with all the detector's columns
    (:data:`lmpflow.post.transitions.EVENT_COLUMNS`: peak over the baseline, decay rates,
    undershoot depth and duration, the steps before and after for the contact snapshots),
    its segment, the segment's run folder and the fast event it matches (-1: none). The
    index columns (onset, peak, end, ...) count rows of the segment's target part."""
    rows = []
    for sc, r in zip(checks, runs):
        match = {j: k for k, j in sc.found.items() if j is not None}
        for j, (_, e) in enumerate(sc.events.iterrows()):
            rows.append({**e.to_dict(), "segment": r.name, "kind": r.segment.kind,
                         "folder": str(out / SEGMENTS / r.name), "fast_event": match.get(j, -1)})
    return pd.DataFrame(rows, columns=[*tr.EVENT_COLUMNS, "strain_onset", "part_rows",
                                       "segment", "kind",
                                       "folder", "fast_event"])


@dataclass(frozen=True)
class Result:
    """A finished study as later steps read it (:func:`read`)."""

    record: dict[str, Any]
    spliced: pd.DataFrame
    events: pd.DataFrame
    """The fast pass's events and whether each was found again (``events.csv``)."""
    segment_events: pd.DataFrame
    """The events at the target rate (``segment_events.csv``)."""

    @property
    def flagged(self) -> bool:
        return bool(self.record.get("flags"))


def read(out: str | Path) -> Result:
    """A finished study's outputs (ConfigError when ``out`` holds none)."""
    out = Path(out)
    if not (out / RECORD).exists():
        raise ConfigError(f"{out}: no multirate study here (no {RECORD}); run lmpflow "
                          "multirate FILE --out DIR first")
    rec = json.loads((out / RECORD).read_text())
    return Result(rec, pd.read_csv(out / "spliced.csv"), _read_table(out / "events.csv"),
                  _read_table(out / "segment_events.csv"))


def _write_table(df: pd.DataFrame, path: Path) -> None:
    """``df`` as CSV, through a temporary file of this process renamed into place."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    df.to_csv(tmp, index=False)
    os.replace(tmp, path)


def _read_table(path: Path) -> pd.DataFrame:
    """A CSV table; an empty one (a study without events written before the tables kept
    their header) as an empty frame."""
    try:
        return pd.read_csv(path)
    except pd.errors.EmptyDataError:
        return pd.DataFrame()


def jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.bool_):
        return bool(x)
    return x


# --------------------------------------------------------------------------------------------
# Dry run


def dry_run(spec: MultirateSpec, out: str | Path) -> str:
    """The plan and its cost against the full window at the target rate, without running:
    the fast pass's stages; where the fast pass (and the probe) are in ``out`` already, the
    events and the planned segments too."""
    study = resolve(spec)
    out = Path(out)
    dt = study.scene.integration.dt
    n = study.scene.particles.n
    lines = [f"multirate study {spec.name}: window {spec.window!r} p {study.p0:g} -> "
             f"{study.p1:g}, target rate {spec.target_rate:g}, fast pass "
             f"{spec.fast_rate:g} ({spec.fast_factor:g}x), {spec.checkpoints.count + 1} "
             f"checkpoints, N = {n}, dt = {dt:g}"]
    fast = out / FAST
    done = (RunFolder(fast).read_state() or {}).get("status") == "finished" if RunFolder(
        fast).state.exists() else False
    tau = study.tau_prior()
    if not done:
        strain = study.window_strain_estimate()
        full = study.steps(strain, spec.target_rate)
        fw = study.steps(strain, spec.fast_rate)
        lead = spec.match_p if spec.lead_p is None else spec.lead_p
        lead_strain = (spec.lead_time * spec.fast_rate if spec.lead_time is not None
                       else lead / (0.45 * (0.64 + study.p1 / 0.45)))  # d eps/dp of phi(p)
        runup = strain / (2 * (spec.checkpoints.count + 1))  # from the checkpoint before
        per_event = study.steps(runup + lead_strain + study.forget(tau) + study.after(tau),
                                spec.target_rate)
        cover = ("; more through its decay at the fast rate: cover_fast"
                 if spec.after_event.cover_fast else "")
        lines += [f"  fast pass not run yet: window strain ~{strain:.3g} (estimated)",
                  f"  full window at the target rate: {full:.3g} steps",
                  f"  fast window: {fw:.3g} steps; then per event at least {per_event:.3g} "
                  f"steps (run-up from the checkpoint before it, half a spacing on average, "
                  f"{runup:.3g} + lead {lead_strain:.3g} + forget {study.forget(tau):.3g} + "
                  f"after {study.after(tau):.3g} strain at the prior tau = {tau:.3g}{cover});"
                  " the probe and "
                  f"{spec.baseline.count} baseline segment(s) "
                  f"~{study.steps(study.forget(tau) + spec.baseline.strain, spec.target_rate):.3g}"
                  " steps each",
                  f"  break-even: {max(0.0, (full - fw) / max(per_event, 1)):.1f} events"]
        return "\n".join(lines)
    w = fast_window(study, fast)
    points = checkpoint_points(study, fast)
    window = (points[0].strain, float(w["strain_v"].iloc[-1]))
    events, fres = fast_events(study, w)
    points, _ = usable_points(points, fres, w)
    tau, probes, _ = measure_tau(study, fast, points, events, window, out, run=False)
    segs = sp.plan(points, events, window, study.forget(tau), study.after(tau),
                   spec.baseline.count, spec.baseline.strain, given=[p for p, _ in probes[-1:]])
    names = {x.name(spec.target_rate) for x in segs}
    segs += [p for p, _ in probes if p.name(spec.target_rate) not in names]
    full = study.steps(window[1] - window[0], spec.target_rate)
    fw = float(w["step"].iloc[-1] - w["step"].iloc[0])
    seg_steps = sum(study.steps(s.strain, spec.target_rate) for s in segs)
    lines.append(f"  fast pass done: {len(events)} event(s) at p_onset "
                 f"{[round(e.p_onset, 5) for e in events]}; tau = {tau:.4g}")
    for s in segs:
        st = RunFolder(out / SEGMENTS / s.name(spec.target_rate))
        status = (st.read_state() or {}).get("status", "?") if st.state.exists() else "to run"
        lines.append(f"  {s.kind:8s} {s.name(spec.target_rate)}: strain {s.strain:.3g}, "
                     f"{study.steps(s.strain, spec.target_rate):.3g} steps, events "
                     f"{list(s.events)} [{status}]")
    total = fw + seg_steps
    lines.append(f"  cost: fast window {fw:.3g} + segments {seg_steps:.3g} = {total:.3g} steps "
                 f"against {full:.3g} for the full window ({full / total:.1f}x)")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Figure


def figure(spliced: pd.DataFrame, fast: pd.DataFrame, path: str | Path,
           events: list[sp.Event] | None = None) -> Path:
    """E_k/E_p against p of the spliced window: target samples black, transient orange, the
    fast pass's grey, with grey spans over every stretch not simulated at the target rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.2))
    ax.semilogy(fast["p"], fast["ek_ep"], color="0.75", lw=0.8, label="fast pass")
    colors = {"target": "k", "transient": "tab:orange", "fast": "0.55"}
    for prov, c in colors.items():
        part = spliced[spliced["provenance"] == prov]
        for _, seg in part.groupby("segment", sort=False):
            ax.semilogy(seg["p"], seg["ek_ep"], color=c, lw=1.0 if prov == "target" else 0.8)
        ax.plot([], [], color=c, label=prov)
    shade(ax, spliced)
    for e in events or []:
        ax.axvline(e.p_onset, color="tab:red", lw=0.5, ls=":")
    ax.set_xlabel("p")
    ax.set_ylabel("$E_k/E_p$")
    ax.set_title("multi-rate window (grey: not simulated at the target rate)")
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def shade(ax: Any, spliced: pd.DataFrame, x: str = "p", color: str = "0.85") -> None:
    """Grey spans over the stretches of ``spliced`` (ordered along ``x``) not simulated at
    the target rate: any figure of a multi-rate window marks them so (Figures 12.3-12.6)."""
    v = spliced[x].to_numpy()
    nt = (spliced["provenance"] != "target").to_numpy()
    for a, z in sp_runs(nt):
        ax.axvspan(v[a], v[min(z, len(v) - 1)], color=color, alpha=0.6, lw=0, zorder=0)


def sp_runs(flag: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of the runs of True."""
    d = np.diff(np.concatenate([[0], flag.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def dumps(record: dict[str, Any]) -> str:
    return json.dumps(jsonable(record), indent=1)
