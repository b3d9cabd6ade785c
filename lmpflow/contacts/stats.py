"""One sample's contacts as pure functions on arrays: the per-contact record, rattlers,
coordination, the sample's row.

Rattlers: particles with fewer than ``min_contacts`` contacts are removed, and the removal is
repeated until every remaining particle has at least ``min_contacts`` contacts among the
remaining ones; ``z_star`` is the mean contact number of the rest. Default minimum: d+1 = 4 for
frictionless scenes, 2 for frictional ones (with friction a sphere can be held by 2 contacts;
with 4 the iterated removal empties a frictional packing near its isostatic z = 4).

One sample's observables (:func:`series_row`) from the global values LAMMPS reports and the
contacts' statistics (:func:`network_stats` of the gathered contacts, or the same computed by
the lmpflow/hooke plugin's ``compute lmpflow/network``):

* normal elastic energy :math:`E_n = \\sum_c \\tfrac12 k_n \\delta_c^2`, with
  :math:`\\delta_c = r_i + r_j - |x_i - x_j|`;
* tangential elastic energy :math:`E_t = \\sum_c \\tfrac12 k_t |\\xi_c|^2`. LAMMPS keeps the
  tangential spring :math:`\\xi` private, but after every force update (stick or slip)
  ``linear_history`` satisfies :math:`k_t\\xi = -(F_t + \\gamma_t v_{t,rel})` with
  :math:`v_{t,rel} = v_t - (r_i\\omega_i + r_j\\omega_j)\\times n`
  (``src/GRANULAR/gran_sub_mod_tangential.cpp``). LAMMPS evaluates it with half-step velocities;
  we use the full-step ones, an error of order :math:`\\gamma_t \\Delta t/m` (< 1e-3 here).
* non-affine kinetic energy: the deck compresses with ``fix deform ... remap x``, which maps
  positions affinely and leaves velocities alone, so ``v`` is already the velocity relative to
  the affine flow and :math:`E_k = \\sum_i \\tfrac12 m_i v_i^2` is non-affine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lmpflow.model import physics
from lmpflow.model.config import Material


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


def rattlers(id1: np.ndarray, id2: np.ndarray, n_atoms: int, min_contacts: int) -> np.ndarray:
    """Boolean mask (index = atom id - 1) of rattlers by iterated removal (see module doc)."""
    keep = np.ones(n_atoms, dtype=bool)
    a, b = id1 - 1, id2 - 1
    while True:
        live = keep[a] & keep[b]
        z = np.bincount(a[live], minlength=n_atoms) + np.bincount(b[live], minlength=n_atoms)
        drop = keep & (z < min_contacts)
        if not drop.any():
            return ~keep
        keep &= ~drop


def coordination(id1: np.ndarray, id2: np.ndarray, n_atoms: int,
                 min_contacts: int) -> tuple[float, float, int]:
    """(z, z_star, n_rattlers): z = 2 N_c/N; z_star over non-rattlers."""
    z = 2.0 * len(id1) / n_atoms
    rat = rattlers(id1, id2, n_atoms, min_contacts)
    rest = int((~rat).sum())
    live = ~rat[id1 - 1] & ~rat[id2 - 1]
    z_star = 2.0 * int(live.sum()) / rest if rest else 0.0
    return z, z_star, int(rat.sum())


def coordination_once(id1: np.ndarray, id2: np.ndarray, n_atoms: int,
                      min_contacts: int) -> float:
    """z* after one removal pass: particles with fewer than ``min_contacts`` contacts are
    dropped once, z* = 2 (contacts among the rest) / (their number)."""
    z = np.bincount(id1 - 1, minlength=n_atoms) + np.bincount(id2 - 1, minlength=n_atoms)
    keep = z >= min_contacts
    rest = int(keep.sum())
    return 2.0 * int((keep[id1 - 1] & keep[id2 - 1]).sum()) / rest if rest else 0.0


NETWORK_STATS = ("n_contacts", "z", "z_star", "n_rattlers", "z_star_2", "z_star_4",
                 "z_star_4_once", "ep_normal", "ep_tangential", "max_overlap")
"""One sample's contact statistics, in the order of the plugin's ``compute lmpflow/network``
vector (which computes them natively and is tested against :func:`network_stats`)."""


def network_stats(contacts: Contacts, kn: float, n_atoms: int,
                  min_contacts: int) -> dict[str, float]:
    """The contact statistics of one sample (:data:`NETWORK_STATS`): the number of contacts,
    z, z* and rattlers with ``min_contacts``, z* with 2 and with 4, z* with 4 after one
    removal pass, :math:`E_n = \\sum_c \\tfrac12 k_n \\delta_c^2`, :math:`E_t = \\sum_c e_{t,c}`
    and the largest overlap over the smaller diameter."""
    z, z_star, n_rat = coordination(contacts.id1, contacts.id2, n_atoms, min_contacts)
    z2, z4 = (z_star if k == min_contacts else
              coordination(contacts.id1, contacts.id2, n_atoms, k)[1] for k in (2, 4))
    return {"n_contacts": contacts.n, "z": z, "z_star": z_star, "n_rattlers": n_rat,
            "z_star_2": z2, "z_star_4": z4,
            "z_star_4_once": coordination_once(contacts.id1, contacts.id2, n_atoms, 4),
            "ep_normal": float(0.5 * kn * np.sum(contacts.delta**2)),
            "ep_tangential": float(np.sum(contacts.et)), "max_overlap": contacts.max_overlap}


def stats_from_vector(vector: np.ndarray) -> dict[str, float]:
    """:data:`NETWORK_STATS` from ``compute lmpflow/network``'s vector (counts as int)."""
    out = dict(zip(NETWORK_STATS, (float(v) for v in vector)))
    out["n_contacts"], out["n_rattlers"] = int(out["n_contacts"]), int(out["n_rattlers"])
    return out


def series_row(*, values: dict[str, float], stats: dict[str, float], material: Material,
               d: float, v0: float, strain_rate: float, stage: int,
               branch: int) -> dict[str, float]:
    """One row of the time series from :func:`global_values` and the sample's
    :func:`network_stats`."""
    vol, press, ek, er = values["vol"], values["press"], values["ke"], values["erot"]
    ep = stats["ep_normal"] + stats["ep_tangential"]
    rho = material.density
    return {
        "step": values["step"], "time": values["time"],
        "strain_v": math.log(v0 / vol), "phi": values["phi"],
        "p": press * d / material.kn, "ek_trans": ek, "ek_rot": er,
        "ep_normal": stats["ep_normal"], "ep_tangential": stats["ep_tangential"],
        "ek_ep": ek / ep if ep > 0 else (math.inf if ek > 0 else math.nan),
        "z": stats["z"], "z_star": stats["z_star"], "n_contacts": stats["n_contacts"],
        "n_rattlers": stats["n_rattlers"],
        "inertial_number": (physics.inertial_number(abs(strain_rate), d, rho,
                                                    press * d / material.kn, material.kn)
                            if press > 0 else math.nan),
        "max_overlap": stats["max_overlap"],
        "stage": stage, "branch": branch, "strain_rate": strain_rate,
        "z_star_2": stats["z_star_2"], "z_star_4": stats["z_star_4"],
        "z_star_4_once": stats["z_star_4_once"],
    }
