"""The protocol's stages: generate, compress, decompress, relax, checkpoint, restart (each a
``[[stages]]`` table of a scene), and :class:`StrictModel`, the strict frozen base of every
model of a scene.

Each stage checks its own keys on construction; the checks across stages (a compression ends
above the phi it starts from, a restart names an earlier checkpoint) are in
:mod:`lmpflow.model.protocol`.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, model_validator

STAGE_NAME = r"^[A-Za-z][A-Za-z0-9_]{0,47}$"
StageName = Annotated[str, StringConstraints(pattern=STAGE_NAME)]
"""A stage name: it becomes part of LAMMPS variable names and of checkpoint file names, so
letters, digits and underscores only, starting with a letter (at most 48)."""


class StrictModel(BaseModel):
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


class Generate(StrictModel):
    """Random non-overlapping gas at volume fraction ``phi`` with random velocities."""

    type: Literal["generate"]
    name: StageName = "generate"
    phi: float = Field(0.1, gt=0, le=0.3)
    velocity: float = Field(0.01, ge=0, le=1e3, description="rms speed of the initial gas")


class _Deform(StrictModel):
    """Shared keys of the stages that change the volume at a true volumetric rate."""

    strain_rate: float = Field(gt=0, le=1.0, description="rate; the minimum rate when "
                               "max_inertial is given")
    max_inertial: float | None = Field(None, gt=0, le=1.0, description="adapt the rate "
                                       "every output.sample_every steps to keep I_v <= this "
                                       "(see max_rate; inside LAMMPS with the plugin)")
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

    With ``max_inertial`` the rate is chosen every ``output.sample_every`` steps as
    min(max_rate, max(strain_rate, I_max sqrt(P/rho)/d)), rounded down to the grid
    strain_rate 2^(k/4), from the pressure then (:func:`lmpflow.model.physics.adaptive_rate`):
    slow through jamming, fast above it. With the plugin the deck's ``fix lmpflow/adapt``
    applies it inside LAMMPS (so plain ``lmp`` runs the same steps); with pair granular the
    driver sets ``fix deform`` between chunks. With ``slow_below_p`` the bound is
    ``slow_max_inertial`` where p < slow_below_p.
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


class Relax(StrictModel):
    """Fixed volume until every given criterion holds, or max_steps."""

    type: Literal["relax"]
    name: StageName
    max_steps: int = Field(ge=1, le=10**12)
    until_ke: float | None = Field(None, gt=0, description="mean translational KE per particle")
    until_p: float | None = Field(None, gt=0)
    until_ek_ep: float | None = Field(None, gt=0, description="checked between chunks")
    check_every: int = Field(100, ge=1, le=10**6)


class Checkpoint(StrictModel):
    """Write the full state (with contact history) under this stage's name."""

    type: Literal["checkpoint"]
    name: StageName


class Restart(StrictModel):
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
STAGE_MODELS = {"generate": Generate, "compress": Compress, "decompress": Decompress,
                 "relax": Relax, "checkpoint": Checkpoint, "restart": Restart}
"""The stage models by their ``type`` (for the keys a misspelt one may have meant)."""
