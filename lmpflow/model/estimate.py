"""What a scene will cost before it runs: steps, wall time, memory and disk.

Pure functions of the scene (no I/O). The per-atom constants were measured on this project's
machine by ``analysis/resource_model.py`` (``benchmarks/resources/resources.md``: serial runs
of N = 1000 to 27000 compressed to phi = 0.66); the estimate is meant to tell a 10-minute run
from a 10-day one, and a 50 MB run from a 50 GB one, before any work, not to the percent.

.. math::

    S = \\sum_{\\text{stages}} \\frac{\\ln(\\phi_1/\\phi_0)}{\\dot\\varepsilon_v\\,\\Delta t}
        \\;\\Big(\\text{adaptive: } \\int \\frac{d\\phi}{\\phi\\,\\dot\\varepsilon(p(\\phi))\\,
        \\Delta t}\\Big) \\;(+\\ \\text{relaxation caps}), \\qquad
    t_{\\text{wall}} \\approx \\frac{S\\,N}{R}, \\qquad
    M \\approx M_0 + m_a N,

    D \\approx D_0 + \\frac{S}{s_{\\text{sample}}} b_{\\text{row}}
        + \\frac{S}{s_{\\text{contacts}}} b_{\\text{snap}} N
        + (2 + n_{\\text{checkpoints}})\\, b_{\\text{restart}} N
        + \\frac{S}{s_{\\text{dump}}} b_{\\text{dump}} N
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

ATOM_STEPS_PER_SECOND = 5.0e6
"""R: atom-steps per second of one serial run (measured 3.8-7e6 at N = 1000-27000 with the
plugin on a machine busy with other work, 1.1e7 at N = 1000 when idle)."""
MEMORY_BASE = 160e6
"""M_0: resident bytes of ``lmpflow run`` with no atoms to speak of (Python, LAMMPS, HDF5):
the measured line's intercept, 157 MB."""
MEMORY_PER_ATOM = 4.5e3
"""m_a: resident bytes per atom (LAMMPS' arrays, neighbour lists, contact history, the gas and
the driver's per-contact gathers): the measured line's slope between N = 1000 and 27000,
4.4 kB, rounded up."""
RESTART_PER_ATOM = 340.0
"""b_restart: bytes per atom of a restart file of a jammed packing (with contact history)."""
SNAPSHOT_PER_ATOM = 150.0
"""b_snap: bytes per atom of a contact snapshot, an upper bound: ~3 contacts per atom at
jamming of 41 bytes uncompressed, plus the atom's position (24 bytes)."""
SERIES_ROW = 8.0 * 24
"""b_row: bytes of one series row (24 columns of 8 bytes)."""
DUMP_PER_ATOM = 12 * 24.0
"""b_dump: bytes per atom of a dump frame (12 columns at %.17g)."""
FILE_BASE = 1.0e6
"""D_0: bytes of the HDF5 file before its first chunk fills (each column's first chunk is
allocated whole: 24 series columns of 4096 rows, the snapshot columns of 1024)."""

LONG_RUN_SECONDS = 24 * 3600.0
"""A run longer than this is warned about."""
BIG_DISK_BYTES = 10e9
"""Output larger than this is warned about (also: larger than the free space, where known)."""


PHI_0 = 0.64
"""phi_J of the pressure model p = P_SLOPE (phi - phi_J) for a packing made here (the demo's
loading curve); a packing restarted from a file has its own (:func:`stage_steps`)."""
P_SLOPE = 0.45
"""Its slope dp/dphi."""
UNKNOWN_P_SHIFT = 0.05
"""A restart file whose pressure is not known is taken this far above its phi_J (p ~ 0.022,
the p_z a scene usually restarts from)."""


def phi_of_p(p: float, jam: float = PHI_0) -> float:
    """phi where the pressure model reaches p: :math:`\\phi = \\phi_J + p/0.45`."""
    return jam + p / P_SLOPE


def adaptive_steps(stage: dict[str, Any], lo: float, hi: float, dt: float,
                   material: dict[str, Any], mean_radius: float = 1.0,
                   jam: float = PHI_0, points: int = 400) -> float:
    """Steps of an adaptive (de)compression between phi = ``lo`` and ``hi`` (0.0 when
    hi <= lo): the rate keeps :math:`I_v \\le I_{max}` (``slow_max_inertial`` below
    ``slow_below_p``) at the model's pressure :math:`p(\\phi) = 0.45\\,\\max(\\phi -
    \\phi_J, 0)` (``jam`` = phi_J; :func:`lmpflow.model.physics.adaptive_rate`, clipped to
    [strain_rate, max_rate]):

    .. math:: S = \\int_{\\phi_{lo}}^{\\phi_{hi}}
              \\frac{d\\phi}{\\phi\\,\\dot\\varepsilon(p(\\phi))\\,\\Delta t}

    by the midpoint rule on a grid that is geometric in p above phi_J (the rate goes as
    sqrt(p) where it is not clipped, so most steps are spent next to p = 0). Below phi_J it
    counts the minimum rate: an upper bound, a gas's collisions lift the rate above it."""
    from lmpflow.model.physics import adaptive_rate, inertial_bound

    if not hi > lo:
        return 0.0
    kn, rho = material.get("kn", 1e5), material.get("density", 2000.0)
    d = 2.0 * mean_radius

    def rate(phi: float) -> float:
        p = P_SLOPE * max(phi - jam, 0.0)
        i_max = inertial_bound(p, stage["max_inertial"], stage.get("slow_below_p"),
                               stage.get("slow_max_inertial"))
        return adaptive_rate(i_max, d, rho, p, kn, stage["strain_rate"], stage["max_rate"])

    if hi > jam:  # geometric in p = 0.45 (phi - phi_J) above phi_J
        p_lo, p_hi = P_SLOPE * max(lo - jam, 1e-12), P_SLOPE * (hi - jam)
        grid = [p_lo * (p_hi / p_lo) ** (k / points) for k in range(points + 1)]
        edges = ([lo] if lo < jam else []) + [phi_of_p(p, jam) for p in grid]
    else:  # all below phi_J: p = 0, the minimum rate
        edges = [lo + (hi - lo) * k / points for k in range(points + 1)]
    return sum(math.log(b / a) / (rate(0.5 * (a + b)) * dt)
               for a, b in zip(edges[:-1], edges[1:]) if b > a)


def stage_steps(raw: dict[str, Any], phi0: float | None = None, p0: float | None = None
                ) -> tuple[float, dict[str, float | None]]:
    """Rough step count of a scene (its dict form) and the estimated phi at each checkpoint.

    Compression to phi is exact; to p it assumes phi(p) = phi_J + p/0.45 with phi_J = 0.64
    for a packing made here (the demo's loading curve), and so does a decompression to p
    (one that starts below it goes to phi - 0.05); relaxations count their step cap; an
    adaptive rate is integrated along that curve (:func:`adaptive_steps`). A restart file at
    ``phi0`` with pressure ``p0`` has phi_J = phi0 - p0/0.45 (without ``p0``: phi0 -
    :data:`UNKNOWN_P_SHIFT`, at most 0.64); an unknown start (a restart, without ``phi0``)
    counts as phi = 0.64 for a compression, 0.7 for a decompression.
    """
    dt = raw.get("integration", {}).get("dt", 0.0037)
    phi = phi0
    jam = PHI_0
    if phi0 is not None:
        jam = phi0 - p0 / P_SLOPE if p0 is not None else min(PHI_0, phi0 - UNKNOWN_P_SHIFT)
    total = 0.0
    saved: dict[str, tuple[float | None, float]] = {}

    def steps(s: dict[str, Any], lo: float, hi: float) -> float:
        if s.get("max_inertial"):
            return adaptive_steps(s, lo, hi, dt, raw.get("material", {}),
                                  raw.get("particles", {}).get("mean_radius", 1.0), jam)
        return math.log(hi / lo) / (s["strain_rate"] * dt)

    for s in raw["stages"]:
        if s["type"] == "generate":
            phi, jam = s.get("phi", 0.1), PHI_0
        elif s["type"] == "compress":
            target = s.get("until_phi") or min(phi_of_p(s["until_p"], jam),
                                               s.get("max_phi", 0.95))
            start = phi if phi else min(jam, target)  # an unknown start: a jammed one
            if target > start:
                total += steps(s, start, target)
            phi = max(start, target)
        elif s["type"] == "decompress":  # to until_phi, else to phi(until_p)
            start = phi if phi else 0.7
            to_p = phi_of_p(s.get("until_p") or 0.0, jam)
            target = s.get("until_phi") or max(to_p if to_p < start else start - 0.05,
                                               s.get("min_phi", 0.3))
            if start > target:
                total += steps(s, target, start)
            phi = min(start, target)
        elif s["type"] == "relax":
            total += s.get("max_steps", 100_000)
        elif s["type"] == "checkpoint":
            saved[s["name"]] = (phi, jam)
        elif s["type"] == "restart" and s.get("checkpoint") in saved:
            phi, jam = saved[s["checkpoint"]]
    return total, {k: v[0] for k, v in saved.items()}


@dataclass(frozen=True)
class Estimate:
    """A scene's cost before it runs (see the module's equations)."""

    n: int
    steps: float
    wall_seconds: float
    memory_bytes: float
    disk_bytes: float
    start_unknown: bool = False
    """The scene starts from a restart file whose phi is not known here: its compressions'
    and decompressions' steps are guesses (from phi 0.64 and 0.7)."""

    def warnings(self, free_disk: float | None = None, ram: float | None = None) -> list[str]:
        """What a user should know before starting: a run over a day, more memory than the
        machine's ``ram``, more output than ``free_disk`` or :data:`BIG_DISK_BYTES`."""
        out = []
        if self.start_unknown:
            out.append("the phi of the restart file the scene starts from is unknown (no "
                       "lmpflow sidecar beside it): the steps are a guess")
        if self.wall_seconds > LONG_RUN_SECONDS:
            out.append(f"about {duration(self.wall_seconds)} of one core (~{self.steps:.2g} "
                       f"steps of {self.n} atoms): check the rates and N, or use --np / a sweep")
        if ram is not None and self.memory_bytes > 0.8 * ram:
            out.append(f"needs about {size(self.memory_bytes)} of memory, this machine has "
                       f"{size(ram)}")
        if free_disk is not None and self.disk_bytes > free_disk:
            out.append(f"writes about {size(self.disk_bytes)}, more than the {size(free_disk)} "
                       "free where it writes: raise output.sample_every / contacts_every")
        elif self.disk_bytes > BIG_DISK_BYTES:
            out.append(f"writes about {size(self.disk_bytes)}: raise output.sample_every / "
                       "contacts_every")
        return out

    def line(self) -> str:
        return (f"~{self.steps:.3g} steps, ~{duration(self.wall_seconds)} serial, memory "
                f"~{size(self.memory_bytes)}, disk ~{size(self.disk_bytes)}")


def estimate(raw: dict[str, Any], phi0: float | None = None,
             p0: float | None = None) -> Estimate:
    """The :class:`Estimate` of a scene given as its dict (``Scene.to_dict()``); ``phi0``,
    ``p0``: the volume fraction and pressure it starts from when its first stage is a
    restart (from the restart's sidecar: the caller reads it; None where unknown)."""
    n = int(raw["particles"]["n"])
    out = raw.get("output", {})
    from_restart = raw["stages"][0]["type"] == "restart"
    steps, _ = stage_steps(raw, phi0 if from_restart else None, p0 if from_restart else None)
    n_ckpt = sum(s["type"] == "checkpoint" for s in raw["stages"])
    sample, contacts, dump = (out.get(k, d) for k, d in (
        ("sample_every", 1000), ("contacts_every", 0), ("dump_every", 0)))
    disk = (FILE_BASE + steps / sample * SERIES_ROW
            + (steps / contacts * SNAPSHOT_PER_ATOM * n if contacts else 0.0)
            + (2 + n_ckpt) * RESTART_PER_ATOM * n
            + (steps / dump * DUMP_PER_ATOM * n if dump else 0.0))
    return Estimate(n=n, steps=steps, wall_seconds=steps * n / ATOM_STEPS_PER_SECOND,
                    memory_bytes=MEMORY_BASE + MEMORY_PER_ATOM * n, disk_bytes=disk,
                    start_unknown=from_restart and phi0 is None)


def duration(seconds: float) -> str:
    """``42 s``, ``7.5 min``, ``3.2 h``, ``12 d``, ``4.3e+03 y``."""
    for unit, width in (("y", 365 * 86400.0), ("d", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 2 * width:
            return f"{seconds / width:.2g} {unit}"
    return f"{seconds:.0f} s"


def size(nbytes: float) -> str:
    """``512 B``, ``3.4 MB``, ``18 GB``, ``2.1 TB`` (powers of 1000)."""
    for unit, width in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= width:
            return f"{nbytes / width:.3g} {unit}"
    return f"{nbytes:.0f} B"
