"""Observe a live LAMMPS state: contacts, energies, coordination, pressure.

Energies that LAMMPS does not report are computed here from per-contact data:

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

Rattlers: particles with fewer than ``min_contacts`` contacts are removed, and the removal is
repeated until every remaining particle has at least ``min_contacts`` contacts among the
remaining ones; ``z_star`` is the mean contact number of the rest. Default minimum: d+1 = 4 for
frictionless scenes, 2 for frictional ones (with friction a sphere can be held by 2 contacts;
with 4 the iterated removal empties a frictional packing near its isostatic z = 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lmpflow.model import physics
from lmpflow.model.config import Material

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

_LOCAL, _ARRAY = 2, 2  # LMP_STYLE_LOCAL, LMP_TYPE_ARRAY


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


def _atoms(lmp: Any) -> dict[str, np.ndarray]:
    n = int(lmp.extract_global("nlocal")) + int(lmp.extract_global("nghost"))
    get = lmp.numpy.extract_atom
    return {"id": np.asarray(get("id", nelem=n)).astype(np.int64),
            "radius": np.asarray(get("radius", nelem=n)),
            "v": np.asarray(get("v", nelem=n, dim=3)),
            "omega": np.asarray(get("omega", nelem=n, dim=3))}


def local_contacts(lmp: Any, material: Material) -> Contacts:
    """The touching pairs LAMMPS lists on this rank, with their tangential springs: read from
    the lmpflow/hooke plugin's compute (``lf_cpp``), else reconstructed from pair granular's."""
    if lmp.has_id("compute", "lf_cpp"):
        return _plugin_contacts(lmp, material)
    pairs = lmp.numpy.extract_compute("lf_cpa", _LOCAL, _ARRAY)
    data = lmp.numpy.extract_compute("lf_cpl", _LOCAL, _ARRAY)
    if pairs is None or data is None or np.size(pairs) == 0:
        return Contacts.empty()
    pairs = np.asarray(pairs, dtype=float).reshape(-1, 2).astype(np.int64)
    data = np.asarray(data, dtype=float).reshape(len(pairs), -1)
    atoms = _atoms(lmp)
    lookup = np.full(int(atoms["id"].max()) + 1, -1, dtype=np.int64)
    n_local = int(lmp.extract_global("nlocal"))
    lookup[atoms["id"]] = np.arange(len(atoms["id"]))  # periodic images carry identical data
    lookup[atoms["id"][:n_local]] = np.arange(n_local)  # prefer the owned copy
    i, j = lookup[pairs[:, 0]], lookup[pairs[:, 1]]
    dist, fn, f_t, dx = data[:, 0], data[:, 1], data[:, 2:5], data[:, 5:8]
    ri, rj = atoms["radius"][i], atoms["radius"][j]
    n = dx / dist[:, None]
    vr = atoms["v"][i] - atoms["v"][j]
    vt = vr - np.einsum("ij,ij->i", vr, n)[:, None] * n
    wr = ri[:, None] * atoms["omega"][i] + rj[:, None] * atoms["omega"][j]
    vtr = vt - np.cross(wr, n)
    ft = np.linalg.norm(f_t, axis=1)
    if material.mu > 0 and material.kt > 0:
        spring = -(f_t + material.gamma_t * vtr)  # = k_t xi
        et = 0.5 * np.einsum("ij,ij->i", spring, spring) / material.kt
    else:
        et = np.zeros(len(dist))
    sliding = (material.mu > 0) & (ft >= material.mu * np.abs(fn) * (1 - 1e-9)) & (ft > 0)
    return Contacts(pairs[:, 0], pairs[:, 1], ri + rj - dist, np.abs(fn), ft, et, sliding,
                    2.0 * np.minimum(ri, rj))


def gather_positions(lmp: Any) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, 3) and radii (N,) of all atoms ordered by id (collective over ranks)."""
    n = int(lmp.get_natoms())
    x = np.ctypeslib.as_array(lmp.gather_atoms("x", 1, 3)).reshape(n, 3).copy()
    r = np.ctypeslib.as_array(lmp.gather_atoms("radius", 1, 1)).copy()
    return x, r


def box_length(lmp: Any) -> np.ndarray:
    """Edge lengths (3,) of the orthogonal periodic box."""
    lo, hi = lmp.extract_box()[:2]
    return np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float)


def _plugin_contacts(lmp: Any, material: Material) -> Contacts:
    """Columns of ``lf_cpp``: F_n, |F_t|, 1/2 k_t |xi|^2 (the plugin's stored spring), id_i,
    id_j, delta, smaller diameter."""
    data = lmp.numpy.extract_compute("lf_cpp", _LOCAL, _ARRAY)
    if data is None or np.size(data) == 0:
        return Contacts.empty()
    data = np.asarray(data, dtype=float).reshape(-1, 7)
    fn, ft = np.abs(data[:, 0]), data[:, 1]
    sliding = (material.mu > 0) & (ft >= material.mu * fn * (1 - 1e-9)) & (ft > 0)
    return Contacts(data[:, 3].astype(np.int64), data[:, 4].astype(np.int64), data[:, 5].copy(),
                    fn, ft.copy(), data[:, 2].copy(), sliding, data[:, 6].copy())


def gather_contacts(c: Contacts, comm: Any) -> Contacts | None:
    """All ranks' contacts on rank 0 (``None`` elsewhere); identity without MPI."""
    if comm is None:
        return c
    parts = comm.gather(c, root=0)
    return Contacts.concat(parts) if parts is not None else None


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


def global_values(lmp: Any) -> dict[str, float]:
    """Step, time, volume, phi and the global computes (pressure, KE, rotational KE).

    Collective: every rank must call it. A compute that is not current at this step (a run
    stopped by ``fix halt`` between thermo steps) is evaluated here, with MPI reductions.
    """
    return {"step": int(lmp.get_thermo("step")), "time": float(lmp.get_thermo("time")),
            "vol": float(lmp.get_thermo("vol")), "phi": float(lmp.extract_variable("lf_phi")),
            "press": float(lmp.extract_compute("lf_press", 0, 0)),
            "ke": float(lmp.extract_compute("lf_ke", 0, 0)),
            "erot": float(lmp.extract_compute("lf_erot", 0, 0))}


def series_row(*, values: dict[str, float], contacts: Contacts, material: Material, d: float,
               v0: float, n_atoms: int, min_contacts: int, strain_rate: float, stage: int,
               branch: int) -> dict[str, float]:
    """One row of the time series from :func:`global_values` and the gathered contacts."""
    vol, press, ek, er = values["vol"], values["press"], values["ke"], values["erot"]
    en = float(0.5 * material.kn * np.sum(contacts.delta**2))
    et = float(np.sum(contacts.et))
    ep = en + et
    z, z_star, n_rat = coordination(contacts.id1, contacts.id2, n_atoms, min_contacts)
    z2, z4 = (coordination(contacts.id1, contacts.id2, n_atoms, k)[1] for k in (2, 4))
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
