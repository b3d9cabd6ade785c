"""A rung's series: what its estimators read, from its run folders or from its archive.

:class:`RungSeries` holds a rung's loading branch, its unloading, its stages and its cost;
:func:`read_rung` reads them from a finished rung's run folders, and :func:`write_archive` /
:func:`read_archive` keep the same series, at full precision, in one ``.npz`` archive per row
(``benchmarks/convergence/series``) so that the estimators can be rerun when the run folders
are gone.

The archives are not tracked by git: ``lmpflow bench convergence`` (without ``--from-csv``)
writes them from the run folders. The checksum manifest beside them (:data:`MANIFEST`, in
``sha256sum`` format), which is committed, holds each archive's SHA-256: an archive written is
entered in it, and an archive present is checked against it before it is read
(:func:`verify_archive`); a mismatch, or an archive it does not list, is a
:class:`~lmpflow.errors.DamagedFileError` naming the file. ``np.savez_compressed`` writes the
same bytes for the same arrays (its zip entries carry a fixed time), so an archive regenerated
from the same run keeps its recorded checksum.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.bench.ladder_protocol import Rung, setting
from lmpflow.errors import DamagedFileError
from lmpflow.io.folder import RunFolder
from lmpflow.io.store import read_series
from lmpflow.studies import sweep

SERIES = ("phi", "p", "ek_ep", "z", "z_star", "z_star_2", "z_star_4", "z_star_4_once",
          "strain_rate", "stage")
"""Columns of a rung's series that the estimators read (and the archive keeps)."""


@dataclass
class RungSeries:
    """What a rung's estimators read: its loading branch, its unloading (or None), the
    stage types and names of its scene, and its cost."""
    load: pd.DataFrame
    unload: pd.DataFrame | None
    types: list[str]
    names: list[str]
    cpu_seconds: float
    steps: int
    unload_cpu_seconds: float | None = None
    unload_steps: int | None = None


def read_rung(folder: Path, unload: Path | None) -> RungSeries:
    """A finished rung's series from its run folder (and its unloading's, if it ran)."""
    cfg = RunFolder(folder).read_scene()
    df = read_series(folder)
    df = df[df["branch"] == df["branch"].max()].assign(branch=0)
    state = RunFolder(folder).read_state() or {}
    out = RungSeries(df, None, [s["type"] for s in cfg["stages"]],
                     [s["name"] for s in cfg["stages"]], _cost(state),
                     int(state.get("steps_run", 0)))
    if unload is not None and sweep.run_status(unload) == "done":
        u = read_series(unload)
        ust = RunFolder(unload).read_state() or {}
        out.unload = u[u["strain_rate"] < 0]
        out.unload_cpu_seconds = _cost(ust)
        out.unload_steps = int(ust.get("steps_run", 0))
    return out


def _cost(state: dict[str, Any]) -> float:
    """A finished run's CPU seconds (its wall seconds where the run predates CPU timing)."""
    return float(state.get("cpu_seconds", state.get("wall_seconds", 0.0)))


def archive_path(archive: Path, rung: Rung, imax: float | None = None) -> Path:
    """``mu<mu>_rate<rate>_seed<s>_n<N>[_dt<f>_I<imax>].npz`` (the tail for front rows: a
    rung unloaded at ``imax`` under a setting other than the ladder's)."""
    tail = ""
    if setting(rung, imax) != "ladder":
        tail = (f"_dt{rung.dt_factor:g}" if rung.dt_factor != 1.0 else "") + f"_I{imax:g}"
    return archive / f"mu{rung.mu:g}_rate{rung.rate:g}_seed{rung.seed}_n{rung.n}{tail}.npz"


def write_archive(path: Path, rs: RungSeries) -> Path:
    """The series a rung's row is computed from, compressed, at full precision (float32
    would tie samples that differ and reorder the fits' thinning): the estimators can be
    rerun on it when the run folders are gone (about 0.4 MB a row). Entered in the folder's
    manifest (:func:`record_archive`)."""
    arrays: dict[str, Any] = {"types": np.array(rs.types), "names": np.array(rs.names),
                              "cost": np.array([rs.cpu_seconds, rs.steps,
                                                np.nan if rs.unload_cpu_seconds is None
                                                else rs.unload_cpu_seconds,
                                                np.nan if rs.unload_steps is None
                                                else rs.unload_steps])}
    for part, df in (("load", rs.load), ("unload", rs.unload)):
        if df is None:
            continue
        for c in SERIES:
            if c in df:
                dtype = np.int16 if c == "stage" else np.float64  # float32 ties reorder fits
                arrays[f"{part}/{c}"] = df[c].to_numpy().astype(dtype)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(path)
    record_archive(path)
    return path


def read_archive(path: Path) -> RungSeries:
    """The series archived at ``path`` (:func:`write_archive`), once its checksum is verified
    against the folder's manifest (:func:`verify_archive`)."""
    with np.load(verify_archive(path)) as z:
        parts = {part: pd.DataFrame({c: z[f"{part}/{c}"].astype(float if c != "stage" else int)
                                     for c in SERIES if f"{part}/{c}" in z})
                 for part in ("load", "unload")}
        cost = z["cost"]
        types, names = [str(t) for t in z["types"]], [str(n) for n in z["names"]]
    un = parts["unload"] if len(parts["unload"].columns) else None
    return RungSeries(parts["load"].assign(branch=0), un, types, names, float(cost[0]),
                      int(cost[1]), None if np.isnan(cost[2]) else float(cost[2]),
                      None if np.isnan(cost[3]) else int(cost[3]))


MANIFEST = "SHA256SUMS"
"""The archives' checksum manifest, in their folder: one ``<sha256>  <file name>`` line per
archive, sorted by name (``sha256sum -c SHA256SUMS`` checks it there)."""

_HEX = frozenset("0123456789abcdef")


def sha256(path: Path) -> str:
    """The SHA-256 of the file at ``path``, as 64 hexadecimal digits."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_manifest(archive: Path) -> dict[str, str]:
    """File name -> SHA-256 of the manifest in folder ``archive`` ({} if it has none); a line
    that is not ``<sha256>  <name>`` is a DamagedFileError naming the manifest and line."""
    path = archive / MANIFEST
    if not path.exists():
        return {}
    out = {}
    for i, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        digest, sep, name = line.partition("  ")
        if not sep or not name or len(digest) != 64 or not set(digest) <= _HEX:
            raise DamagedFileError(f"{path}:{i}: {line!r} is not '<sha256>  <file name>' "
                                   "(64 lowercase hexadecimal digits, two spaces, the name)")
        out[name] = digest
    return out


def write_manifest(archive: Path, sums: dict[str, str]) -> Path:
    """The manifest of folder ``archive`` holding ``sums`` (name -> SHA-256), sorted by name,
    replaced atomically."""
    path = archive / MANIFEST
    tmp = path.with_name(f".{MANIFEST}.tmp")
    tmp.write_text("".join(f"{sums[name]}  {name}\n" for name in sorted(sums)))
    tmp.replace(path)
    return path


def record_archive(path: Path) -> str:
    """Enter the archive at ``path`` in its folder's manifest (replacing its old line); its
    SHA-256."""
    sums = read_manifest(path.parent)
    sums[path.name] = digest = sha256(path)
    write_manifest(path.parent, sums)
    return digest


def verify_archive(path: Path) -> Path:
    """``path``, if the archive there has the SHA-256 its folder's manifest records; a
    DamagedFileError naming the file if it has another, or if the manifest does not list it."""
    manifest = path.parent / MANIFEST
    want = read_manifest(path.parent).get(path.name)
    fix = ("remove it and regenerate it from its run folders with `lmpflow bench convergence` "
           "(without --from-csv; `make convergence`)")
    if want is None:
        raise DamagedFileError(f"{path}: archive not listed in {manifest}, so it cannot be "
                               f"verified: {fix}")
    got = sha256(path)
    if got != want:
        raise DamagedFileError(f"{path}: SHA-256 {got} differs from {want} recorded in "
                               f"{manifest}: the archive is damaged or not the recorded one; "
                               f"{fix}")
    return path


def verify_archives(archive: Path) -> list[Path]:
    """Every archive present in folder ``archive``, verified (:func:`verify_archive`). An
    archive the manifest lists but the folder lacks is no error: the bench writes it again
    from its run folders where they exist, and its row stays as recorded otherwise."""
    return [verify_archive(p) for p in sorted(archive.glob("*.npz"))
            if not p.name.endswith(".tmp.npz")]
