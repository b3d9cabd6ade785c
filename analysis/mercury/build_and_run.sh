#!/usr/bin/env bash
# Build MercuryDPM's Kernel in a scratch folder (never inside lmpflow) and compile lmpflow's
# drivers against it (two_particle_driver.cpp, packing_driver.cpp); with --run, run
# analysis/mercury/two_particle.py after (the packing comparison: analysis/mercury/packing.py).
#
#   analysis/mercury/build_and_run.sh SCRATCH [--source DIR] [--run] [-j N]
#
# SCRATCH/src    MercuryDPM's source: taken from --source DIR if given, else exported from
#                a git directory (MERCURY_GIT, default the mirror of github:kuwt/MercuryDPM_fork
#                at /work/.mirror/kuwt+MercuryDPM_fork/repo; MERCURY_COMMIT, default HEAD).
#                Only CMakeLists.txt, CMakeModules, Configuration, Kernel and Tools are exported
#                (the snapshot's large documentation files may be absent).
# SCRATCH/build  CMake build with MercuryDPM_KERNEL_ONLY=ON, Release: target MercuryBase only.
# SCRATCH/bin    two_particle_driver, packing_driver
#
# Needs cmake, g++ and gfortran (the Kernel's bundled BLAS/LAPACK is Fortran).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
scratch=""
source_dir=""
run=0
jobs=1
while [ $# -gt 0 ]; do
  case "$1" in
    --source) source_dir="$2"; shift 2 ;;
    --run) run=1; shift ;;
    -j) jobs="$2"; shift 2 ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    *) scratch="$1"; shift ;;
  esac
done
if [ -z "$scratch" ]; then
  echo "usage: $0 SCRATCH [--source DIR] [--run] [-j N]" >&2
  exit 2
fi
mkdir -p "$scratch"
scratch="$(cd "$scratch" && pwd)"
case "$scratch/" in
  "$repo"/*) echo "refusing to build MercuryDPM inside the repository ($repo)" >&2; exit 2 ;;
esac
for tool in cmake g++ gfortran; do
  command -v "$tool" >/dev/null || { echo "$tool not found (apt-get install $tool)" >&2; exit 2; }
done

src="$scratch/src"
if [ -n "$source_dir" ]; then
  src="$(cd "$source_dir" && pwd)"
elif [ ! -f "$src/Kernel/DPMBase.cc" ]; then
  git_dir="${MERCURY_GIT:-/work/.mirror/kuwt+MercuryDPM_fork/repo}"
  commit="${MERCURY_COMMIT:-HEAD}"
  mkdir -p "$src"
  git --git-dir="$git_dir" archive "$commit" CMakeLists.txt CMakeModules Configuration Kernel Tools \
    | tar -x -C "$src"
  git --git-dir="$git_dir" rev-parse "$commit" > "$src/MERCURY_COMMIT"
fi

build="$scratch/build"
mkdir -p "$build" "$scratch/bin"
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S "$src" -B "$build" -DMercuryDPM_KERNEL_ONLY=ON -DMercuryDPM_BUILD_USER_DIR=OFF \
    -DCMAKE_BUILD_TYPE=Release > "$build/cmake.log"
fi
make -C "$build" -j"$jobs" MercuryBase > "$build/make.log"

for driver in two_particle_driver packing_driver; do
  g++ -std=c++17 -O2 -DUNIX \
    -I"$src/Kernel" -I"$build/Kernel" \
    "$here/$driver.cpp" \
    "$build/Kernel/libMercuryBase.a" "$build/Kernel/Math/libLinearAlgebra.a" \
    -lgfortran -ldl -o "$scratch/bin/$driver"
  echo "$scratch/bin/$driver"
done

if [ "$run" = 1 ]; then
  cd "$repo"
  .venv/bin/python analysis/mercury/two_particle.py --driver "$scratch/bin/two_particle_driver"
fi
