"""The committed two-particle cross-engine table (benchmarks/mercury/two_particle.csv) against
the analytic linear spring-dashpot answers, so that a wrong CSV fails. Needs no MercuryDPM;
the tests marked ``mercury`` re-run the driver (analysis/mercury/build_and_run.sh) and are
skipped where it is not built (MERCURY_DRIVER, default /work/scratch/mercury/bin/...)."""

from __future__ import annotations

import csv
import math
import os
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CSV = ROOT / "benchmarks" / "mercury" / "two_particle.csv"
DRIVER = Path(os.environ.get("MERCURY_DRIVER", "/work/scratch/mercury/bin/two_particle_driver"))

# Table 12.1, written out here independently of lmpflow's code
KN, KT, GN, GT, GB, GBR, RHO, DT = 1e5, 2e4, 1000.0, 200.0, 100.0, 20.0, 2000.0, 0.0037


def rows():
    with open(CSV, newline="") as fh:
        return list(csv.DictReader(fh))


def pick(law_prefix, quantity, case_contains=""):
    out = [r for r in rows() if r["law"].startswith(law_prefix) and r["quantity"] == quantity
           and case_contains in r["case"]]
    assert out, (law_prefix, quantity, case_contains)
    return out


def num(r, key):
    return float(r[key])


def mass(r):
    return 4.0 / 3.0 * math.pi * r**3 * RHO


def m_r(r1, r2):
    return mass(r1) * mass(r2) / (mass(r1) + mass(r2))


def radii(case):
    m = re.search(r"r = ([0-9.]+)-([0-9.]+)", case)
    return float(m.group(1)), float(m.group(2))


def case_dt(case):
    return float(re.search(r"dt = ([0-9.e-]+)", case).group(1))


def test_table_has_every_law():
    laws = {r["law"][:2] for r in rows()}
    assert laws == {"a:", "b:", "c:", "d:", "e:"}
    for r in rows():
        assert r["lmpflow"] != "" and r["mercurydpm"] != ""


@pytest.mark.parametrize("quantity", ["restitution e", "contact duration", "max overlap"])
def test_collision_against_the_damped_oscillator(quantity):
    """e = exp(-pi gamma / sqrt(4 m_r k - gamma^2)), t_c = pi / sqrt(k/m_r - (gamma/2m_r)^2)
    and the overlap's maximum, with the effective mass; velocity Verlet errs by O(dt/t_c)."""
    found = 0
    for r in pick("a: normal head-on", quantity):
        r1, r2 = radii(r["case"])
        m = m_r(r1, r2)
        dt = case_dt(r["case"])
        wd = math.sqrt(KN / m - (GN / (2 * m)) ** 2)
        if quantity == "restitution e":
            want = math.exp(-math.pi * GN / math.sqrt(4 * m * KN - GN**2))
        elif quantity == "contact duration":
            want = math.pi / wd
        else:
            z = GN / (2 * m)
            tm = math.atan2(wd, z) / wd
            want = 0.05 / wd * math.exp(-z * tm) * math.sin(wd * tm)
        t_c = math.pi / wd
        tol = 0.6 * dt / t_c if quantity == "restitution e" else 0.15 * dt / t_c
        assert num(r, "mercurydpm") == pytest.approx(want, rel=tol), r["case"]
        assert num(r, "analytic") == pytest.approx(want, rel=1e-9)
        found += 1
    assert found == 8


def test_normal_law_and_tensile_end():
    k = pick("a: normal force law", "k_n (least squares of F_n on delta, d delta/dt)")[0]
    g = pick("a: normal force law", "gamma_n (same fit)")[0]
    assert num(k, "mercurydpm") == pytest.approx(KN, rel=1e-9)
    assert num(g, "mercurydpm") == pytest.approx(GN, rel=1e-9)
    end = pick("a: normal force law", "F_n at the last touching step (receding)")[0]
    assert num(end, "mercurydpm") < 0   # the dashpot pulls: no clamp at F_n = 0
    assert num(end, "mercurydpm") == pytest.approx(num(end, "analytic"), rel=1e-6)


def test_sliding_contact_reset_spring_and_cap():
    law = "b: sliding contact"
    c = pick(law, "first sliding step")[0]["case"]
    r1, r2 = radii(c)
    delta, vt, mu = 0.01, 0.01, 0.1
    assert f"delta = {delta:g}, v_t = {vt:g}, mu = {mu:g}" in c
    cap = mu * KN * delta
    assert num(pick(law, "k_t from the sticking slope dF_t/dt / v_t")[0],
               "mercurydpm") == pytest.approx(KT, rel=1e-5)   # the normal turns as it slides
    assert num(pick(law, "gamma_t from the sticking intercept / v_t")[0],
               "mercurydpm") == pytest.approx(GT, rel=1e-4)
    # the normal turns slightly as sphere 2 slides (|F_n| drops by < 0.5 %): +- 1 step
    first = num(pick(law, "first sliding step")[0], "mercurydpm")
    assert abs(first - math.ceil((cap - GT * vt) / (KT * vt * DT))) <= 1
    assert num(pick(law, "|F_t| / F_n while sliding")[0], "mercurydpm") == pytest.approx(
        mu, rel=1e-9)
    reset = "k_t |xi| / (mu F_n - gamma_t v_t) while sliding (1: spring reset)"
    assert num(pick(law, reset)[0], "mercurydpm") == pytest.approx(1.0, rel=1e-6)
    back = num(pick(law, "steps from reversal to sliding the other way")[0], "mercurydpm")
    assert abs(back - 2 * (cap - GT * vt) / (KT * vt * DT)) <= 2
    after = num(pick(law, "F_t after the reversal / mu F_n")[0], "mercurydpm")
    assert after == pytest.approx((cap - 2 * GT * vt - KT * vt * DT) / cap, rel=1e-3)
    # the cap is mu |k_n delta + gamma_n v_n|, not mu k_n delta
    total = pick(law, "|F_t| / (mu F_n,total) while sliding")[0]
    elastic = pick(law, "|F_t| / (mu k_n delta) while sliding")[0]
    assert num(total, "mercurydpm") == pytest.approx(1.0, rel=1e-9)
    assert num(elastic, "mercurydpm") > 1.005
    for r in (total, elastic):
        assert num(r, "lmpflow") == pytest.approx(num(r, "mercurydpm"), rel=1e-9)


def test_spring_rotation_and_rolling():
    """MercuryDPM: a rigid quarter turn keeps k_t |xi|, a rolling sphere does not slip.
    lmpflow (LAMMPS): the full-radius lever slips by W delta (rigid) or w delta / 2 (rolling)."""
    law = "c: spring turned"
    r = pick(law, "|F_t| after the turn / k_t xi_0")[0]
    delta, vt, n1, theta = 0.01, 0.01, 50, math.pi / 2
    xi0 = vt * n1 * DT
    assert num(r, "mercurydpm") == pytest.approx(1.0, abs=1e-3)
    assert num(r, "lmpflow") == pytest.approx(abs(1 - delta * theta / xi0), rel=2e-3)
    cos = pick(law, "cos(F_t, the loaded direction turned with the pair)")[0]
    assert num(cos, "mercurydpm") == pytest.approx(1.0, abs=1e-5)
    roll = pick("c: rolling", "|F_t| after the roll")[0]
    r1, r2 = radii(roll["case"])
    W = 0.1
    steps = round(theta / (W * DT))
    spin = W * (r1 + r2 - delta) / (r2 - delta / 2)
    slip = spin * delta / 2
    assert num(roll, "mercurydpm") < 1e-6
    assert num(roll, "lmpflow") == pytest.approx(KT * slip * steps * DT + GT * slip, rel=2e-3)


@pytest.mark.parametrize("radius", [0.5, 1.5])
def test_background_damping(radius):
    law = "d: background damping"
    case = f"single sphere r = {radius:g}"
    m = mass(radius)
    inertia = 0.4 * m * radius**2
    v = pick(law, "velocity decay rate -ln(v/v0)/t", case)[0]
    w = pick(law, "spin decay rate -ln(w/w0)/t (torque -gamma_br r^2 w)", case)[0]
    # velocity Verlet with velocity-dependent forces: O(rate dt) relative error
    assert num(v, "mercurydpm") == pytest.approx(GB / m, rel=2 * GB / m * DT)
    assert num(w, "mercurydpm") == pytest.approx(GBR * radius**2 / inertia,
                                                 rel=2 * GBR * radius**2 / inertia * DT + 1e-9)
    bare = pick(law, "w/w0 at t with MercuryDPM's Kernel alone (no torque damping)", case)[0]
    assert num(bare, "mercurydpm") == 1.0
    sq = pick(law, "w/w0 at t with the torque -gamma_br r^2 |w| w (eq. 12.5's w^2)", case)[0]
    t = 2000 * DT
    a = GBR * radius**2 / inertia
    assert num(sq, "mercurydpm") == pytest.approx(1 / (1 + a * 0.3 * t), rel=1e-3)


def test_periodic_bookkeeping_after_the_step():
    law = "e: energy and stress"
    for q in ("interactions after the step",
              "E_el / (1/2 k_n delta^2) after the step (the .ene file's time)",
              "static pressure / (F_n d / 3V) after the step",
              "E_k / (1/2 m v^2), ParticleHandler::getKineticEnergy"):
        for r in pick(law, q):
            assert num(r, "mercurydpm") == pytest.approx(1.0, rel=1e-6), (q, r["case"])
            assert num(r, "lmpflow") == pytest.approx(1.0, rel=1e-6), (q, r["case"])


@pytest.mark.mercury
@pytest.mark.skipif(not DRIVER.exists(), reason=f"no MercuryDPM driver at {DRIVER}")
def test_driver_reproduces_the_committed_restitution():
    """Re-run the driver (needs the MercuryDPM build) and compare with the committed value."""
    out = subprocess.run([str(DRIVER), "collision", "r1=0.5", "r2=1.0", "v0=0.05",
                          f"dt={DT / 4!r}", "steps=500", "mu=0.0"], check=True,
                         capture_output=True, text=True).stdout
    lines = [ln for ln in out.splitlines() if ln.startswith("step,") or ln[:1].isdigit()]
    head = lines[0].split(",")
    last = dict(zip(head, map(float, lines[-1].split(","))))
    e = -(last["vx1"] - last["vx2"]) / 0.05
    want = [r for r in pick("a: normal head-on", "restitution e", "r = 0.5-1,")
            if case_dt(r["case"]) < DT][0]
    assert e == pytest.approx(num(want, "mercurydpm"), rel=1e-12)
