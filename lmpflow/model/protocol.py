"""The checks across a scene's stages: unique, unreserved names; a first stage that makes or
reads a packing; a restart that names an earlier checkpoint; a compression that ends above
the volume fraction it starts from, and one to a pressure above the pressure it starts from;
a (de)compression that ends in a bounded number of steps.

Pure: the volume fraction a restart file holds is known only where the caller passes it
(``restart_phi``, read from the files' sidecars by :func:`lmpflow.simulate.inputs.resolve`);
otherwise phi is unknown after that restart and the checks that need it are skipped. Each
check raises ValueError naming the keys (the scene's validation reports it as a ConfigError).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from lmpflow.model.messages import did_you_mean
from lmpflow.model.stages import Checkpoint, Compress, Decompress, Generate, Restart, Stage

RESERVED_STAGE_NAMES = ("last", "resume")
"""``checkpoints/last.restart`` is the resume checkpoint; ``resume`` the resume block."""
MAX_STAGE_STEPS = 10**12
"""Steps a compression or decompression may take at its (minimum) rate."""


def check_protocol(stages: Sequence[Stage], dt: float,
                   restart_phi: Mapping[str, float] | None = None,
                   pressure: bool = True) -> None:
    """Check the stages of a scene run with time step ``dt`` against each other, following
    a lower bound on the volume fraction through the protocol; ``restart_phi``: the volume
    fraction of each restart file read, by stage name (unknown where missing).
    ``pressure``: also refuse a compression to a pressure already reached (off for the
    scenes of runs already made, which ran with it)."""
    known = restart_phi or {}
    names = [s.name for s in stages]
    reserved = sorted({n for n in names if n.lower() in RESERVED_STAGE_NAMES})
    if reserved:
        raise ValueError(f"stage names {reserved}: reserved for lmpflow's own files; "
                         f"allowed: any other name")
    lower = [n.lower() for n in names]  # checkpoint files collide on case-blind disks
    dup = {n for n in names if lower.count(n.lower()) > 1}
    if dup:
        raise ValueError(f"stage names must be unique; repeated: {sorted(dup)}")
    first = stages[0]
    if not isinstance(first, (Generate, Restart)):
        raise ValueError("the first stage must be 'generate' or 'restart'")
    # phi is a lower bound on the volume fraction at each point of the protocol, and
    # p_low on the pressure where a compression to until_p set it (no stage in between that
    # can lower it: a relax, a decompression or a restart file)
    checkpoints: dict[str, tuple[float | None, str]] = {}
    checkpoint_p: dict[str, tuple[float | None, str]] = {}
    phi: float | None = first.phi if isinstance(first, Generate) else None
    src = f"stages.{first.name}.phi"  # the key that set phi (named in messages)
    p_low: float | None = None
    p_src = ""
    for i, s in enumerate(stages):
        where = f"stages.{s.name}"
        if isinstance(s, Generate) and i > 0:
            raise ValueError(f"{where}: 'generate' may only be the first stage")
        if isinstance(s, Restart) and s.checkpoint is not None:
            if s.checkpoint not in checkpoints:
                raise ValueError(f"{where}.checkpoint = {s.checkpoint!r}: allowed values are "
                                 f"earlier checkpoint stages {sorted(checkpoints)}"
                                 + did_you_mean(s.checkpoint, checkpoints))
            phi, src = checkpoints[s.checkpoint]
            p_low, p_src = checkpoint_p[s.checkpoint]
        if isinstance(s, Restart) and s.path is not None:
            # the file's phi where resolve passed it (with_restart_phi), else unknown
            phi, src = known.get(s.name), f"{where}.path"
            p_low = None
        if isinstance(s, Checkpoint):
            checkpoints[s.name] = (phi, src)
            checkpoint_p[s.name] = (p_low, p_src)
        if not isinstance(s, (Checkpoint, Compress, Restart)):  # a relax, a decompression
            p_low = None
        if isinstance(s, (Compress, Decompress)) and phi is not None:
            check_steps(s, phi, src, dt)
        if isinstance(s, Compress):
            target, key = ((s.until_phi, "until_phi") if s.until_phi is not None
                           else (s.max_phi, "max_phi"))
            if phi is not None and target <= phi:
                raise ValueError(f"{where}.{key} = {target:g}: allowed range is above the "
                                 f"current phi = {phi:g} (set by {src})")
            if s.until_p is not None:
                if pressure and p_low is not None and s.until_p <= p_low:
                    raise ValueError(f"{where}.until_p = {s.until_p:g}: allowed range is "
                                     f"until_p > {p_low:g}, the pressure {p_src} already "
                                     "reached (at or below it the stage runs no step)")
                # a max_phi below the default may stop it first: the pressure is then unknown
                p_low, p_src = ((None, "") if s.max_phi < Compress.model_fields["max_phi"].default
                                else (s.until_p, f"{where}.until_p"))
            if s.until_phi is not None:
                phi, src = s.until_phi, f"{where}.until_phi"
        if isinstance(s, Decompress):
            phi, src = ((s.until_phi, f"{where}.until_phi") if s.until_phi is not None
                        else (s.min_phi, f"{where}.min_phi"))


def check_steps(s: Compress | Decompress, phi: float, src: str, dt: float) -> None:
    """A (de)compression from ``phi`` (set by the key ``src``) must take at most
    :data:`MAX_STAGE_STEPS` steps of ``dt`` at its minimum rate (LAMMPS counts steps in 64
    bits; beyond that a run never ends)."""
    if isinstance(s, Compress):
        target = s.until_phi if s.until_phi is not None else s.max_phi
    else:
        target = s.until_phi if s.until_phi is not None else s.min_phi
    per_step = s.strain_rate * dt
    steps = abs(math.log(target / phi)) / per_step if per_step > 0 else math.inf
    if not steps <= MAX_STAGE_STEPS:
        raise ValueError(f"stages.{s.name}.strain_rate = {s.strain_rate!r} with "
                         f"integration.dt = {dt!r}: phi {phi:g} ({src}) -> "
                         f"{target:g} (stages.{s.name}.until_phi, max_phi or min_phi) "
                         f"takes {steps:.3g} steps; allowed: at most "
                         f"{MAX_STAGE_STEPS:.0e} (a larger rate or time step)")
