"""Describe a scene: material, particles, integration, outputs and the protocol stages.

Frozen pydantic models, validated on construction; no I/O except :func:`load` (which reads the
config files): validation reads no file. A config error is raised as :class:`ConfigError`
naming the key, the value and the allowed range, before any file is written or LAMMPS is
started. What only the files a scene names can tell (the volume fraction a restart file starts
from) is checked after describing, by :func:`lmpflow.simulate.inputs.resolve`, through
:func:`with_restart_phi`.
"""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StringConstraints,
    ValidationError,
    ValidationInfo,
    model_validator,
)

from lmpflow.errors import ConfigError, DamagedFileError
from lmpflow.model import inherit, physics, presets

STAGE_NAME = r"^[A-Za-z][A-Za-z0-9_]{0,47}$"
StageName = Annotated[str, StringConstraints(pattern=STAGE_NAME)]
"""A stage name: it becomes part of LAMMPS variable names and of checkpoint file names, so
letters, digits and underscores only, starting with a letter (at most 48)."""
SceneName = Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,79}$")]
"""A scene name (the default run folder, a deck comment): file-safe characters only."""
RESERVED_STAGE_NAMES = ("last", "resume")
"""``checkpoints/last.restart`` is the resume checkpoint; ``resume`` the resume block."""


TINY, HUGE = 1e-100, 1e100
"""Magnitudes allowed for stiffness, density, damping and time step: beyond them the derived
masses, collision times and damping rates overflow or underflow."""
LENGTH_RANGE = (1e-30, 1e30)
"""Radii: the box volume (N r^3 / phi) stays finite."""
MAX_STAGE_STEPS = 10**12
"""Steps a compression or decompression may take at its (minimum) rate."""


class _Model(BaseModel):
    """Strict types: a bool or a string is not a number (``true`` never becomes 1), and an
    integer key takes an integer (or a float with an integral value, such as ``1e6``)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)

    @model_validator(mode="before")
    @classmethod
    def _integral_floats(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        ints = {k for k, f in cls.model_fields.items() if f.annotation in (int, int | None)}
        return {k: int(v) if (k in ints and type(v) is float and v.is_integer()
                              and abs(v) < 2**63) else v for k, v in data.items()}


class Material(_Model):
    """Contact and damping parameters (chapter Table 12.1, eqs. 12.1-12.6)."""

    kn: float = Field(1e5, ge=TINY, le=HUGE, description="normal stiffness k_n")
    kt_over_kn: float = Field(0.2, ge=0, le=10, description="tangential stiffness k_t/k_n")
    mu: float = Field(0.1, ge=0, le=100, description="Coulomb friction coefficient")
    gamma_n: float = Field(1000.0, ge=0, le=HUGE,
                           description="normal viscosity gamma_n (constant)")
    gammat_over_gamman: float = Field(0.2, ge=0, le=1e4, description="gamma_t/gamma_n")
    gammab_over_gamman: float = Field(0.1, ge=0, le=1e4, description="background gamma_b/gamma_n")
    gammabr_over_gamman: float = Field(0.02, ge=0, le=1e4,
                                       description="background torque gamma_br/gamma_n")
    density: float = Field(2000.0, ge=TINY, le=HUGE, description="particle density rho")
    contact_lever: Literal["radius", "contact_point"] = Field(
        "radius", description="the spin's lever in the contact's tangential velocity: 'radius' "
        "= r_i w_i + r_j w_j (LAMMPS's pair granular; a rolling contact slips by "
        "(delta/2)(w_i + w_j) x n), 'contact_point' = (r - delta/2) w, MercuryDPM's, the torque "
        "arm's (benchmarks/mercury/two_particle.md); the lmpflow/hooke plugin only")

    @model_validator(mode="after")
    def _tangential_spring(self) -> "Material":
        if self.mu > 0 and self.kt_over_kn == 0:
            raise ValueError(f"material.kt_over_kn = 0 with material.mu = {self.mu!r}: a "
                             "frictional contact needs a tangential spring; allowed: "
                             "kt_over_kn > 0 (up to 10), or mu = 0")
        return self

    @property
    def kt(self) -> float:
        return self.kt_over_kn * self.kn

    @property
    def gamma_t(self) -> float:
        return self.gammat_over_gamman * self.gamma_n

    @property
    def gamma_b(self) -> float:
        return self.gammab_over_gamman * self.gamma_n

    @property
    def gamma_br(self) -> float:
        return self.gammabr_over_gamman * self.gamma_n


class Particles(_Model):
    """Polydisperse spheres: radii uniform in [r_min, r_max], r_max/r_min = width, <r> = mean."""

    n: int = Field(4096, ge=2, le=50_000_000)
    mean_radius: float = Field(1.0, ge=LENGTH_RANGE[0], le=LENGTH_RANGE[1])
    width: float = Field(3.0, ge=1.0, le=100.0, description="r_max/r_min")
    seed: int = Field(1, ge=1, le=900_000_000)

    @property
    def r_min(self) -> float:
        """:math:`r_{min} = 2\\langle r\\rangle/(1+w)`."""
        return 2.0 * self.mean_radius / (1.0 + self.width)

    @property
    def r_max(self) -> float:
        return self.width * self.r_min

    @property
    def d(self) -> float:
        """Pressure length scale d = 2<r> (p = P d / k_n)."""
        return 2.0 * self.mean_radius


class Integration(_Model):
    """Time step, neighbour lists and parallel settings."""

    dt: float = Field(0.0037, ge=TINY, le=HUGE)
    skin: float = Field(0.1, gt=0, le=10, description="neighbour skin (length units); 0.1 "
                        "measured fastest (BENCHMARKS.md), rebuilds checked every step")
    newton: bool = Field(True, description="each contact evaluated once where one process "
                         "holds both spheres, its reaction applied there: pair granular with "
                         "LAMMPS's newton on; the plugin in its images mode (LAMMPS's newton "
                         "off for pairs, the plugin applies the reaction, nothing is summed "
                         "back: faster on 1 and 2 ranks, BENCHMARKS.md); false: LAMMPS's newton "
                         "off, a contact across a boundary evaluated from both sides")
    pair: Literal["auto", "lmpflow", "granular"] = Field(
        "auto", description="contact engine: 'lmpflow' = the lmpflow/hooke plugin (same model "
        "and forces, faster: BENCHMARKS.md), 'granular' = LAMMPS pair granular, 'auto' = the "
        "engine that wrote the restart file a scene starts from, else the plugin where it builds")
    force_unstable: bool = Field(False, description="run even where the stability check refuses")


class Output(_Model):
    """What is sampled, and how often (in time steps)."""

    sample_every: int = Field(1000, ge=1, le=10**9, description="series sampling cadence")
    contacts_every: int = Field(0, ge=0, le=10**12,
                                description="per-contact snapshot cadence; 0 = off")
    checkpoint_every: int = Field(500_000, ge=0, le=10**12, description="0 = stage ends only")
    rattler_min_contacts: int | None = Field(
        None, ge=1, le=12, description="None: d+1 = 4 if mu = 0, else 2 (frictional minimum)")
    flush_every: int = Field(100, ge=1, le=10**6, description="samples buffered per HDF5 write")
    dump_every: int = Field(0, ge=0, le=10**12,
                            description="LAMMPS custom dump (dump.lammpstrj) cadence; 0 = off")


class Generate(_Model):
    """Random non-overlapping gas at volume fraction ``phi`` with random velocities."""

    type: Literal["generate"]
    name: StageName = "generate"
    phi: float = Field(0.1, gt=0, le=0.3)
    velocity: float = Field(0.01, ge=0, le=1e3, description="rms speed of the initial gas")


class _Deform(_Model):
    """Shared keys of the stages that change the volume at a true volumetric rate."""

    strain_rate: float = Field(gt=0, le=1.0, description="rate; the minimum rate when "
                               "max_inertial is given")
    max_inertial: float | None = Field(None, gt=0, le=1.0, description="adapt the rate "
                                       "between chunks to keep I_v <= this (see max_rate)")
    max_rate: float | None = Field(None, gt=0, le=1.0, description="fastest adapted rate")
    slow_below_p: float | None = Field(None, gt=0, le=1.0, description="below this pressure "
                                       "the adapted rate keeps I_v <= slow_max_inertial")
    slow_max_inertial: float | None = Field(None, gt=0, le=1.0, description="the tighter "
                                            "I_v bound below slow_below_p (near jamming)")
    check_every: int = Field(10, ge=1, le=10**6, description="steps between until_p checks")

    @model_validator(mode="after")
    def _adaptive(self) -> "_Deform":
        if (self.max_inertial is None) != (self.max_rate is None):
            raise ValueError("give both max_inertial and max_rate (an adaptive rate), or "
                             "neither")
        if (self.slow_below_p is None) != (self.slow_max_inertial is None):
            raise ValueError("give both slow_below_p and slow_max_inertial, or neither")
        if self.slow_max_inertial is not None:
            if self.max_inertial is None:
                raise ValueError("slow_max_inertial needs an adaptive rate (max_inertial and "
                                 "max_rate)")
            if not self.slow_max_inertial <= self.max_inertial:
                raise ValueError(f"slow_max_inertial = {self.slow_max_inertial!r}: allowed "
                                 f"range is at most max_inertial = {self.max_inertial!r} "
                                 "(equal: no slower part)")
            until_p = getattr(self, "until_p", None)
            if isinstance(self, Decompress) and until_p is not None and not (
                    self.slow_below_p > until_p):
                raise ValueError(f"slow_below_p = {self.slow_below_p!r}: allowed range is "
                                 f"above until_p = {until_p!r} (else the slow bound never "
                                 "applies)")
        if self.max_rate is not None and self.max_rate <= self.strain_rate:
            raise ValueError(f"max_rate = {self.max_rate!r}: allowed range is above "
                             f"strain_rate = {self.strain_rate!r}")
        return self

    @model_validator(mode="after")
    def _one_target(self) -> "_Deform":
        if (getattr(self, "until_phi", None) is None) == (getattr(self, "until_p", None) is None):
            raise ValueError("give exactly one of until_phi, until_p")
        return self


class Compress(_Deform):
    """Isotropic compression at a true volumetric rate: V = V0 exp(-rate t).

    With ``max_inertial`` the rate is chosen between chunks (every ``output.sample_every``
    steps) as min(max_rate, max(strain_rate, I_max sqrt(P/rho)/d)) from the last sample's
    pressure (:func:`lmpflow.model.physics.adaptive_rate`): slow through jamming, fast above it.
    With ``slow_below_p`` the bound is ``slow_max_inertial`` where p < slow_below_p.
    """

    type: Literal["compress"]
    name: StageName
    until_phi: float | None = Field(None, gt=0, lt=1.0)
    until_p: float | None = Field(None, gt=0, le=1.0)
    max_phi: float = Field(0.95, gt=0, lt=1.0, description="cap when running until_p")


class Decompress(_Deform):
    """Isotropic decompression at a true volumetric rate: V = V0 exp(+rate t), until the
    pressure falls to ``until_p`` (the packing unjams: the chapter's phi_J is where p becomes
    zero on unloading) or phi to ``until_phi``; never below ``min_phi``."""

    type: Literal["decompress"]
    name: StageName
    until_phi: float | None = Field(None, gt=0, lt=1.0)
    until_p: float | None = Field(None, ge=0, le=1.0, description="stop when p <= this")
    min_phi: float = Field(0.3, gt=0, lt=1.0, description="cap when running until_p")


class Relax(_Model):
    """Fixed volume until every given criterion holds, or max_steps."""

    type: Literal["relax"]
    name: StageName
    max_steps: int = Field(ge=1, le=10**12)
    until_ke: float | None = Field(None, gt=0, description="mean translational KE per particle")
    until_p: float | None = Field(None, gt=0)
    until_ek_ep: float | None = Field(None, gt=0, description="checked between chunks")
    check_every: int = Field(100, ge=1, le=10**6)


class Checkpoint(_Model):
    """Write the full state (with contact history) under this stage's name."""

    type: Literal["checkpoint"]
    name: StageName


class Restart(_Model):
    """Continue from a checkpoint of this scene (``checkpoint``) or a restart file (``path``)."""

    type: Literal["restart"]
    name: StageName
    checkpoint: str | None = None
    path: str | None = None

    @model_validator(mode="after")
    def _one_source(self) -> "Restart":
        if (self.checkpoint is None) == (self.path is None):
            raise ValueError("give exactly one of checkpoint, path")
        if self.path is not None and not _lammps_path(self.path):
            raise ValueError(f"path = {self.path!r}: LAMMPS reads ASCII paths without line "
                             "breaks, triple quotes or a quote at either end only; allowed: "
                             "such a path (move or link the file)")
        return self


def _lammps_path(path: str) -> bool:
    """A path a LAMMPS command can name: ASCII (LAMMPS refuses other bytes), no line break
    (it would end the command), no triple quote and no quote at either end (the quoting of
    lmpflow.deck.templates)."""
    return (path.isascii() and not any(s in path for s in ("\n", "\r", '"""'))
            and not path.startswith('"') and not path.endswith('"'))


Stage = Annotated[Union[Generate, Compress, Decompress, Relax, Checkpoint, Restart],
                  Field(discriminator="type")]
_STAGE_MODELS = {"generate": Generate, "compress": Compress, "decompress": Decompress,
                 "relax": Relax, "checkpoint": Checkpoint, "restart": Restart}
"""The stage models by their ``type`` (for the keys a misspelt one may have meant)."""


class Scene(_Model):
    """A whole run: what it simulates and the protocol it follows."""

    name: SceneName = "scene"
    material: Material = Material()
    particles: Particles = Particles()
    integration: Integration = Integration()
    output: Output = Output()
    stages: list[Stage] = Field(min_length=1)

    @model_validator(mode="after")
    def _protocol(self, info: ValidationInfo) -> "Scene":
        names = [s.name for s in self.stages]
        reserved = sorted({n for n in names if n.lower() in RESERVED_STAGE_NAMES})
        if reserved:
            raise ValueError(f"stage names {reserved}: reserved for lmpflow's own files; "
                             f"allowed: any other name")
        lower = [n.lower() for n in names]  # checkpoint files collide on case-blind disks
        dup = {n for n in names if lower.count(n.lower()) > 1}
        if dup:
            raise ValueError(f"stage names must be unique; repeated: {sorted(dup)}")
        first = self.stages[0]
        if not isinstance(first, (Generate, Restart)):
            raise ValueError("the first stage must be 'generate' or 'restart'")
        # phi is a lower bound on the volume fraction at each point of the protocol
        checkpoints: dict[str, tuple[float | None, str]] = {}
        phi: float | None = first.phi if isinstance(first, Generate) else None
        src = f"stages.{first.name}.phi"  # the key that set phi (named in messages)
        for i, s in enumerate(self.stages):
            where = f"stages.{s.name}"
            if isinstance(s, Generate) and i > 0:
                raise ValueError(f"{where}: 'generate' may only be the first stage")
            if isinstance(s, Restart) and s.checkpoint is not None:
                if s.checkpoint not in checkpoints:
                    raise ValueError(f"{where}.checkpoint = {s.checkpoint!r}: allowed values are "
                                     f"earlier checkpoint stages {sorted(checkpoints)}"
                                     + did_you_mean(s.checkpoint, checkpoints))
                phi, src = checkpoints[s.checkpoint]
            if isinstance(s, Restart) and s.path is not None:
                # the file's phi where resolve passed it (with_restart_phi), else unknown
                phi, src = _restart_phi(info, s.name), f"{where}.path"
            if isinstance(s, Checkpoint):
                checkpoints[s.name] = (phi, src)
            if isinstance(s, (Compress, Decompress)) and phi is not None:
                self._check_steps(s, phi, src)
            if isinstance(s, Compress):
                target, key = ((s.until_phi, "until_phi") if s.until_phi is not None
                               else (s.max_phi, "max_phi"))
                if phi is not None and target <= phi:
                    raise ValueError(f"{where}.{key} = {target:g}: allowed range is above the "
                                     f"current phi = {phi:g} (set by {src})")
                if s.until_phi is not None:
                    phi, src = s.until_phi, f"{where}.until_phi"
            if isinstance(s, Decompress):
                phi, src = ((s.until_phi, f"{where}.until_phi") if s.until_phi is not None
                            else (s.min_phi, f"{where}.min_phi"))
        errors = self._stability_errors()
        if errors and not self.integration.force_unstable:
            raise ValueError("; ".join(errors) + " (set integration.force_unstable = true to run "
                                                 "anyway)")
        return self

    @model_validator(mode="after")
    def _contact_lever(self) -> "Scene":
        if self.material.contact_lever != "radius" and self.integration.pair == "granular":
            raise ValueError(f"material.contact_lever = {self.material.contact_lever!r} with "
                             "integration.pair = 'granular': LAMMPS's pair granular takes the "
                             "full radii; allowed: contact_lever = 'radius', or integration.pair "
                             "= 'lmpflow' or 'auto' (the lmpflow/hooke plugin)")
        return self

    def _inputs(self) -> str:
        """The keys the derived quantities are made of, with their values (for messages)."""
        m, p = self.material, self.particles
        return (f"material.kn = {m.kn!r}, material.gamma_n = {m.gamma_n!r}, material.density = "
                f"{m.density!r}, particles.mean_radius = {p.mean_radius!r}, particles.width = "
                f"{p.width!r}, integration.dt = {self.integration.dt!r}")

    def _stability_errors(self) -> list[str]:
        """Refusals of the time-step and damping checks; ValueError naming the keys when the
        derived quantities overflow or the contact is overdamped."""
        try:
            derived = self.derived()
            bad = [k for k, v in vars(derived).items() if isinstance(v, float) and not (
                math.isfinite(v) and v >= 0)]
            if bad:
                raise ArithmeticError(f"{', '.join(bad)} not finite")
            errors, _ = physics.timestep_problems(derived)
        except ArithmeticError as err:  # overflow or underflow of masses, t_c, damping
            raise ValueError(f"{self._inputs()}: these overflow the derived quantities "
                             f"(masses, t_c, damping): {err}; allowed: values whose masses, "
                             "k_n/m and gamma/m are finite and nonzero (lmpflow info shows "
                             "them)") from None
        except ValueError as err:  # overdamped
            raise ValueError(f"material.gamma_n = {self.material.gamma_n!r} with material.kn = "
                             f"{self.material.kn!r} ({physics.CONTACT_KEYS}): {err}; allowed: "
                             "gamma_n below 2 sqrt(k_n m_r) of the smallest pair") from None
        return errors

    def _check_steps(self, s: "Compress | Decompress", phi: float, src: str) -> None:
        """A (de)compression from ``phi`` must take at most :data:`MAX_STAGE_STEPS` steps at
        its minimum rate (LAMMPS counts steps in 64 bits; beyond that a run never ends)."""
        if isinstance(s, Compress):
            target = s.until_phi if s.until_phi is not None else s.max_phi
        else:
            target = s.until_phi if s.until_phi is not None else s.min_phi
        per_step = s.strain_rate * self.integration.dt
        steps = abs(math.log(target / phi)) / per_step if per_step > 0 else math.inf
        if not steps <= MAX_STAGE_STEPS:
            raise ValueError(f"stages.{s.name}.strain_rate = {s.strain_rate!r} with "
                             f"integration.dt = {self.integration.dt!r}: phi {phi:g} ({src}) -> "
                             f"{target:g} (stages.{s.name}.until_phi, max_phi or min_phi) "
                             f"takes {steps:.3g} steps; allowed: at most "
                             f"{MAX_STAGE_STEPS:.0e} (a larger rate or time step)")

    def warnings(self) -> list[str]:
        """Stable but inaccurate settings: time step, damping, and compressions that end
        above the quasi-static inertial number (I_v at their until_p); with
        ``integration.force_unstable``, the refusals it overrides."""
        errors, out = physics.timestep_problems(self.derived())
        if self.integration.force_unstable:
            out = [f"integration.force_unstable = true: running although {e}" for e in errors
                   ] + out
        for i, s in enumerate(self.stages):
            if isinstance(s, Compress) and s.until_p is not None:
                i_v = physics.inertial_number(s.strain_rate, self.particles.d,
                                              self.material.density, s.until_p, self.material.kn)
                if i_v > physics.QUASI_STATIC_INERTIAL_NUMBER:
                    out.append(f"stages.{s.name}.strain_rate = {s.strain_rate:g}: inertial number "
                               f"{i_v:.2g} at p = {s.until_p:g}, above the quasi-static "
                               f"{physics.QUASI_STATIC_INERTIAL_NUMBER:g} (stages[{i}])")
        return out

    def derived(self) -> physics.Derived:
        """Derived physical numbers (masses, t_c, e_n, dt/t_c) of this scene."""
        m, p = self.material, self.particles
        return physics.derive(kn=m.kn, kt_over_kn=m.kt_over_kn, gamma_n=m.gamma_n,
                              gamma_t=m.gamma_t, gamma_b=m.gamma_b, gamma_br=m.gamma_br,
                              density=m.density, r_min=p.r_min, r_max=p.r_max,
                              mean_radius=p.mean_radius, dt=self.integration.dt)

    @property
    def rattler_min_contacts(self) -> int:
        """Contacts a particle needs not to be a rattler (see :mod:`lmpflow.simulate.observe`)."""
        return rattler_rule(self.material.mu, self.output.rattler_min_contacts)

    def stage(self, name: str) -> Stage:
        for s in self.stages:
            if s.name == name:
                return s
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        return self.model_dump(mode="json")

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)


def _restart_phi(info: ValidationInfo | None, stage: str) -> float | None:
    """The volume fraction the restart file of stage ``stage`` holds, where the validation
    was given it (:func:`with_restart_phi`); None (unknown) otherwise."""
    known = (info.context or {}).get("restart_phi", {}) if info is not None else {}
    return known.get(stage)


def with_restart_phi(scene: Scene, restart_phi: Mapping[str, float]) -> Scene:
    """``scene`` validated again knowing the volume fraction of each restart file it reads
    (``restart_phi``, by stage name; read from the files' sidecars by
    :func:`lmpflow.simulate.inputs.resolve`): the protocol's checks after such a restart (a
    compression ends above the phi it starts from, a stage's steps are bounded) then run too.
    ConfigError naming the keys, as :func:`from_dict`."""
    raw = scene.to_dict()
    try:
        return Scene.model_validate(raw, context={"restart_phi": dict(restart_phi)})
    except ValidationError as err:
        raise ConfigError(_format_errors(err, raw)) from None


def from_stored(raw: dict[str, Any], where: str = "stored config") -> Scene:
    """The :class:`Scene` a run stored (``scene.json``, the HDF5 ``config`` attribute,
    ``state.json``), validated as every scene is, without touching other files: a restart
    stage's file need not exist any more (the run was checked against it when it ran; a run
    folder may have moved). DamagedFileError, naming ``where``, if it is not a valid scene."""
    try:
        return Scene.model_validate(raw)
    except ValidationError as err:
        raise DamagedFileError(f"{where}: not a valid lmpflow scene: "
                               f"{_format_errors(err, raw)}") from None


def rattler_rule(mu: float, chosen: int | None = None) -> int:
    """Minimum contacts of a non-rattler: ``chosen``, else d+1 = 4 if mu = 0, else 2."""
    return int(chosen) if chosen else (4 if mu == 0 else 2)


# --------------------------------------------------------------------------------------------
# Loading, overrides and error messages


def _format_errors(err: ValidationError, raw: dict[str, Any]) -> str:
    stages = raw.get("stages", []) if isinstance(raw, dict) else []
    lines = []
    for e in err.errors():
        loc: list[int | str] = list(e["loc"])
        if loc and loc[0] == "stages" and len(loc) > 1 and isinstance(loc[1], int):
            idx = loc[1]
            name = stages[idx].get("name", f"#{idx}") if idx < len(stages) and isinstance(
                stages[idx], dict) else f"#{idx}"
            if not (isinstance(name, str) and re.match(STAGE_NAME, name)):
                name = f"#{idx}"  # an invalid name is not repeated in the key
            loc = ["stages", name, *(x for x in loc[2:] if x not in (
                "generate", "compress", "decompress", "relax", "checkpoint", "restart"))]
        key = ".".join(str(x) for x in loc)
        ctx = e.get("ctx") or {}
        bound = ", ".join(f"{k} {v}" for k, v in ctx.items()
                          if k in ("gt", "ge", "lt", "le", "min_length", "expected"))
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key" + did_you_mean(e["loc"][-1], _keys_at(e["loc"]))
        if e["type"] in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
            msg = "out of range"  # pydantic writes 1e-100 out in full; the range follows
        if e["type"] == "string_pattern_mismatch":
            msg = ("not a valid name; allowed: letters, digits and '_', starting with a "
                   "letter, at most 48 characters" if loc[-1:] == ["name"] and loc[:1] ==
                   ["stages"] else "not a valid name; allowed: letters, digits, '_', '.', "
                   "'-', starting with a letter or digit, at most 80 characters")
        value = e.get("input")
        if e["type"] in ("union_tag_invalid", "union_tag_not_found"):  # a stage's type
            ctx = e.get("ctx") or {}
            key = f"{key}.type"
            value = ctx.get("tag") if e["type"] == "union_tag_invalid" else None
            allowed = ctx.get("expected_tags", "")
            msg = ("unknown stage type" if value is not None else "missing") + \
                f"; allowed: {allowed}" + did_you_mean(value, _STAGE_MODELS)
            lines.append(f"  {key}" + (f" = {_short(value)}" if value is not None else "") +
                         f": {msg}")
            continue
        # a table is shown where a value belonged (material.kn = {'x': 1}), not for the
        # errors of a table itself
        table = isinstance(value, dict) and not (e["type"].endswith("_type")
                                                 or e["type"] == "extra_forbidden")
        shown = "" if table or e["type"] == "missing" else f" = {_short(value)}"
        rng = f" (allowed: {bound})" if bound else ""
        if key == "stages" and e["type"] == "missing":  # a partial scene: say how to inherit
            msg += ("; a scene that changes a few keys of another names it: base = "
                    f"\"default\" (shipped: {sorted(builtin_configs())}, or a path)")
        # a check across keys (loc empty) names its keys in the message itself
        lines.append(f"  {key}{shown}: {msg}{rng}" if key else f"  {msg}{rng}")
    return "invalid config:\n" + "\n".join(lines)


def did_you_mean(word: Any, options: Any) -> str:
    """``"; did you mean 'x'?"`` for the option closest to a misspelt ``word`` (difflib's
    ratio at least 0.6), else ``""``."""
    import difflib

    if not isinstance(word, str):
        return ""
    close = difflib.get_close_matches(word, [o for o in options if isinstance(o, str)], 1)
    return f"; did you mean {close[0]!r}?" if close else ""


def _keys_at(loc: Sequence[int | str]) -> list[str]:
    """The keys allowed beside the last key of a validation error's ``loc`` (the fields of
    the model that holds it; a stage's by its type, the tag in ``loc``)."""
    model: Any = Scene
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        if model is None and part in _STAGE_MODELS:
            model = _STAGE_MODELS[part]
            continue
        field = model.model_fields.get(part) if model is not None else None
        ann = field.annotation if field is not None else None
        model = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
    return list(model.model_fields) if model is not None else []


def _short(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters (a 5000-digit number is not repeated)."""
    try:
        text = repr(value)
    except ValueError:  # an int too long for str()
        return f"<an integer of more than {limit} digits>"
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (ValueError, RecursionError):  # not TOML, too deep, or a too long integer:
        return text                       # the text itself, refused where a number belongs


def stage_names(raw: dict[str, Any]) -> list[str | None]:
    """Names of a raw config's stages (a stage without a name goes by its type; an entry
    that is not a table has none)."""
    stages = raw.get("stages", [])
    return [s.get("name", s.get("type")) if isinstance(s, dict) else None
            for s in (stages if isinstance(stages, list) else [])]


Overrides = Mapping[str, Any] | Sequence[tuple[str, Any]] | Sequence[str]
"""Typed ``{key: value}`` (or ``(key, value)`` pairs, in order), or ``KEY=VALUE`` strings."""


def parse_overrides(items: Sequence[str]) -> list[tuple[str, Any]]:
    """``KEY=VALUE`` strings (``--set``) as typed ``(key, value)`` pairs, in order: VALUE read
    as TOML, or, where it is not TOML (a bare word such as ``granular``), the text itself."""
    out: list[tuple[str, Any]] = []
    for item in items:
        if "=" not in item:
            raise ConfigError(f"override {item!r}: expected key=value")
        key, text = item.split("=", 1)
        out.append((key.strip(), _parse_value(text.strip())))
    return out


def typed(overrides: Overrides | None) -> list[tuple[str, Any]]:
    """Overrides as typed ``(key, value)`` pairs in the order they apply (a later one wins,
    also over a table set before it); strings parsed by :func:`parse_overrides`; values are
    copied, so applying them never edits the caller's."""
    if overrides is None:
        return []
    if isinstance(overrides, str):
        raise ConfigError(f"overrides {overrides!r}: a single string; allowed: a list of "
                          "KEY=VALUE strings or a {key: value} mapping")
    if isinstance(overrides, Mapping):
        pairs = list(overrides.items())
    else:
        items = list(overrides)
        pairs = [p for p in items if isinstance(p, tuple)]
        if len(pairs) < len(items):
            pairs = parse_overrides(items)  # type: ignore[arg-type]
    return [(k, copy.deepcopy(v)) for k, v in pairs]


def apply_overrides(raw: dict[str, Any], overrides: Overrides) -> dict[str, Any]:
    """Apply overrides (typed, or ``KEY=VALUE`` strings with TOML values) to a copy of
    ``raw``; ``stages.NAME.key`` addresses a stage."""
    raw = json.loads(json.dumps(raw))
    for key, value in typed(overrides):
        parts = key.split(".")
        if not all(parts):
            raise ConfigError(f"override {key!r}: the key has an empty part; allowed: "
                              "KEY=VALUE, KEY such as material.mu or stages.NAME.strain_rate")
        node: Any = raw
        if parts[0] == "stages":
            if len(parts) < 3:
                raise ConfigError(f"override {key!r}: expected stages.NAME.key")
            names = stage_names(raw)
            if parts[1] not in names:
                raise ConfigError(f"override {key!r}: no stage named {parts[1]!r}; "
                                  f"allowed: {[n for n in names if n is not None]}"
                                  + did_you_mean(parts[1], names))
            node = raw["stages"][names.index(parts[1])]
            parts = parts[2:]
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {key!r}: {p!r} is not a table")
        node[parts[-1]] = value
    return raw


def from_dict(raw: dict[str, Any]) -> Scene:
    """Validate a raw mapping into a :class:`Scene`, raising :class:`ConfigError`."""
    try:
        return Scene.model_validate(raw)
    except ValidationError as err:
        raise ConfigError(_format_errors(err, raw)) from None


def builtin_configs() -> dict[str, Path]:
    """Shipped configs by name (``default``, ``chapter``, ...)."""
    from lmpflow.resources import inputs_dir

    return {p.stem: p for p in sorted((inputs_dir() / "configs").glob("*.toml"))}


def resolve_path(config: str | Path) -> Path:
    """A config path, or the name of a shipped config."""
    p = Path(config)
    try:
        if p.exists():
            return p
    except (OSError, ValueError):  # a NUL byte, a name too long for the file system
        pass
    shipped = builtin_configs()
    if str(config) in shipped:
        return shipped[str(config)]
    raise ConfigError(f"config {str(config)!r}: no such file; shipped configs: {sorted(shipped)}"
                      + did_you_mean(str(config), shipped))


def load(config: str | Path, overrides: Overrides | None = None,
         preset: str | None = None) -> Scene:
    """Read a TOML (or scene JSON) config, a path or a shipped name; apply a preset
    (:mod:`lmpflow.model.presets`), then the overrides (typed, or ``KEY=VALUE`` strings);
    validate."""
    raw = read_raw(config)
    if preset is not None:
        raw = apply_overrides(raw, presets.overrides(preset, stage_names(raw)))
    return from_dict(apply_overrides(raw, typed(overrides)))


def read_raw(config: str | Path, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The unvalidated mapping of a TOML (or scene JSON) config, a path or a shipped name,
    with relative restart paths resolved against the file's folder, laid over its ``base``
    (a shipped name, or a path relative to the file) if it names one
    (:func:`lmpflow.model.inherit.merge`)."""
    path = resolve_path(config)
    kind = "JSON" if path.suffix == ".json" else "TOML"
    if path.is_dir():
        raise ConfigError(f"config {str(config)!r}: a folder; allowed: a {kind} file or a "
                          f"shipped name {sorted(builtin_configs())}")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file (not UTF-8); allowed: a TOML or JSON "
                          "config") from None
    except OSError as err:
        raise ConfigError(f"{path}: cannot be read ({err.strerror or err})") from None
    _refuse_long_integers(path, text)
    try:
        raw = json.loads(text) if kind == "JSON" else tomllib.loads(text)
    except ValueError as err:  # TOMLDecodeError, JSONDecodeError
        raise ConfigError(f"{path}: not valid {kind}: {err}") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to be a config") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: a {type(raw).__name__}, not a table of keys; allowed: "
                          "a config with [material], [particles], ... and [[stages]]")
    raw = _resolve_relative(raw, path.parent)
    if "base" not in raw:
        return raw
    ref = raw["base"]
    if not isinstance(ref, str) or not ref:
        raise ConfigError(f"{path}: base = {_short(ref)}: allowed: a shipped config name "
                          f"{sorted(builtin_configs())} or a path to a TOML file")
    beside = path.parent / ref  # a path is relative to this file, never to the working folder
    chain = (*_seen, path.resolve())
    if "/" in ref or Path(ref).suffix:
        if not beside.is_file():
            raise ConfigError(f"{path}: base = {ref!r}: no such file beside it ({beside}); "
                              f"allowed: a path relative to {path.parent}, or a shipped "
                              f"name {sorted(builtin_configs())}")
        target = beside
    else:
        try:
            target = resolve_path(ref) if ref in builtin_configs() else resolve_path(beside)
        except ConfigError as err:
            raise ConfigError(f"{path}: base = {ref!r}: {err}") from None
    if target.resolve() in chain:
        raise ConfigError(f"{path}: base = {ref!r}: a cycle "
                          f"({' -> '.join(p.name for p in (*chain, target))})")
    return inherit.merge(read_raw(target, chain), raw, ref)


_LONG_INTEGER = re.compile(r'^\s*"?([A-Za-z0-9_.-]+)"?\s*[=:]\s*[+-]?([0-9_]{300,})', re.M)


def _refuse_long_integers(path: Path, text: str) -> None:
    """A key set to an integer of hundreds of digits: refused naming the key (the parser
    would fail on it without saying where, above 4300 digits)."""
    m = _LONG_INTEGER.search(text)
    if m:
        raise ConfigError(f"{path}: {m.group(1)} = an integer of {len(m.group(2))} digits; "
                          "allowed: the key's range (integers here have at most 13 digits)")


def _resolve_relative(raw: dict[str, Any], base: Path) -> dict[str, Any]:
    stages = raw.get("stages", [])
    for s in stages if isinstance(stages, list) else []:
        if isinstance(s, dict) and isinstance(s.get("path"), str):
            p = Path(s["path"])
            if not p.is_absolute():
                s["path"] = str((base / p).resolve())
    return raw
