"""Describe a scene: material, particles, integration, outputs and the protocol stages.

Frozen pydantic models, validated on construction; validation reads no file. A config error is
raised as :class:`ConfigError` naming the key, the value and the allowed range, before any
file is written or LAMMPS is started. What only the files a scene names can tell (the volume
fraction a restart file starts from) is checked after describing, by
:func:`lmpflow.simulate.inputs.resolve`, through :func:`with_restart_phi`.

This module is the schema (the scene's tables and :class:`Scene`) and the API of a scene's
description: :func:`load`, :func:`from_dict`, :func:`from_stored`. It re-exports what callers
use from the modules beside it: the stages (:mod:`lmpflow.model.stages`), the override grammar
(:mod:`lmpflow.model.overrides`), reading config files (:mod:`lmpflow.model.loading`); the
checks across stages are in :mod:`lmpflow.model.protocol`, the error messages in
:mod:`lmpflow.model.messages`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, StringConstraints, ValidationError, ValidationInfo, model_validator

from lmpflow.errors import ConfigError, DamagedFileError
from lmpflow.model import physics, presets
from lmpflow.model.loading import builtin_configs, read_raw, resolve_path
from lmpflow.model.messages import did_you_mean, format_errors
from lmpflow.model.overrides import (
    Overrides,
    apply_overrides,
    parse_overrides,
    stage_names,
    typed,
)
from lmpflow.model.protocol import MAX_STAGE_STEPS, RESERVED_STAGE_NAMES, check_protocol
from lmpflow.model.stages import (
    STAGE_NAME,
    Checkpoint,
    Compress,
    Decompress,
    Generate,
    Relax,
    Restart,
    Stage,
    StageName,
    StrictModel,
)

__all__ = [
    "LENGTH_RANGE", "HUGE", "MAX_STAGE_STEPS", "RESERVED_STAGE_NAMES", "STAGE_NAME", "TINY",
    "Checkpoint", "Compress", "ConfigError", "DamagedFileError", "Decompress", "Generate",
    "Integration", "Material", "Output", "Overrides", "Particles", "Relax", "Restart", "Scene",
    "SceneName", "Stage", "StageName", "apply_overrides", "builtin_configs", "did_you_mean",
    "from_dict", "from_stored", "load", "parse_overrides", "rattler_rule", "read_raw",
    "resolve_path", "stage_names", "typed", "with_restart_phi",
]

SceneName = Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,79}$")]
"""A scene name (the default run folder, a deck comment): file-safe characters only."""


TINY, HUGE = 1e-100, 1e100
"""Magnitudes allowed for stiffness, density, damping and time step: beyond them the derived
masses, collision times and damping rates overflow or underflow."""
LENGTH_RANGE = (1e-30, 1e30)
"""Radii: the box volume (N r^3 / phi) stays finite."""


class Material(StrictModel):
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


class Particles(StrictModel):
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


class Integration(StrictModel):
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


class Output(StrictModel):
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


class Scene(StrictModel):
    """A whole run: what it simulates and the protocol it follows."""

    name: SceneName = "scene"
    material: Material = Material()
    particles: Particles = Particles()
    integration: Integration = Integration()
    output: Output = Output()
    stages: list[Stage] = Field(min_length=1)

    @model_validator(mode="after")
    def _protocol(self, info: ValidationInfo) -> "Scene":
        stored = bool(info is not None and (info.context or {}).get("stored"))
        check_protocol(self.stages, self.integration.dt, _restart_phi(info),
                       pressure=not stored)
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

    def warnings(self) -> list[str]:
        """Stable but inaccurate settings: time step, damping, and compressions that end
        above the quasi-static inertial number (I_v at their until_p); with
        ``integration.force_unstable``, the refusals it overrides."""
        errors, out = physics.timestep_problems(self.derived())
        if self.integration.force_unstable:
            out = [f"integration.force_unstable = true: running although {e}" for e in errors
                   ] + out
        out += [inertial_warning(self.stages[i], i, i_v) for i, i_v in self.fast_compressions()]
        return out

    def fast_compressions(self) -> list[tuple[int, float]]:
        """(stage index, I_v) of the compressions that end above the quasi-static inertial
        number: :math:`I_v = \\dot\\varepsilon_v d \\sqrt{\\rho d/(p k_n)} > 10^{-3}` at
        their until_p (:func:`lmpflow.model.physics.inertial_number`)."""
        out = []
        for i, s in enumerate(self.stages):
            if isinstance(s, Compress) and s.until_p is not None:
                i_v = physics.inertial_number(s.strain_rate, self.particles.d,
                                              self.material.density, s.until_p, self.material.kn)
                if i_v > physics.QUASI_STATIC_INERTIAL_NUMBER:
                    out.append((i, i_v))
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



def _restart_phi(info: ValidationInfo | None) -> dict[str, float]:
    """The volume fraction each restart file holds, by stage name, where the validation was
    given it (:func:`with_restart_phi`); empty (unknown) otherwise."""
    return (info.context or {}).get("restart_phi", {}) if info is not None else {}


def _invalid(err: ValidationError, raw: dict[str, Any]) -> str:
    """The message of a scene that does not validate
    (:func:`lmpflow.model.messages.format_errors`)."""
    return format_errors(err, raw, Scene, sorted(builtin_configs()))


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
        raise ConfigError(_invalid(err, raw)) from None


def from_stored(raw: dict[str, Any], where: str = "stored config") -> Scene:
    """The :class:`Scene` a run stored (``scene.json``, the HDF5 ``config`` attribute,
    ``state.json``), validated as every scene is, without touching other files: a restart
    stage's file need not exist any more (the run was checked against it when it ran; a run
    folder may have moved). DamagedFileError, naming ``where``, if it is not a valid scene."""
    try:  # "stored": the checks added since a run was made do not make its data unreadable
        return Scene.model_validate(raw, context={"stored": True})
    except ValidationError as err:
        raise DamagedFileError(f"{where}: not a valid lmpflow scene: "
                               f"{_invalid(err, raw)}") from None


def inertial_warning(s: Stage, index: int, i_v: float) -> str:
    """The warning of a compression ``s`` (stage ``index``) that ends at inertial number
    ``i_v`` (:meth:`Scene.fast_compressions`)."""
    return (f"stages.{s.name}.strain_rate = {getattr(s, 'strain_rate'):g}: inertial number "
            f"{i_v:.2g} at p = {getattr(s, 'until_p'):g}, above the quasi-static "
            f"{physics.QUASI_STATIC_INERTIAL_NUMBER:g} (stages[{index}])")


def rattler_rule(mu: float, chosen: int | None = None) -> int:
    """Minimum contacts of a non-rattler: ``chosen``, else d+1 = 4 if mu = 0, else 2."""
    return int(chosen) if chosen else (4 if mu == 0 else 2)


def from_dict(raw: dict[str, Any]) -> Scene:
    """Validate a raw mapping into a :class:`Scene`, raising :class:`ConfigError`."""
    try:
        return Scene.model_validate(raw)
    except ValidationError as err:
        raise ConfigError(_invalid(err, raw)) from None



def load(config: str | Path, overrides: Overrides | None = None,
         preset: str | None = None) -> Scene:
    """Read a TOML (or scene JSON) config, a path or a shipped name; apply a preset
    (:mod:`lmpflow.model.presets`), then the overrides (typed, or ``KEY=VALUE`` strings);
    validate."""
    raw = read_raw(config)
    if preset is not None:
        raw = apply_overrides(raw, presets.overrides(preset, stage_names(raw),
                                                         presets.plain_stages(raw)))
    return from_dict(apply_overrides(raw, typed(overrides)))
