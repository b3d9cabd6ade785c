"""What lmpflow stores of a sample: the series columns (the per-contact fields are
:class:`lmpflow.contacts.stats.Contacts`)."""

from __future__ import annotations

#: Series columns, in order, as stored in HDF5 ``/series``.
COLUMNS = ("step", "time", "strain_v", "phi", "p", "ek_trans", "ek_rot", "ep_normal",
           "ep_tangential", "ek_ep", "z", "z_star", "n_contacts", "n_rattlers",
           "inertial_number", "max_overlap", "stage", "branch", "strain_rate", "z_star_2",
           "z_star_4", "z_star_4_once")
"""``strain_rate``: the (signed: < 0 while decompressing) volumetric rate of the chunk that
ended at the sample; ``z_star_2``, ``z_star_4``: z_star under the iterated rattler rule with
minimum 2 and 4 (whichever the scene does not use is the other rule, reported beside it);
``z_star_4_once``: the single-pass rule C* = M_4/N_4 (contacts among the particles with at
least 4 contacts over their number, no iteration;
:func:`lmpflow.contacts.stats.coordination_once`)."""

INT_COLUMNS = frozenset({"step", "n_contacts", "n_rattlers", "stage", "branch"})
"""The series columns stored as 64-bit integers (``i8``); every other one is ``f8``."""

FIRST_COLUMNS = COLUMNS[:18]
"""The columns every version of lmpflow wrote (``step`` ... ``branch``): a file without one is
damaged. The later ones (``strain_rate``, ``z_star_2``, ``z_star_4``, ``z_star_4_once``) may be
missing from a file of an earlier version, and read as NaN."""


def column_dtype(name: str) -> str:
    """The HDF5 type lmpflow stores series column ``name`` as: ``i8`` or ``f8``."""
    return "i8" if name in INT_COLUMNS else "f8"
