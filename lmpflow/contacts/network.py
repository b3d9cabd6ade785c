"""Contact networks: contacts gained and lost between snapshots, coordination, changed particles.

A contact is identified by its unordered particle-ID pair, encoded as one integer
:math:`k = \\min(i,j)\\,2^{32} + \\max(i,j)`. The key ignores the periodic image through which
the pair touches and the order in which a rank listed it, so a contact that moves across the
box boundary, or that two MPI ranks both report, is one contact. Between consecutive snapshots
A and B of one branch

.. math::  GC = |K_B \\setminus K_A|, \\qquad LC = |K_A \\setminus K_B|,

computed with sorted-array set operations (no Python loop over contacts).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.contacts.stats import coordination

_SHIFT = np.int64(1 << 32)


def pair_keys(id1: np.ndarray, id2: np.ndarray) -> np.ndarray:
    """Sorted unique keys of unordered ID pairs (duplicates and (j, i) listings merged)."""
    a, b = np.asarray(id1, dtype=np.int64), np.asarray(id2, dtype=np.int64)
    return np.unique(np.minimum(a, b) * _SHIFT + np.maximum(a, b))


def unpack(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The (smaller, larger) particle IDs of each key."""
    return keys // _SHIFT, keys % _SHIFT


def changes(before: np.ndarray, after: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(gained, lost) keys between two sorted unique key arrays."""
    return (np.setdiff1d(after, before, assume_unique=True),
            np.setdiff1d(before, after, assume_unique=True))


def snapshot_changes(a: dict[str, Any], b: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(gained, lost) keys from snapshot ``a`` to snapshot ``b`` (dicts with id1, id2)."""
    return changes(pair_keys(a["id1"], a["id2"]), pair_keys(b["id1"], b["id2"]))


def changed_particles(gained: np.ndarray, lost: np.ndarray,
                      n_atoms: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-particle counts (index = id - 1) of contacts gained and lost."""
    def count(keys: np.ndarray) -> np.ndarray:
        i, j = unpack(keys)
        return np.bincount(np.concatenate([i, j]) - 1, minlength=n_atoms)
    return count(gained), count(lost)


def network_series(snapshots: Iterable[dict[str, Any]], n_atoms: int,
                   min_contacts: int) -> pd.DataFrame:
    """One row per snapshot: step, time, p, phi, stage, branch, n_contacts, z, z_star,
    gained, lost.

    ``gained``/``lost`` compare with the previous snapshot of the same branch; the first
    snapshot of each branch has NaN there.
    """
    rows: list[dict[str, float]] = []
    prev: np.ndarray | None = None
    prev_branch = None
    for s in snapshots:
        keys = pair_keys(s["id1"], s["id2"])
        i, j = unpack(keys)
        z, z_star, n_rat = coordination(i, j, n_atoms, min_contacts)
        branch = int(s.get("branch", 0))
        if prev is not None and branch == prev_branch:
            g, lo = changes(prev, keys)
            gained, lost = float(len(g)), float(len(lo))
        else:
            gained = lost = np.nan
        rows.append({"step": int(s["step"]), "time": float(s.get("time", np.nan)),
                     "p": float(s.get("p", np.nan)), "phi": float(s.get("phi", np.nan)),
                     "stage": int(s.get("stage", 0)), "branch": branch,
                     "n_contacts": len(keys), "z": z, "z_star": z_star, "n_rattlers": n_rat,
                     "gained": gained, "lost": lost})
        prev, prev_branch = keys, branch
    return pd.DataFrame(rows, columns=["step", "time", "p", "phi", "stage", "branch",
                                       "n_contacts", "z", "z_star", "n_rattlers", "gained",
                                       "lost"])
