"""The LAMMPS session: loading the wheel's library, MPI rank facts, one ``lammps`` object.

The ``lammps[mpi]`` wheel links ``liblammps.so`` against ``libmpi.so.12``, which the ``mpich``
wheel installs in the environment's ``lib/`` (not on the loader path). Preloading it with
``RTLD_GLOBAL`` before ``import lammps`` removes the need for ``LD_LIBRARY_PATH``.
"""

from __future__ import annotations

import ctypes
import os
import sys
from functools import cache
from pathlib import Path
from typing import Any


@cache
def _preload_mpi() -> None:
    for prefix in dict.fromkeys([sys.prefix, sys.base_prefix, os.environ.get("VIRTUAL_ENV", "")]):
        lib = Path(prefix) / "lib" / "libmpi.so.12"
        if prefix and lib.exists():
            ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
            return


def lammps_module():
    """The ``lammps`` Python module, imported lazily after preloading MPI."""
    _preload_mpi()
    import lammps

    return lammps


def world_size() -> int:
    """MPI ranks this process runs among (from the launcher's environment: MPICH's PMI_SIZE,
    Open MPI's OMPI_COMM_WORLD_SIZE; 1 without a launcher)."""
    return int(os.environ.get("PMI_SIZE", os.environ.get("OMPI_COMM_WORLD_SIZE", "1")))


def comm():
    """``MPI.COMM_WORLD`` when running under several ranks, else ``None`` (no mpi4py needed)."""
    if world_size() <= 1:
        return None
    _preload_mpi()
    from mpi4py import MPI

    return MPI.COMM_WORLD


def rank() -> int:
    c = comm()
    return 0 if c is None else c.Get_rank()


def mpiexec(ranks: int) -> list[str]:
    """The venv's ``mpiexec -n ranks`` (MPICH of the wheel), to prefix a command with."""
    return [str(Path(sys.executable).parent / "mpiexec"), "-n", str(ranks)]


def open_lammps(log: str | Path | None = None) -> Any:
    """A ``lammps`` instance writing no screen output, logging to ``log`` (or nowhere)."""
    mod = lammps_module()
    args = ["-screen", "none", "-log", str(log) if log else "none", "-nocite"]
    return mod.lammps(cmdargs=args)


def version_info(lmp: Any) -> dict[str, Any]:
    """LAMMPS version, packages and MPI size, for provenance."""
    return {"lammps_version": int(lmp.version()),
            "lammps_packages": list(lmp.installed_packages),
            "mpi_ranks": int(lmp.extract_setting("world_size"))}
