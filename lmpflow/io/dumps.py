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
* z, z_star, contacts gained and lost (:mod:`lmpflow.contacts.network`).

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

from lmpflow.contacts import network
from lmpflow.contacts.stats import coordination
from lmpflow.model.generate import solid_volume
from lmpflow.model.physics import sphere_mass


@dataclass(frozen=True)
class Frame:
    """One dump frame, atoms ordered by id."""

    step: int
    box: np.ndarray
    ids: np.ndarray
    x: np.ndarray
    radius: np.ndarray
    v: np.ndarray | None


def check_dump(path: str | Path) -> list[str]:
    """The ATOMS columns of a LAMMPS custom dump, after checking its structure: every frame
    whole (its header, box and as many atom lines as it says, each of as many fields as the
    header has columns) and all frames of the same columns. One pass over the text.

    Raises
    ------
    ValueError
        Naming the file, the frame (and step) and what is wrong: a dump cut short or
        overwritten is not read as the frames before the damage.
    """
    cols: list[str] | None = None
    frames = 0
    try:
        with open(path) as f:
            while True:
                line = f.readline()
                if not line:
                    break
                where = f"dump {path}: frame {frames}"
                head = [line.rstrip("\n")] + [f.readline().rstrip("\n") for _ in range(4)]
                if head[0] != "ITEM: TIMESTEP" or head[2] != "ITEM: NUMBER OF ATOMS" or \
                        not head[4].startswith("ITEM: BOX BOUNDS"):
                    raise ValueError(f"{where}: not a LAMMPS dump frame header (ITEM: TIMESTEP, "
                                     "NUMBER OF ATOMS, BOX BOUNDS)")
                try:
                    step, n = int(head[1]), int(head[3])
                except ValueError:
                    raise ValueError(f"{where}: its step {head[1]!r} or atom count "
                                     f"{head[3]!r} is not an integer") from None
                where += f" (step {step})"
                box = [f.readline() for _ in range(3)]
                if any(len(b.split()) < 2 for b in box):
                    raise ValueError(f"{where}: its box bounds are cut short")
                atoms = f.readline()
                if not atoms.startswith("ITEM: ATOMS"):
                    raise ValueError(f"{where}: no ITEM: ATOMS line after its box")
                these = atoms.split()[2:]
                if cols is not None and these != cols:
                    raise ValueError(f"{where}: columns {these}, the first frame's {cols}")
                cols = these
                for k in range(n):
                    got = len(f.readline().split())
                    if got != len(cols):
                        end = got == 0 or not f.readline()  # the file ends here
                        raise ValueError(f"{where}: atom line {k + 1} of {n} has {got} fields, "
                                         f"not {len(cols)}" + (" (the dump is cut short)"
                                                               if end else ""))
                frames += 1
    except UnicodeDecodeError:
        raise ValueError(f"dump {path}: not a text file (not UTF-8)") from None
    if cols is None:
        raise ValueError(f"dump {path}: no frame (an empty file)")
    return cols


def read_dump(path: str | Path) -> Iterator[Frame]:
    """Frames of a LAMMPS custom dump (positions in float64), its structure checked first
    (:func:`check_dump`); ValueError naming the file when it cannot be read."""
    coord_sets = (("x", "y", "z"), ("xu", "yu", "zu"))
    cols = check_dump(path)
    import MDAnalysis as mda  # after the check: its import takes a second
    if "radius" not in cols or "id" not in cols:
        raise ValueError(f"dump {path}: columns {cols} must include id and radius")
    xyz = next((c for c in coord_sets if set(c) <= set(cols)), None)
    if xyz is None:
        raise ValueError(f"dump {path}: needs x y z (or xu yu zu) columns, found {cols}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # MDAnalysis warns about missing masses/topology
            u = mda.Universe(str(path), format="LAMMPSDUMP", topology_format="LAMMPSDUMP",
                             dt=1.0, additional_columns=["radius", *xyz])
    except (ValueError, IndexError, KeyError) as err:  # a value that is not a number
        raise ValueError(f"dump {path}: not readable as a LAMMPS dump ({err})") from None
    offsets = u.trajectory._offsets
    with open(path) as raw:
        try:
            for ts in u.trajectory:
                x = np.column_stack([ts.data[c] for c in xyz]).astype(np.float64)
                v = ts.velocities.astype(np.float64) if ts.has_velocities else None
                frame = Frame(int(ts.data["step"]), _box(raw, offsets[ts.frame]),
                              np.sort(np.asarray(u.atoms.ids, dtype=np.int64)), x,
                              np.asarray(ts.data["radius"], dtype=np.float64), v)
                yield frame
        except (ValueError, IndexError, KeyError) as err:  # MDAnalysis reading a frame
            raise ValueError(f"dump {path}: not readable as a LAMMPS dump ({err})") from None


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
