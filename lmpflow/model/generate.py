"""The random initial gas: polydisperse radii, non-overlapping positions, small velocities.

Deterministic for a given seed (numpy ``default_rng``), independent of the number of MPI ranks.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from lmpflow.model.config import Generate, Particles


@dataclass(frozen=True)
class Gas:
    """Positions in [0, L)^3, radii, velocities; ids are 1..N."""

    box: float
    radius: np.ndarray
    x: np.ndarray
    v: np.ndarray

    @property
    def solid_volume(self) -> float:
        return float(solid_volume(self.radius))


def solid_volume(radius: np.ndarray) -> float:
    """:math:`V_s = \\sum_i \\tfrac{4}{3}\\pi r_i^3`."""
    return float(np.sum(4.0 / 3.0 * np.pi * radius**3))


@lru_cache(maxsize=16)
def radii(particles: Particles) -> np.ndarray:
    """Radii uniform in [r_min, r_max], rescaled so the sample mean is exactly <r>; drawn once
    per ``particles`` (a frozen model: the resolve step and the gas share them), read-only."""
    rng = np.random.default_rng([particles.seed, 0])
    r = rng.uniform(particles.r_min, particles.r_max, particles.n)
    r = r * (particles.mean_radius / r.mean()) if particles.n > 1 else r
    r.setflags(write=False)
    return r


def box_length(particles: Particles, phi: float) -> float:
    """Cube edge for volume fraction ``phi``: :math:`L = (V_s/\\phi)^{1/3}`."""
    return (solid_volume(radii(particles)) / phi) ** (1.0 / 3.0)


def gas(particles: Particles, stage: Generate, max_tries: int = 2000,
        tree_from: int = 1024) -> Gas:
    """Random sequential insertion, largest first: a trial position for sphere i is kept when
    :math:`|x_i - x_j|_{\\mathrm{min.\\,image}} \\ge r_i + r_j` for every placed j.

    Once ``tree_from`` spheres are placed, a periodic KD-tree (scipy's ``cKDTree``, imported
    only then: 0.3 s of a small scene's start-up) narrows the j checked to those within
    :math:`r_i + r_{max}`; the test itself is the same, so the gas does not depend on
    ``tree_from``. Velocities are Gaussian with rms speed ``stage.velocity`` and zero total
    momentum.
    """
    rng = np.random.default_rng([particles.seed, 1])
    r = radii(particles)
    L = box_length(particles, stage.phi)
    order = np.argsort(-r)
    x = np.empty((particles.n, 3))
    placed = np.empty(0, dtype=int)
    tree, built = None, 0
    reach = float(r.max())
    for count, i in enumerate(order):
        for _ in range(max_tries):
            trial = rng.uniform(0.0, L, 3)
            near = placed[built:] if tree is None else np.concatenate(
                [placed[tree.query_ball_point(trial, r[i] + reach)], placed[built:]]).astype(int)
            d = x[near] - trial
            d -= L * np.round(d / L)
            if np.all(np.einsum("ij,ij->i", d, d) >= (r[i] + r[near]) ** 2):
                break
        else:
            raise RuntimeError(f"could not place particle {count} of {particles.n} at "
                               f"phi={stage.phi}: lower stages.generate.phi")
        x[i] = trial
        placed = np.append(placed, i)
        if len(placed) >= max(2 * built, tree_from):
            from scipy.spatial import cKDTree

            tree, built = cKDTree(np.mod(x[placed], L), boxsize=L), len(placed)
    v = rng.normal(0.0, 1.0, (particles.n, 3))
    v -= v.mean(axis=0)
    rms = np.sqrt((v**2).sum(axis=1).mean())
    v *= stage.velocity / rms if rms > 0 else 0.0
    return Gas(box=L, radius=r, x=x, v=v)


def write_data(gas: Gas, density: float, path: Path) -> None:
    """LAMMPS data file for ``atom_style sphere`` (id type diameter density x y z), full precision."""
    n = len(gas.radius)
    L = f"{gas.box:.17g}"
    lines = ["lmpflow initial gas", "", f"{n} atoms", "1 atom types", "",
             f"0.0 {L} xlo xhi", f"0.0 {L} ylo yhi", f"0.0 {L} zlo zhi", "", "Atoms # sphere", ""]
    for i in range(n):
        x, y, z = gas.x[i]
        lines.append(f"{i + 1} 1 {2 * gas.radius[i]:.17g} {density:.17g} {x:.17g} {y:.17g} "
                     f"{z:.17g}")
    lines += ["", "Velocities", ""]
    for i in range(n):
        vx, vy, vz = gas.v[i]
        lines.append(f"{i + 1} {vx:.17g} {vy:.17g} {vz:.17g} 0.0 0.0 0.0")
    path.write_text("\n".join(lines) + "\n")
