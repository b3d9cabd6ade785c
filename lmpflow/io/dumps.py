"""Runs made outside lmpflow: LAMMPS custom dumps (read with MDAnalysis) and thermo logs.

The dump needs ``id radius x y z`` (any coordinate convention MDAnalysis reads); ``vx vy vz``
add the kinetic energy. Contacts are found from positions and radii alone: pairs with
:math:`|x_i - x_j|_{\\text{periodic}} < r_i + r_j` by a periodic ``scipy.spatial.cKDTree``
(``boxsize`` = box edges), the same touch test as the hooke normal model of
``pair_style granular``. Per frame:

* :math:`\\phi = \\sum_i \\tfrac43\\pi r_i^3 / V`;
* :math:`E_n = \\tfrac12 k_n \\sum_c \\delta_c^2`, :math:`E_k = \\tfrac12\\sum_i m_i v_i^2`;
* the elastic normal contact pressure, dimensionless,
  :math:`p = \\frac{d}{k_n}\\,\\frac{1}{3V}\\sum_c k_n \\delta_c |r_{ij}|` (no damping or
  tangential part, so close to LAMMPS's virial pressure only in quasi-static states);
* z, z_star, contacts gained and lost (:mod:`lmpflow.post.network`).

MDAnalysis keeps ``Timestep.positions`` and the box in float32 (about 2e-6 absolute error in
a box of edge 20, enough to misclassify a contact with a tiny overlap); this module asks it
for the coordinate columns again as ``additional_columns``, which it parses as float64, and
reads the box bounds from each frame's header at MDAnalysis's frame offsets.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from lmpflow.model.generate import solid_volume
from lmpflow.model.physics import sphere_mass
from lmpflow.post import network
from lmpflow.post.contacts import coordination


@dataclass(frozen=True)
class Frame:
    """One dump frame, atoms ordered by id."""

    step: int
    box: np.ndarray
    ids: np.ndarray
    x: np.ndarray
    radius: np.ndarray
    v: np.ndarray | None


def read_dump(path: str | Path) -> Iterator[Frame]:
    """Frames of a LAMMPS custom dump (positions in float64)."""
    import MDAnalysis as mda

    coord_sets = (("x", "y", "z"), ("xu", "yu", "zu"))
    with open(path) as f:
        header = ""
        for line in f:
            if line.startswith("ITEM: ATOMS"):
                header = line
                break
    cols = header.split()[2:]
    if "radius" not in cols or "id" not in cols:
        raise ValueError(f"dump {path}: columns {cols} must include id and radius")
    xyz = next((c for c in coord_sets if set(c) <= set(cols)), None)
    if xyz is None:
        raise ValueError(f"dump {path}: needs x y z (or xu yu zu) columns, found {cols}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # MDAnalysis warns about missing masses/topology
        u = mda.Universe(str(path), format="LAMMPSDUMP", topology_format="LAMMPSDUMP", dt=1.0,
                         additional_columns=["radius", *xyz])
    offsets = u.trajectory._offsets
    with open(path) as raw:
        for ts in u.trajectory:
            x = np.column_stack([ts.data[c] for c in xyz]).astype(np.float64)
            v = ts.velocities.astype(np.float64) if ts.has_velocities else None
            yield Frame(int(ts.data["step"]), _box(raw, offsets[ts.frame]),
                        np.sort(np.asarray(u.atoms.ids, dtype=np.int64)), x,
                        np.asarray(ts.data["radius"], dtype=np.float64), v)


def _box(f, offset: int) -> np.ndarray:
    """Box edges in float64 from the frame header (MDAnalysis keeps them in float32)."""
    f.seek(offset)
    lines = [f.readline() for _ in range(8)]
    bounds = np.array([[float(v) for v in ln.split()[:2]] for ln in lines[5:8]])
    if "xy" in lines[4]:
        raise ValueError("triclinic dumps are not supported (the chapter's box is a cube)")
    return bounds[:, 1] - bounds[:, 0]


def find_contacts(x: np.ndarray, radius: np.ndarray, box: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(i, j, delta, dist) of touching pairs (0-based indices i < j), periodic in all axes."""
    box = np.asarray(box, dtype=float)
    xw = np.mod(x, box)
    xw[xw >= box] = 0.0  # np.mod can round up to the edge
    tree = cKDTree(xw, boxsize=box)
    pairs = tree.query_pairs(2.0 * float(radius.max()), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    dx = xw[i] - xw[j]
    dx -= box * np.round(dx / box)
    dist = np.sqrt(np.einsum("ij,ij->i", dx, dx))
    delta = radius[i] + radius[j] - dist
    hit = delta > 0
    return i[hit], j[hit], delta[hit], dist[hit]


def frame_row(frame: Frame, *, kn: float, density: float, d: float, min_contacts: int,
              prev: np.ndarray | None) -> tuple[dict[str, float], np.ndarray]:
    """Observables of one frame (see module doc) and its contact keys."""
    i, j, delta, dist = find_contacts(frame.x, frame.radius, frame.box)
    keys = network.pair_keys(frame.ids[i], frame.ids[j])
    n = len(frame.ids)
    vol = float(np.prod(frame.box))
    z, z_star, n_rat = coordination(i + 1, j + 1, n, min_contacts)  # positions, not ids
    en = 0.5 * kn * float(np.sum(delta**2))
    ek = math.nan
    if frame.v is not None:
        m = sphere_mass(frame.radius, density)
        ek = 0.5 * float(np.sum(m * np.einsum("ij,ij->i", frame.v, frame.v)))
    gained = lost = math.nan
    if prev is not None:
        g, lo = network.changes(prev, keys)
        gained, lost = float(len(g)), float(len(lo))
    row = {"step": frame.step, "phi": solid_volume(frame.radius) / vol,
           "p": d / (3 * vol) * float(np.sum(delta * dist)), "ek_trans": ek, "ep_normal": en,
           "ek_ep": ek / en if en > 0 else math.nan, "z": z, "z_star": z_star,
           "n_contacts": len(keys), "n_rattlers": n_rat, "gained": gained, "lost": lost,
           "max_overlap": float(np.max(delta / (2 * np.minimum(frame.radius[i],
                                                               frame.radius[j]))))
           if len(delta) else 0.0}
    return row, keys


def analyze_dump(path: str | Path, *, kn: float, density: float, min_contacts: int,
                 dt: float | None = None) -> pd.DataFrame:
    """One row per dump frame (:func:`frame_row`), plus ``time`` when ``dt`` is given."""
    rows, prev, d = [], None, None
    for fr in read_dump(path):
        d = 2.0 * float(np.mean(fr.radius)) if d is None else d
        row, prev = frame_row(fr, kn=kn, density=density, d=d, min_contacts=min_contacts,
                              prev=prev)
        rows.append(row)
    df = pd.DataFrame(rows)
    df.insert(1, "time", df["step"] * dt if dt else np.nan)
    return df


def read_log(path: str | Path) -> pd.DataFrame:
    """Thermo output of a LAMMPS log (all runs, repeated first steps dropped)."""
    from lammps.formats import LogFile

    runs = [pd.DataFrame(r) for r in LogFile(str(path)).runs if r]
    if not runs:
        raise ValueError(f"log {path}: no thermo output found")
    df = pd.concat(runs, ignore_index=True)
    return df.drop_duplicates(subset="Step", keep="last").reset_index(drop=True)
