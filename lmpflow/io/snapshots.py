"""The per-contact snapshots of a run's HDF5 file, in either layout: this one's contiguous
ragged arrays under ``/snapshots`` (:class:`Ragged`), or the earlier layout's group per
snapshot under ``/contacts`` (:class:`Groups`); :func:`snapshots_of` gives the one a file
holds. Each reads snapshot k, reads them all, and truncates them (a resume).
"""

from __future__ import annotations

from typing import Any

import h5py
import numpy as np

#: /snapshots datasets, one row per snapshot, and their types ((k, 3) for ``box``)
SNAPSHOT_INFO = {"count": "i8", "natoms": "i8", "step": "i8", "time": "f8", "phi": "f8",
                 "p": "f8", "stage": "i8", "branch": "i8", "box": "f8"}
#: /snapshots/contacts datasets, one row per contact (the :class:`Contacts` fields stored)
CONTACT_FIELDS = {"id1": "i8", "id2": "i8", "delta_n": "f8", "fn": "f8", "ft": "f8",
                  "sliding": "?"}
INFO = tuple(n for n in SNAPSHOT_INFO if n not in ("count", "natoms"))
"""A snapshot's info: what :meth:`RunStore.add_snapshot` takes (``box`` optional)."""

Snapshot = tuple[dict[str, Any], dict[str, np.ndarray], "np.ndarray | None"]
"""A buffered snapshot: its info (step, time, phi, p, stage, branch, box), its contacts' arrays
(:data:`CONTACT_FIELDS`) and its positions ordered by id (or None)."""


class Ragged:
    """The snapshots of a file of this layout (``/snapshots``). ``count`` is appended last,
    so that rows of a write cut short lie beyond the offsets (a resume truncates them)."""

    def __init__(self, f: h5py.File) -> None:
        self.g = f["snapshots"]
        self.count = self.g["count"][:]
        self.info = {n: self.g[n][:len(self.count)] for n in SNAPSHOT_INFO if n != "count"}
        self.o = np.concatenate([[0], np.cumsum(self.count)])
        self.oa = np.concatenate([[0], np.cumsum(self.info["natoms"])])
        short = [f"/snapshots/{n}" for n, v in self.info.items() if len(v) < len(self.count)]
        short += [f"/snapshots/contacts/{n}" for n in CONTACT_FIELDS
                  if self.g["contacts"][n].shape[0] < self.o[-1]]
        short += ["/snapshots/atoms/x"] if self.g["atoms/x"].shape[0] < self.oa[-1] else []
        if short:
            raise KeyError(f"{', '.join(short)}: fewer rows than /snapshots/count says")

    def __len__(self) -> int:
        return len(self.count)

    def keys(self) -> list[tuple[int, int]]:
        """(branch, step) of each snapshot."""
        return list(zip(self.info["branch"].tolist(), self.info["step"].tolist()))

    def _info(self, k: int) -> dict[str, Any]:
        return {n: v[k] for n, v in self.info.items() if n != "natoms"}

    def read(self, k: int, fields: tuple[str, ...] | None) -> dict[str, Any]:
        want = (*CONTACT_FIELDS, "x") if fields is None else fields
        snap: dict[str, Any] = {n: self.g["contacts"][n][self.o[k]:self.o[k + 1]]
                                for n in want if n in CONTACT_FIELDS}
        if "x" in want and self.info["natoms"][k]:
            snap["x"] = self.g["atoms/x"][self.oa[k]:self.oa[k + 1]]
        return {**snap, **self._info(k)}

    def read_all(self, fields: tuple[str, ...] | None) -> list[dict[str, Any]]:
        """Every snapshot, each column read once."""
        want = (*CONTACT_FIELDS, "x") if fields is None else fields
        cols = {n: np.split(self.g["contacts"][n][:self.o[-1]], self.o[1:-1])
                for n in want if n in CONTACT_FIELDS}
        if "x" in want:
            cols["x"] = np.split(self.g["atoms/x"][:self.oa[-1]], self.oa[1:-1])
        return [{**{n: c[k] for n, c in cols.items()
                    if n != "x" or self.info["natoms"][k]}, **self._info(k)}
                for k in range(len(self))]

    def truncate(self, keep: int) -> None:
        for name in SNAPSHOT_INFO:
            self.g[name].resize(keep, axis=0)
        for name in CONTACT_FIELDS:
            self.g["contacts"][name].resize((self.o[keep],))
        self.g["atoms/x"].resize(self.oa[keep], axis=0)


class Groups:
    """The snapshots of a file of the earlier layout: a group ``/contacts/<k>`` each, its
    arrays as datasets and its info as attributes."""

    def __init__(self, f: h5py.File) -> None:
        self.g = f["contacts"]
        self.names = sorted(self.g)

    def __len__(self) -> int:
        return len(self.names)

    def keys(self) -> list[tuple[int, int]]:
        return [(int(self.g[k].attrs.get("branch", 0)), int(self.g[k].attrs["step"]))
                for k in self.names]

    def read(self, k: int, fields: tuple[str, ...] | None) -> dict[str, Any]:
        g = self.g[self.names[k]]
        snap = {n: g[n][:] for n in (fields if fields is not None else g) if n in g}
        snap.update({a: g.attrs[a] for a in g.attrs})
        return snap

    def buffered(self, k: int) -> Snapshot:
        """Snapshot ``k`` as :meth:`RunStore.add_snapshot` buffers it (for the upgrade)."""
        snap = self.read(k, None)
        info = {n: snap.get(n, 0 if n in ("stage", "branch") else np.nan) for n in INFO}
        info["box"] = snap.get("box", np.full(3, np.nan))
        return info, {n: snap[n] for n in CONTACT_FIELDS}, snap.get("x")

    def read_all(self, fields: tuple[str, ...] | None) -> list[dict[str, Any]]:
        return [self.read(k, fields) for k in range(len(self))]

    def truncate(self, keep: int) -> None:
        for k in self.names[keep:]:
            del self.g[k]


def snapshots_of(f: h5py.File) -> Ragged | Groups:
    """The snapshots of ``f``, whichever layout wrote it."""
    return Ragged(f) if "snapshots" in f else Groups(f)
