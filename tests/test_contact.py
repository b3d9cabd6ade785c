"""Contact and damping laws through the real LAMMPS, against analytic answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import ENGINES, atom, spheres

from lmpflow.model import physics
from lmpflow.simulate.observe import local_contacts

# every law is checked through both engines: the lmpflow/hooke plugin and pair granular
pytestmark = pytest.mark.parametrize("engine", ENGINES)


@pytest.mark.parametrize("delta", [1e-4, 1e-3, 2e-2])
@pytest.mark.parametrize("vn", [0.0, 0.05, -0.3])
def test_normal_force_is_spring_plus_constant_dashpot(delta, vn, engine):
    """F_n = k_n delta + gamma_n d(delta)/dt for unequal radii (0.5 and 1.3)."""
    r1, r2 = 0.5, 1.3
    gap = r1 + r2 - delta
    # particle 2 moves toward particle 1 at speed vn: d(delta)/dt = vn
    lmp, mat = spheres([r1, r2], [[0, 0, 0], [gap, 0, 0]], [[0, 0, 0], [-vn, 0, 0]],
                       gammabr_over_gamman=0.0, gammab_over_gamman=0.0, pair=engine)
    lmp.command("run 0 post no")
    f1 = atom(lmp, "f", 1)
    expected = mat.kn * delta + mat.gamma_n * vn
    assert f1[0] == pytest.approx(-expected, rel=1e-9, abs=1e-9)
    assert np.allclose(f1[1:], 0.0, atol=1e-9)
    c = local_contacts(lmp, mat)
    assert c.n == 1 and c.delta[0] == pytest.approx(delta, rel=1e-9)
    lmp.close()


@pytest.mark.parametrize("r1,r2", [(0.5, 1.0), (0.5, 1.5), (1.0, 1.0)])
def test_head_on_restitution(r1, r2, engine):
    """Rebound/approach speed ratio equals e_n = exp(-gamma_n t_c/(2 m_r)); duration t_c."""
    dt = 0.0037 / 4
    v0 = 0.05
    lmp, mat = spheres([r1, r2], [[0, 0, 0], [r1 + r2 + 1e-9, 0, 0]], [[v0, 0, 0], [0, 0, 0]],
                       mu=0.0, gammab_over_gamman=0.0, gammabr_over_gamman=0.0, dt=dt,
                       pair=engine)
    m_r = physics.reduced_mass(physics.sphere_mass(r1, mat.density),
                               physics.sphere_mass(r2, mat.density))
    t_c = physics.collision_time(mat.kn, mat.gamma_n, m_r)
    lmp.command(f"run {int(1.5 * t_c / dt)}")
    vrel = atom(lmp, "v", 1)[0] - atom(lmp, "v", 2)[0]
    assert -vrel / v0 == pytest.approx(physics.restitution(mat.kn, mat.gamma_n, m_r), rel=2e-3)
    # contact duration: count steps with overlap in a fresh run
    lmp.close()
    lmp, mat = spheres([r1, r2], [[0, 0, 0], [r1 + r2 + 1e-9, 0, 0]], [[v0, 0, 0], [0, 0, 0]],
                       mu=0.0, gammab_over_gamman=0.0, gammabr_over_gamman=0.0, dt=dt,
                       pair=engine)
    touching = 0
    for _ in range(int(1.5 * t_c / dt / 10)):
        lmp.command("run 10 post no")
        touching += 10 * (local_contacts(lmp, mat).n > 0)
    assert touching * dt == pytest.approx(t_c, rel=0.03)
    lmp.close()


def test_tangential_stick_then_coulomb_slip_and_spring_energy(engine):
    """Stick: |F_t| = k_t xi + gamma_t v_t, xi = v_t t; slip: |F_t| = mu |F_n|.

    The reconstructed tangential elastic energy is 1/2 k_t xi^2 while sticking and
    (mu F_n - gamma_t v_t)^2/(2 k_t) while sliding.
    """
    r1, r2, delta, vt = 0.6, 1.1, 0.01, 0.01
    lmp, mat = spheres([r1, r2], [[0, 0, 0], [r1 + r2 - delta, 0, 0]],
                       gammab_over_gamman=0.0, gammabr_over_gamman=0.0, mu=0.1, pair=engine)
    lmp.commands_string(f"""
unfix lf_nve
group g1 id 1
group g2 id 2
fix m1 g1 move linear 0 0 0
fix m2 g2 move linear 0 {vt} 0
""")
    dt = 0.0037
    cap = mat.mu * mat.kn * delta
    n_slip = (cap - mat.gamma_t * vt) / (mat.kt * vt * dt)
    seen_stick = seen_slip = False
    for n in range(5, int(1.6 * n_slip), 5):
        lmp.command("run 5 post no")
        c = local_contacts(lmp, mat)
        xi = vt * n * dt
        fn = c.fn[0]
        stick = mat.kt * xi + mat.gamma_t * vt
        if stick < 0.98 * mat.mu * fn:
            seen_stick = True
            assert c.ft[0] == pytest.approx(stick, rel=2e-3)
            assert c.et[0] == pytest.approx(0.5 * mat.kt * xi**2, rel=5e-3)
            assert not c.sliding[0]
        elif stick > 1.02 * mat.mu * fn:
            seen_slip = True
            assert c.ft[0] == pytest.approx(mat.mu * fn, rel=1e-9)
            assert c.sliding[0]
            assert c.et[0] == pytest.approx((mat.mu * fn - mat.gamma_t * vt) ** 2
                                            / (2 * mat.kt), rel=5e-3)
    assert seen_stick and seen_slip
    lmp.close()


@pytest.mark.parametrize("radius", [0.5, 1.5])
def test_background_damping_of_velocity_and_spin(radius, engine):
    """v ~ exp(-gamma_b t/m); omega ~ exp(-gamma_br r^2 t/I), I = 2/5 m r^2, own radius."""
    lmp, mat = spheres([radius, 1.0], [[0, 0, 0], [5, 5, 5]], [[0.1, -0.2, 0.05], [0, 0, 0]],
                       [[0.3, 0.1, -0.2], [0, 0, 0]], pair=engine)
    m = physics.sphere_mass(radius, mat.density)
    steps = 2000
    t = steps * 0.0037
    lmp.command(f"run {steps}")
    v = atom(lmp, "v", 1)
    w = atom(lmp, "omega", 1)
    # velocity-Verlet with a velocity-dependent force errs by O((gamma dt/m)^2) per step
    tol = 3 * steps * (mat.gamma_b * 0.0037 / m) ** 2
    np.testing.assert_allclose(v, np.array([0.1, -0.2, 0.05]) * math.exp(-mat.gamma_b * t / m),
                               rtol=tol)
    inertia = 0.4 * m * radius**2
    rate = mat.gamma_br * radius**2 / inertia
    np.testing.assert_allclose(w, np.array([0.3, 0.1, -0.2]) * math.exp(-rate * t),
                               rtol=3 * steps * (rate * 0.0037) ** 2)
    # the per-particle radius matters: a radius-blind torque damping would be off by far more
    assert abs(w[0] / 0.3 - math.exp(-mat.gamma_br * t / inertia)) > 100 * tol
    lmp.close()
