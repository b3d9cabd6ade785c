"""Observe a live LAMMPS state (reads LAMMPS only): per-contact data, positions, the box and
the global computes.

The sample's row is :func:`lmpflow.contacts.stats.series_row`, from what is read here: the
contacts' statistics (the plugin's ``compute lmpflow/network`` where there is one, else
:func:`~lmpflow.contacts.stats.network_stats` of the contacts: tested to give the same counts,
the energies to roundoff).

LAMMPS keeps the tangential spring :math:`\\xi` private, but after every force update (stick
or slip) ``linear_history`` satisfies :math:`k_t\\xi = -(F_t + \\gamma_t v_{t,rel})` with
:math:`v_{t,rel} = v_t - (r_i\\omega_i + r_j\\omega_j)\\times n`
(``src/GRANULAR/gran_sub_mod_tangential.cpp``): pair granular's ``1/2 k_t |xi|^2`` is
reconstructed from it here (the plugin reports its stored spring). LAMMPS evaluates it with
half-step velocities; we use the full-step ones, an error of order
:math:`\\gamma_t \\Delta t/m` (< 1e-3 here).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lmpflow.contacts.stats import NETWORK_STATS, Contacts, stats_from_vector
from lmpflow.model.config import Material

_LOCAL, _ARRAY = 2, 2  # LMP_STYLE_LOCAL, LMP_TYPE_ARRAY
_GLOBAL, _VECTOR = 0, 1  # LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR
NETWORK_COMPUTE = "lf_net"
"""The plugin's ``compute lmpflow/network`` in lmpflow's decks (the model block)."""
SAMPLE_FIX = "lf_sample"
"""The driver's ``fix lmpflow/sample`` (the plugin's): samples inside a run."""
_SAMPLE_STYLE = "lmpflow/sample"
_GLOBALS = ("step", "time", "vol", "phi", "press", "ke", "erot")
""":func:`global_values`' keys, the first columns of the sampling fix's rows."""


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


def network_vector(lmp: Any, compute: str = NETWORK_COMPUTE) -> dict[str, float]:
    """A sample's contact statistics (:data:`~lmpflow.contacts.stats.NETWORK_STATS`) from the
    plugin's compute (lmpflow's, or the ``compute`` ID given), the same on every rank
    (collective: every rank must call it)."""
    vec = lmp.numpy.extract_compute(compute, _GLOBAL, _VECTOR)
    return stats_from_vector(np.asarray(vec, dtype=float)[:len(NETWORK_STATS)])


def can_sample_in_run(lmp: Any) -> bool:
    """Whether this LAMMPS has the plugin's sampling fix and the deck its network compute."""
    return bool(lmp.has_style("fix", _SAMPLE_STYLE)) and bool(
        lmp.has_id("compute", NETWORK_COMPUTE))


def sample_fix(every: int) -> str:
    """The command that records :func:`global_values` and :func:`network_vector` inside a run
    every ``every`` steps (but its last step): to issue after the stage's ``fix deform``."""
    return (f"fix {SAMPLE_FIX} all {_SAMPLE_STYLE} {every} lf_press lf_ke lf_erot lf_phi "
            f"{NETWORK_COMPUTE}")


def in_run_samples(lmp: Any) -> list[tuple[dict[str, float], dict[str, float]]]:
    """The samples the sampling fix recorded in the last run, oldest first: for each, what
    :func:`global_values` and :func:`network_vector` read at its step."""
    rows = lmp.numpy.extract_fix(SAMPLE_FIX, _LOCAL, _ARRAY)
    if rows is None or np.size(rows) == 0:
        return []
    rows = np.array(rows, dtype=float).reshape(-1, len(_GLOBALS) + len(NETWORK_STATS))
    out = []
    for r in rows:
        values = dict(zip(_GLOBALS, (float(v) for v in r[:len(_GLOBALS)])))
        values["step"] = int(r[0])
        out.append((values, stats_from_vector(r[len(_GLOBALS):])))
    return out


def gather_contacts(c: Contacts, comm: Any) -> Contacts | None:
    """All ranks' contacts on rank 0 (``None`` elsewhere); identity without MPI."""
    if comm is None:
        return c
    parts = comm.gather(c, root=0)
    return Contacts.concat(parts) if parts is not None else None


def global_values(lmp: Any) -> dict[str, float]:
    """Step, time, volume, phi and the global computes (pressure, KE, rotational KE).

    The time is step * dt (lmpflow's decks keep one time step): LAMMPS's own ``time`` sums
    it run by run, so its last bits would depend on how a stage is chunked.
    Collective: every rank must call it. A compute that is not current at this step (a run
    stopped by ``fix halt`` between thermo steps) is evaluated here, with MPI reductions.
    """
    step = int(lmp.get_thermo("step"))
    return {"step": step, "time": step * float(lmp.extract_global("dt")),
            "vol": float(lmp.get_thermo("vol")), "phi": float(lmp.extract_variable("lf_phi")),
            "press": float(lmp.extract_compute("lf_press", 0, 0)),
            "ke": float(lmp.extract_compute("lf_ke", 0, 0)),
            "erot": float(lmp.extract_compute("lf_erot", 0, 0))}


