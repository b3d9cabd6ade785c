"""A run's HDF5 file in the earlier layout, written with plain h5py as lmpflow wrote it: a
``/contacts/<k>`` group per snapshot, its arrays as gzip'd, checksummed datasets and its info
(step, time, phi, p, stage, branch, box) as attributes."""

from __future__ import annotations

from pathlib import Path

import h5py

from lmpflow.io import store


def downgrade(src: Path, dst: Path) -> None:
    """Write ``dst``, the earlier layout of the current-layout file ``src`` (same attributes,
    series, checkpoints, radii and snapshots)."""
    snaps = store.read_snapshots(src)
    with h5py.File(src, "r") as f, h5py.File(dst, "w") as g:
        for k, v in f.attrs.items():
            g.attrs[k] = v
        for name in ("series", "checkpoints", "particles"):
            if name in f:
                f.copy(f[name], g, name)
        c = g.create_group("contacts")
        for k, snap in enumerate(snaps):
            h = c.create_group(f"{k:06d}")
            for name in ("step", "time", "phi", "p", "stage", "branch", "box"):
                h.attrs[name] = snap[name]
            for name in ("id1", "id2", "delta_n", "fn", "ft", "sliding", "x"):
                if name in snap:
                    h.create_dataset(name, data=snap[name], compression="gzip",
                                     compression_opts=1, fletcher32=True)
