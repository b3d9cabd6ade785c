"""What lmpflow stores of a sample: the series columns and the per-contact fields."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Series columns, in order, as stored in HDF5 ``/series``.
COLUMNS = ("step", "time", "strain_v", "phi", "p", "ek_trans", "ek_rot", "ep_normal",
           "ep_tangential", "ek_ep", "z", "z_star", "n_contacts", "n_rattlers",
           "inertial_number", "max_overlap", "stage", "branch", "strain_rate", "z_star_2",
           "z_star_4", "z_star_4_once")
"""``strain_rate``: the (signed: < 0 while decompressing) volumetric rate of the chunk that
ended at the sample; ``z_star_2``, ``z_star_4``: z_star under the iterated rattler rule with
minimum 2 and 4 (whichever the scene does not use is the other rule, reported beside it);
``z_star_4_once``: the single-pass rule C* = M_4/N_4 (contacts among the particles with at
least 4 contacts over their number, no iteration; :func:`coordination_once`)."""

INT_COLUMNS = frozenset({"step", "n_contacts", "n_rattlers", "stage", "branch"})
"""The series columns stored as 64-bit integers (``i8``); every other one is ``f8``."""

FIRST_COLUMNS = COLUMNS[:18]
"""The columns every version of lmpflow wrote (``step`` ... ``branch``): a file without one is
damaged. The later ones (``strain_rate``, ``z_star_2``, ``z_star_4``, ``z_star_4_once``) may be
missing from a file of an earlier version, and read as NaN."""


def column_dtype(name: str) -> str:
    """The HDF5 type lmpflow stores series column ``name`` as: ``i8`` or ``f8``."""
    return "i8" if name in INT_COLUMNS else "f8"


@dataclass(frozen=True)
class Contacts:
    """Touching pairs (one row each) with the quantities lmpflow stores per contact."""

    id1: np.ndarray
    id2: np.ndarray
    delta: np.ndarray
    """Normal overlap delta_n = r_i + r_j - |x_i - x_j|."""
    fn: np.ndarray
    """Normal force magnitude (elastic + damping), as LAMMPS applies it."""
    ft: np.ndarray
    """Tangential force magnitude |F_t| (spring + dashpot)."""
    et: np.ndarray
    """Tangential elastic energy 1/2 k_t |xi|^2 of each contact."""
    sliding: np.ndarray
    """|F_t| at the Coulomb cap mu |F_n| (relative tolerance 1e-9)."""
    dmin: np.ndarray
    """Smaller diameter of the pair (for max delta/d)."""

    @property
    def n(self) -> int:
        return len(self.id1)

    @property
    def max_overlap(self) -> float:
        """Largest delta / smaller diameter over the contacts (0 without contacts)."""
        return float(np.max(self.delta / self.dmin)) if self.n else 0.0

    @staticmethod
    def empty() -> "Contacts":
        """No contacts."""
        e = np.empty(0)
        return Contacts(e.astype(np.int64), e.astype(np.int64), e, e, e, e, e.astype(bool), e)

    @staticmethod
    def concat(parts: list["Contacts"]) -> "Contacts":
        return Contacts(*[np.concatenate([getattr(p, f) for p in parts])
                          for f in Contacts.__dataclass_fields__])
