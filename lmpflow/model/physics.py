"""Derived numbers of the contact model: masses, collision times, restitution, time-step bounds.

All in the chapter's dimensionless units (Table 12.1). Pure functions of floats, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

#: The chapter's time step (Table 12.1): t_c of the smallest pair / 61.6.
CHAPTER_DT = 0.0037

#: Effective inverse-mass factor of the tangential contact mode for two solid spheres:
#: 1/m_i + 1/m_j + R_i^2/I_i + R_j^2/I_j = 3.5/m_r, so omega_t/omega_n = sqrt(3.5 k_t/k_n).
TANGENTIAL_MODE_FACTOR = 3.5

#: The bounds below come from ``lmpflow bench stability`` (the stability map in BENCHMARKS.md,
#: a 200-sphere packing at phi = 0.66): undamped energy drift stays below 1% up to
#: dt/t_c,eff = 0.5 and diverges from 0.59 (k_t/k_n = 0.8) and 0.7 (frictionless), with
#: t_c,eff = t_c,min / max(1, sqrt(3.5 k_t/k_n)).
#: dt/t_c,eff at or above which velocity-Verlet is refused (15% below the first divergence).
DT_OVER_TC_UNSTABLE = 0.5
#: dt/t_c,eff above which a run is flagged inaccurate (6x the chapter's dt).
DT_OVER_TC_INACCURATE = 0.1
#: Explicit-damping limit gamma*dt/m: the map has background damping stable to 1.9 and
#: losing atoms at 2.1, contact damping non-monotonic from 1.9. Refused at or above 1.5.
DAMPING_DT_OVER_M_UNSTABLE = 1.5
#: gamma*dt/m above which the damping rate itself is off by more than ~5% (1 - x vs e^-x).
DAMPING_DT_OVER_M_INACCURATE = 0.1
#: Inertial number above which a compression is not quasi-static (the chapter's bound).
QUASI_STATIC_INERTIAL_NUMBER = 1e-3


def inertial_number(strain_rate: float, d: float, density: float, p: float, kn: float) -> float:
    """:math:`I_v = \\dot\\varepsilon_v d \\sqrt{\\rho/P}` with P = p k_n/d (p dimensionless)."""
    return strain_rate * d * math.sqrt(density * d / (p * kn))


def inertial_bound(p: float, max_inertial: float, slow_below_p: float | None = None,
                   slow_max_inertial: float | None = None) -> float:
    """The I_v bound of an adaptive rate at pressure ``p``: ``slow_max_inertial`` where
    p < ``slow_below_p`` (both given), else ``max_inertial``."""
    if slow_below_p is not None and p < slow_below_p:
        return float(slow_max_inertial or max_inertial)
    return float(max_inertial)


def adaptive_rate(max_inertial: float, d: float, density: float, p: float, kn: float,
                  rate_min: float, rate_max: float, steps_per_octave: int = 4) -> float:
    """The rate that keeps :math:`I_v \\le I_{max}` at pressure p, inverted from
    :func:`inertial_number`: :math:`\\dot\\varepsilon = I_{max} \\sqrt{P/\\rho}/d`, P = p k_n/d,
    rounded down to the grid :math:`r_{min} 2^{k/s}` (s = ``steps_per_octave``) and clipped to
    [rate_min, rate_max] (rate_min where p <= 0)."""
    if not p > 0:
        return rate_min
    target = max_inertial * math.sqrt(p * kn / (d * density)) / d
    if target <= rate_min:
        return rate_min
    k = math.floor(steps_per_octave * math.log2(target / rate_min) + 1e-9)
    return min(rate_min * 2.0 ** (k / steps_per_octave), rate_max)


def sphere_mass(radius: Any, density: float) -> Any:
    """Mass of a solid sphere, :math:`m = \\tfrac{4}{3}\\pi r^3 \\rho`."""
    return 4.0 / 3.0 * math.pi * radius**3 * density


def reduced_mass(m_i: float, m_j: float) -> float:
    """Reduced mass :math:`m_r = m_i m_j/(m_i + m_j)`."""
    return m_i * m_j / (m_i + m_j)


def collision_time(kn: float, gamma_n: float, m_r: float) -> float:
    """Duration of a linear spring-dashpot contact with constant damping.

    :math:`t_c = \\pi / \\sqrt{k_n/m_r - (\\gamma_n/2m_r)^2}`.

    Raises
    ------
    ValueError
        If the contact is overdamped (no oscillation, no finite t_c).
    """
    w2 = kn / m_r - (gamma_n / (2.0 * m_r)) ** 2
    if w2 <= 0.0:
        raise ValueError(f"contact is overdamped: k_n/m_r={kn / m_r:g} <= (gamma_n/2m_r)^2")
    return math.pi / math.sqrt(w2)


def restitution(kn: float, gamma_n: float, m_r: float) -> float:
    """Normal restitution coefficient :math:`e_n = \\exp(-\\gamma_n t_c/(2 m_r))`."""
    return math.exp(-gamma_n * collision_time(kn, gamma_n, m_r) / (2.0 * m_r))


def tangential_frequency_ratio(kt_over_kn: float) -> float:
    """Ratio of tangential-rotational to normal contact frequency, :math:`\\sqrt{3.5 k_t/k_n}`."""
    return math.sqrt(TANGENTIAL_MODE_FACTOR * kt_over_kn)


@dataclass(frozen=True)
class PairNumbers:
    """Collision numbers of one pair of radii."""

    radii: tuple[float, float]
    m_r: float
    t_c: float
    e_n: float
    t_c_over_dt: float


@dataclass(frozen=True)
class Derived:
    """Everything `lmpflow info` prints; see :func:`derive`."""

    r_min: float
    r_max: float
    m_min: float
    m_mean_radius: float
    m_max: float
    smallest_pair: PairNumbers
    mean_pair: PairNumbers
    dt: float
    dt_over_tc: float
    """dt over the shortest effective period, t_c,min / max(1, omega_t/omega_n)."""
    tangential_ratio: float
    damping_dt_over_m: float
    """Largest gamma*dt/m over the contact and background damping terms."""


def pair_numbers(r_i: float, r_j: float, density: float, kn: float, gamma_n: float,
                 dt: float) -> PairNumbers:
    """Collision time, restitution and steps per collision for radii ``r_i``, ``r_j``."""
    m_r = reduced_mass(sphere_mass(r_i, density), sphere_mass(r_j, density))
    t_c = collision_time(kn, gamma_n, m_r)
    return PairNumbers((r_i, r_j), m_r, t_c, restitution(kn, gamma_n, m_r), t_c / dt)


def derive(*, kn: float, kt_over_kn: float, gamma_n: float, gamma_t: float, gamma_b: float,
           gamma_br: float, density: float, r_min: float, r_max: float, mean_radius: float,
           dt: float) -> Derived:
    """Derived numbers for a material, a radius range and a time step.

    The effective shortest period uses the faster of the normal and the tangential-rotational
    mode: :math:`dt/t_{c,\\min} \\cdot \\max(1, \\sqrt{3.5 k_t/k_n})`.
    """
    small = pair_numbers(r_min, r_min, density, kn, gamma_n, dt)
    mean = pair_numbers(mean_radius, mean_radius, density, kn, gamma_n, dt)
    ratio = tangential_frequency_ratio(kt_over_kn)
    m_min = sphere_mass(r_min, density)
    # gamma_br acts on omega with I = 0.4 m r^2 and torque gamma_br r^2 omega: rate 2.5 gamma_br/m.
    damp = max(gamma_n / small.m_r, gamma_t * TANGENTIAL_MODE_FACTOR / small.m_r,
               gamma_b / m_min, 2.5 * gamma_br / m_min) * dt
    return Derived(
        r_min=r_min, r_max=r_max, m_min=m_min,
        m_mean_radius=sphere_mass(mean_radius, density), m_max=sphere_mass(r_max, density),
        smallest_pair=small, mean_pair=mean, dt=dt,
        dt_over_tc=dt / small.t_c * max(1.0, ratio), tangential_ratio=ratio,
        damping_dt_over_m=damp,
    )


CONTACT_KEYS = ("material.kn, material.gamma_n, material.density, particles.mean_radius, "
                "particles.width")
"""The config keys the collision time of the smallest pair is made of (for messages)."""
DAMPING_KEYS = ("material.gamma_n, material.gammat_over_gamman, material.gammab_over_gamman, "
                "material.gammabr_over_gamman, material.density, particles.mean_radius, "
                "particles.width, integration.dt")


def timestep_problems(d: Derived) -> tuple[list[str], list[str]]:
    """Split time-step problems into (errors, warnings), each message with its numbers."""
    errors: list[str] = []
    warnings: list[str] = []
    if d.dt_over_tc >= DT_OVER_TC_UNSTABLE:
        errors.append(
            f"integration.dt = {d.dt:g} is {d.dt_over_tc:.3g} of the shortest contact period "
            f"(t_c,min = {d.smallest_pair.t_c:.4g} from {CONTACT_KEYS}; tangential/normal "
            f"frequency {d.tangential_ratio:.3g} from material.kt_over_kn); allowed range: "
            f"dt/t_c < {DT_OVER_TC_UNSTABLE:g}, "
            f"i.e. dt < {DT_OVER_TC_UNSTABLE * d.dt / d.dt_over_tc:.4g}")
    elif d.dt_over_tc > DT_OVER_TC_INACCURATE:
        warnings.append(
            f"integration.dt = {d.dt:g} gives dt/t_c = {d.dt_over_tc:.3g} > "
            f"{DT_OVER_TC_INACCURATE:.3g}: stable but coarse (chapter: 1/61.6)")
    if d.damping_dt_over_m >= DAMPING_DT_OVER_M_UNSTABLE:
        errors.append(
            f"damping gamma*dt/m = {d.damping_dt_over_m:.3g} for the smallest particle (from "
            f"{DAMPING_KEYS}); allowed "
            f"range: < {DAMPING_DT_OVER_M_UNSTABLE:g} (explicit damping limit)")
    elif d.damping_dt_over_m > DAMPING_DT_OVER_M_INACCURATE:
        warnings.append(f"damping gamma*dt/m = {d.damping_dt_over_m:.3g} > "
                        f"{DAMPING_DT_OVER_M_INACCURATE:g}: stable but the damping rate is off "
                        "by more than ~5%")
    return errors, warnings
