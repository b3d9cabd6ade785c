"""What git tracks stays small and diffable: no binary archive, no file over 2 MB.

Every clone downloads every tracked file, so outputs that are large or binary (the rate
ladder's ``.npz`` series, HDF5 stores, LAMMPS restart files, tarballs) are not tracked: the
command that makes them writes them again, and a committed checksum manifest says what they
must be where a bench trusts them (``benchmarks/convergence/series/SHA256SUMS``). An
exception needs its reason in :data:`ALLOWED`. The sizes are those of the blobs in git's
index (what the next commit holds), not of the files on disk.
"""

from __future__ import annotations

import fnmatch
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAX_BYTES = 2_000_000
"""The largest tracked file, in bytes (2 MB)."""
ARCHIVES = ("*.npz", "*.h5", "*.hdf5", "*.tar*", "*.tgz", "*.zip", "*.restart")
"""File names (case-insensitive) of binary archives."""
ALLOWED = {
    "tests/data/unload_mu0.npz": "22 kB: a recorded mu = 0 unloading of the ladder (I_v <= 3e-4) "
    "that the quasi-static C_J estimator must fail on; a synthetic branch does not show the "
    "dynamic unloading's signature (test_jamming_estimators.py)",
    "tests/data/undershoot_split.npz": "56 kB: one event of the 1e-7 multi-rate window "
    "(mu = 1e-4) and the full window over the same strain, whose undershoot the detector's "
    "return rule must count in both; the noise crossing that splits it is the recorded "
    "one (test_analysis.py, benchmarks/multirate/undershoot_miss.md)",
    "tests/data/unload_mu0_slow.npz": "52 kB: the slow (I_v <= 3e-5) unloading of the same "
    "packing, every 4th sample, whose C_J near 6 the estimator must recover",
}
"""Tracked files exempt from the rules, each with its reason."""


def _git(*args: str, stdin: bytes | None = None) -> bytes:
    return subprocess.run(["git", "-C", str(ROOT), *args], input=stdin, capture_output=True,
                          check=True).stdout


def tracked() -> dict[str, int]:
    """Path -> size in bytes of every file in git's index (submodules left out)."""
    entries = []
    for rec in _git("ls-files", "-s", "-z").split(b"\0"):
        if not rec:
            continue
        meta, path = rec.split(b"\t", 1)
        mode, sha, _stage = meta.split()
        if mode != b"160000":
            entries.append((path.decode(), sha.decode()))
    sizes = _git("cat-file", "--batch-check=%(objectsize)",
                 stdin="".join(f"{sha}\n" for _, sha in entries).encode()).split()
    assert len(sizes) == len(entries)
    return {path: int(n) for (path, _), n in zip(entries, sizes)}


def offenders(files: dict[str, int], allowed: dict[str, str] = ALLOWED) -> list[str]:
    """Every file of ``files`` (path -> bytes) that is a binary archive or over MAX_BYTES and
    not in ``allowed``, saying which rule it breaks."""
    out = []
    for path, size in sorted(files.items()):
        if path in allowed:
            continue
        name = path.rsplit("/", 1)[-1].lower()
        if any(fnmatch.fnmatchcase(name, pattern) for pattern in ARCHIVES):
            out.append(f"{path}: a binary archive ({size} bytes): regenerate it, do not track it")
        elif size > MAX_BYTES:
            out.append(f"{path}: {size} bytes, over {MAX_BYTES}")
    return out


def _in_git() -> bool:
    try:
        return _git("rev-parse", "--show-toplevel").decode().strip() == str(ROOT)
    except (OSError, subprocess.CalledProcessError):
        return False


needs_git = pytest.mark.skipif(not _in_git(), reason="not a git checkout (an sdist or a wheel)")


@needs_git
def test_no_tracked_file_is_a_binary_archive_or_over_2_mb():
    files = tracked()
    assert len(files) > 100  # the listing worked: the package, its tests and docs
    assert offenders(files) == []


@needs_git
def test_every_exception_is_tracked_and_small():
    """The allow-list names files git holds (no stale entry), each under MAX_BYTES."""
    files = tracked()
    assert [path for path in ALLOWED if path not in files or files[path] > MAX_BYTES] == []


@needs_git
def test_the_ladder_archives_are_ignored_and_their_manifest_is_not():
    """A new .npz of the ladder cannot enter git by a plain ``git add``; its manifest can."""
    series = "benchmarks/convergence/series"
    ignored = subprocess.run(["git", "-C", str(ROOT), "check-ignore", "-q", "--no-index",
                              f"{series}/mu0_rate1e-07_seed9_n1000.npz"]).returncode
    assert ignored == 0
    assert subprocess.run(["git", "-C", str(ROOT), "check-ignore", "-q", "--no-index",
                           f"{series}/SHA256SUMS"]).returncode == 1
    assert f"{series}/SHA256SUMS" in tracked()


def test_the_check_finds_what_it_is_written_for():
    files = {"benchmarks/x/series/a.npz": 10, "store/runs.H5": 5, "b.hdf5": 5, "c.tar.gz": 5,
             "d.zip": 5, "runs/pz.restart": 5, "e.tgz": 5, "big.csv": MAX_BYTES + 1,
             "edge.csv": MAX_BYTES, "docs/fig.png": 100_000, "tests/data/ok.npz": 7}
    got = offenders(files, allowed={"tests/data/ok.npz": "a reason"})
    assert [line.split(":")[0] for line in got] == [
        "b.hdf5", "benchmarks/x/series/a.npz", "big.csv", "c.tar.gz", "d.zip", "e.tgz",
        "runs/pz.restart", "store/runs.H5"]
    assert "over 2000000" in got[2] and "binary archive" in got[0]
