"""Contact changes of a run, per particle between two of its snapshots, and as a file OVITO and
ParaView open: a LAMMPS text dump.

Chosen over VTK or extended XYZ because OVITO reads LAMMPS dumps natively (custom columns
become particle properties: colour by ``gained``/``lost``, size by ``radius``), ParaView
reads them through its LAMMPS dump reader, and MDAnalysis, which lmpflow already depends on,
is a reference reader for the tests: no new dependency. One frame: the positions of snapshot
B (wrapped into the periodic box), each particle's radius and the number of contacts it
gained and lost between snapshots A and B (Figure 12.2(d)).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lmpflow.contacts import network
from lmpflow.errors import ConfigError
from lmpflow.io.output import replacing
from lmpflow.io.store import check_run, read_radii, read_snapshot, snapshot_count

COLUMNS = ("id", "type", "x", "y", "z", "radius", "gained", "lost")


def dump_text(x: np.ndarray, radius: np.ndarray, gained: np.ndarray, lost: np.ndarray,
              box: np.ndarray, step: int) -> str:
    """One LAMMPS dump frame (``ITEM: ATOMS id type x y z radius gained lost``; ids 1..N in
    snapshot order, periodic box ``[lo, hi]`` per axis); pure."""
    n = len(x)
    lo_hi = np.asarray(box, dtype=float).reshape(3, 2)
    head = ["ITEM: TIMESTEP", str(int(step)), "ITEM: NUMBER OF ATOMS", str(n),
            "ITEM: BOX BOUNDS pp pp pp", *[f"{a:.17g} {b:.17g}" for a, b in lo_hi],
            "ITEM: ATOMS " + " ".join(COLUMNS)]
    rows = [f"{i + 1} 1 {p[0]:.17g} {p[1]:.17g} {p[2]:.17g} {r:.17g} {int(g)} {int(ll)}"
            for i, (p, r, g, ll) in enumerate(zip(x, radius, gained, lost))]
    return "\n".join(head + rows) + "\n"


def wrapped(x: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions wrapped into the periodic box ``[0, L)`` per axis (snapshots store the edge
    lengths only; a shift by whole periods is the same packing) and that box as (3, 2)."""
    edges = np.broadcast_to(np.asarray(edges, dtype=float).ravel(), (3,))
    return np.mod(x, edges), np.column_stack([np.zeros(3), edges])


def changed_positions(run_dir: str | Path, snap_a: int, snap_b: int
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """(x, radius, gained-count, lost-count) per particle between two snapshots; x from B.

    None when the run stored no positions (runs made before lmpflow 0.2).
    """
    a, b = read_snapshot(run_dir, snap_a, ("id1", "id2")), read_snapshot(run_dir, snap_b)
    if "x" not in b:
        return None
    r = read_radii(run_dir)
    g, lo = network.snapshot_changes(a, b)
    gc, lc = network.changed_particles(g, lo, len(b["x"]))
    return b["x"], (r if r is not None else np.ones(len(b["x"]))), gc, lc


def export_changes(run_dir: str | Path, snap_a: int, snap_b: int, path: str | Path) -> Path:
    """Write the contact changes between snapshots ``snap_a`` and ``snap_b`` (0-based) of a
    run to ``path`` (a LAMMPS dump; an existing file there is replaced atomically,
    :func:`lmpflow.io.output.replacing`).

    Raises
    ------
    ConfigError
        When the indices or the run do not allow it, or ``path`` is a folder (nothing is
        written).
    DamagedFileError
        When the run's HDF5 file is damaged: its config, series or snapshots (checked before
        anything is written, also where the export does not use them).
    """
    check_run(run_dir)  # the whole file's attributes, scene and series
    n = snapshot_count(run_dir)
    for key, v in (("snapshot A", snap_a), ("snapshot B", snap_b)):
        if not 0 <= v < n:
            raise ConfigError(f"{key} = {v}: allowed 0 to {n - 1} (the run has {n} contact "
                              "snapshots)")
    got = changed_positions(run_dir, snap_a, snap_b)
    if got is None:
        raise ConfigError(f"{run_dir}: its snapshots hold no positions (runs before lmpflow "
                          "0.2): nothing to export")
    x, r, gc, lc = got
    snap = read_snapshot(run_dir, snap_b, ())
    if "box" not in snap:
        raise ConfigError(f"{run_dir}: snapshot {snap_b} has no box: nothing to export")
    xw, box = wrapped(x, snap["box"])
    text = dump_text(xw, r, gc, lc, box, int(snap.get("step", 0)))
    with replacing(path) as tmp:
        tmp.write_text(text)
    return Path(path)
