"""Small LAMMPS systems for analytic tests, built with the same model block the decks use
(:mod:`lmpflow.bench.spheres`)."""

from __future__ import annotations

from typing import Any

from lmpflow.bench.spheres import spheres

__all__ = ["ENGINES", "atom", "spheres"]

ENGINES = ("lmpflow", "granular")
"""Both contact engines: the lmpflow/hooke plugin and LAMMPS pair granular."""


def atom(lmp: Any, name: str, k: int):
    """Per-atom vector ``name`` of atom id ``k`` (serial)."""
    ids = list(lmp.numpy.extract_atom("id"))
    return lmp.numpy.extract_atom(name)[ids.index(k)].copy()
