"""lmpflow's LAMMPS plugin (pair ``lmpflow/hooke`` and the fixes and compute around it), built on
first use.

pair granular evaluates every contact through a chain of sub-model objects; this plugin
evaluates the same model, with the same floating-point operations (but one square root less in
the spring's rotation), in a loop over the neighbour list that the compiler vectorises, and
keeps the tangential springs in its own per-contact history fix. Its sources, one file per
LAMMPS style (:data:`SOURCES`)::

    lmpflow_contact.h          the contact law and the pair's flat neighbour entries (shared)
    pair_lmpflow_hooke.h       pair_style lmpflow/hooke
    fix_lmpflow_history.h      fix lmpflow/history: the pair's tangential springs
    fix_lmpflow_nve_sphere.h   fix lmpflow/nve/sphere: velocity Verlet with background damping
    compute_lmpflow_network.h  compute lmpflow/network: a sample's contact statistics
    fix_lmpflow_sample.h       fix lmpflow/sample: lmpflow's samples inside a run
    fix_lmpflow_adapt.h        fix lmpflow/adapt: a (de)compression at a pressure-adapted rate
    lmpflow_plugin.cpp         the entry point that registers them (one translation unit)

It is compiled against the headers the ``lammps`` wheel ships and MPICH's ``mpi.h``, for the
CPU it runs on (``-march=native``; no fused multiply-add, so that the arithmetic stays pair
granular's), once per source, LAMMPS version, compiler and CPU, into a cache folder
(``$LMPFLOW_CACHE``, else ``~/.cache/lmpflow``); ``make install`` builds it. Decks load it
with ``plugin load PATH``: a run folder's deck its copy beside it
(:func:`lmpflow.deck.folder.install_plugin`).
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from functools import cache
from pathlib import Path

FOLDER = Path(__file__).parent
ENTRY = FOLDER / "lmpflow_plugin.cpp"
"""The plugin's one translation unit: the entry point, which includes every style's header."""
SOURCES = tuple(sorted(FOLDER.glob("*.h"))) + (ENTRY,)
"""Every source file of the plugin (the headers of the contact law and of each style, and the
entry point): the build's cache key hashes them all, so that editing any one rebuilds."""


class PluginError(RuntimeError):
    """The plugin cannot be built here (no C++ compiler, missing headers, compile error)."""


def _lammps_dir() -> Path:
    import importlib.util

    spec = importlib.util.find_spec("lammps")
    if spec is None or spec.origin is None:
        raise PluginError("the lammps wheel is not installed")
    return Path(spec.origin).parent


def _lammps_version() -> str:
    """LAMMPS' version string ("22 Jul 2025"), which the plugin loader compares with its own,
    from the wheel's version (2025.7.22.x)."""
    from importlib.metadata import version

    year, month, day = (int(x) for x in version("lammps").split(".")[:3])
    months = "Jan Feb Mar Apr May Jun Jul Aug Sep Oct Nov Dec".split()
    return f"{day} {months[month - 1]} {year}"


def _mpi_include() -> Path:
    """The folder of the ``mpi.h`` that the ``mpich`` wheel (the MPI of the lammps wheel)
    installed, wherever the environment put it."""
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        files = distribution("mpich").files or []
    except PackageNotFoundError:
        files = []
    for f in files:
        if f.name == "mpi.h":
            return Path(str(f.locate())).resolve().parent
    raise PluginError("no mpi.h from the mpich wheel (pip install 'lammps[mpi]')")


def _compiler() -> str:
    cxx = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
    if not cxx:
        raise PluginError("no C++ compiler (g++) found to build the lmpflow/hooke plugin; install "
                          "one or set integration.pair = 'granular'")
    return cxx


def _cache_dir() -> Path:
    return Path(os.environ.get("LMPFLOW_CACHE", Path.home() / ".cache" / "lmpflow"))


CODEGEN = ("-std=c++17", "-O3", "-fno-math-errno", "-fno-trapping-math", "-ffp-contract=off",
           *(("-march=native", "-mprefer-vector-width=512")
             if platform.machine().lower() in ("x86_64", "amd64") else ()))
"""How the plugin's code is generated. -fno-trapping-math lets the contact law's selects
compute both sides; -ffp-contract=off keeps a*b + c two roundings, as in the LAMMPS wheel (the
plugin's arithmetic is pair granular's). On x86-64, -march=native: AVX-512 gathers where the
CPU has them (512-bit vectors: 1.3x less pair time than 256-bit ones, measured here); other
machines get the compiler's portable baseline."""


def build_command(out: Path) -> list[str]:
    """The compiler call that builds the plugin into ``out``."""
    lmp_dir = _lammps_dir()
    mpi_inc = _mpi_include()
    return [_compiler(), *CODEGEN, "-fPIC", "-shared",
            "-DLAMMPS_SMALLBIG", f'-DLMPFLOW_LAMMPS_VERSION="{_lammps_version()}"',
            f"-I{lmp_dir / 'include' / 'lammps'}", f"-I{mpi_inc}", str(ENTRY), "-o", str(out)]


def expected_path() -> Path:
    """Where the plugin of this source, LAMMPS and compiler is (or will be) built: the cache
    folder is keyed by their hash. Nothing is compiled or written (PluginError if there is no
    compiler, headers or MPI)."""
    cmd = build_command(Path("OUT"))
    key = hashlib.sha256("\0".join([source_text(), *cmd[:-1], _compiler_version(cmd[0]),
                                    _native_target(cmd[0])]).encode()).hexdigest()[:16]
    return _cache_dir() / "plugin" / key / "lmpflow_hooke.so"


def source_text() -> str:
    """The names and texts of all :data:`SOURCES`, as the build's cache key reads them."""
    return "\0".join(f"{p.name}\0{p.read_text()}" for p in SOURCES)


@cache
def path() -> Path:
    """The built plugin (``.so``), compiling it first if this source was never built here.

    Raises
    ------
    PluginError
        When it cannot be compiled; the message carries the compiler's output.
    """
    target = expected_path()
    folder = target.parent
    if target.exists():
        return target
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / ".lock", "w") as lock:          # concurrent runs of a sweep build once
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not target.exists():
            with tempfile.TemporaryDirectory(dir=folder) as tmp:
                out = Path(tmp) / target.name
                res = subprocess.run(build_command(out), capture_output=True, text=True)
                if res.returncode != 0:
                    raise PluginError("building the lmpflow/hooke plugin failed:\n"
                                      + res.stderr[-4000:])
                os.replace(out, target)
    return target


def _native_target(cxx: str) -> str:
    """What ``-march=native`` means on this CPU (GCC's resolved target options; else the CPU's
    model and flags from /proc/cpuinfo): a cache shared by machines of different CPUs keeps
    one build per CPU."""
    try:
        res = subprocess.run([cxx, "-march=native", "-Q", "--help=target"], capture_output=True,
                             text=True)
    except OSError as err:
        raise PluginError(f"cannot run the C++ compiler {cxx}: {err}") from err
    if res.returncode == 0 and "march" in res.stdout:
        return res.stdout
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return platform.processor() or platform.machine()
    return "\n".join(sorted({ln for ln in lines if ln.startswith(("model name", "flags"))}))


def _compiler_version(cxx: str) -> str:
    try:
        return subprocess.run([cxx, "--version"], capture_output=True, text=True).stdout
    except OSError as err:
        raise PluginError(f"cannot run the C++ compiler {cxx}: {err}") from err


@cache
def resolve(choice: str) -> str | None:
    """The plugin path a deck loads for ``integration.pair = choice``, or None for pair granular.

    ``'lmpflow'`` requires the plugin (:class:`PluginError` if it cannot be built); ``'auto'``
    falls back to pair granular with a warning.
    """
    if choice == "granular":
        return None
    try:
        return str(path())
    except PluginError as err:
        if choice == "lmpflow":
            raise
        warnings.warn(f"{err}\nfalling back to pair granular (integration.pair = 'granular')",
                      stacklevel=2)
        return None
