"""Contact networks as pure functions on arrays: rattlers, coordination, one sample's row.

Rattlers: particles with fewer than ``min_contacts`` contacts are removed, and the removal is
repeated until every remaining particle has at least ``min_contacts`` contacts among the
remaining ones; ``z_star`` is the mean contact number of the rest. Default minimum: d+1 = 4 for
frictionless scenes, 2 for frictional ones (with friction a sphere can be held by 2 contacts;
with 4 the iterated removal empties a frictional packing near its isostatic z = 4).

One sample's observables (:func:`series_row`) from the global values LAMMPS reports and the
gathered contacts:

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

import numpy as np

from lmpflow.io.schema import Contacts
from lmpflow.model import physics
from lmpflow.model.config import Material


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


def series_row(*, values: dict[str, float], contacts: Contacts, material: Material, d: float,
               v0: float, n_atoms: int, min_contacts: int, strain_rate: float, stage: int,
               branch: int) -> dict[str, float]:
    """One row of the time series from :func:`global_values` and the gathered contacts."""
    vol, press, ek, er = values["vol"], values["press"], values["ke"], values["erot"]
    en = float(0.5 * material.kn * np.sum(contacts.delta**2))
    et = float(np.sum(contacts.et))
    ep = en + et
    z, z_star, n_rat = coordination(contacts.id1, contacts.id2, n_atoms, min_contacts)
    z2, z4 = (z_star if k == min_contacts else
              coordination(contacts.id1, contacts.id2, n_atoms, k)[1] for k in (2, 4))
    rho = material.density
    return {
        "step": values["step"], "time": values["time"],
        "strain_v": math.log(v0 / vol), "phi": values["phi"],
        "p": press * d / material.kn, "ek_trans": ek, "ek_rot": er, "ep_normal": en,
        "ep_tangential": et,
        "ek_ep": ek / ep if ep > 0 else (math.inf if ek > 0 else math.nan),
        "z": z, "z_star": z_star, "n_contacts": contacts.n, "n_rattlers": n_rat,
        "inertial_number": (physics.inertial_number(abs(strain_rate), d, rho,
                                                    press * d / material.kn, material.kn)
                            if press > 0 else math.nan),
        "max_overlap": contacts.max_overlap,
        "stage": stage, "branch": branch, "strain_rate": strain_rate, "z_star_2": z2,
        "z_star_4": z4,
        "z_star_4_once": coordination_once(contacts.id1, contacts.id2, n_atoms, 4),
    }
