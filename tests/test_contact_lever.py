"""material.contact_lever: the spin's lever in the contact velocity, through the real LAMMPS.

'radius' (the default) is LAMMPS's pair granular: v_t = v_t,trans - (r_i w_i + r_j w_j) x n, so
a sphere rolling on another slips by (delta/2)(w_i + w_j) x n. 'contact_point' is MercuryDPM's
(benchmarks/mercury/two_particle.md): both levers r - delta/2, the torque's arm, so rolling and
rigid motion do not slip and the contact's power on the pair is F_n v_n + F_t . v_t.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers import atom, spheres

from lmpflow.deck.render import render_deck
from lmpflow.errors import ConfigError
from lmpflow.model import config
from lmpflow.simulate.inputs import resolve

GOLDEN = Path(__file__).parent / "golden"
PLUGIN = "/opt/lmpflow/lmpflow_hooke.so"
NODAMP = dict(gammab_over_gamman=0.0, gammabr_over_gamman=0.0)
R1, R2, DELTA, DT = 0.6, 1.1, 0.01, 0.0037


def _prescribed(kinematics, steps, lever, mu=1.0, positions=None):
    """Two spheres moved by ``kinematics(n)`` (positions, velocities, spins at t = n dt, set
    before each force evaluation; no integrator): F and torques on both after ``steps``."""
    d = R1 + R2 - DELTA
    lmp, mat = spheres([R1, R2], positions or [[0, 0, 0], [d, 0, 0]], dt=DT, pair="lmpflow",
                       mu=mu, contact_lever=lever, **NODAMP)
    lmp.command("unfix lf_nve")
    ids = list(lmp.numpy.extract_atom("id"))
    idx = [ids.index(1), ids.index(2)]
    lmp.command("run 0 post no")
    for n in range(1, steps + 1):
        xs, vs, ws = kinematics(n)
        x, v, w = (lmp.numpy.extract_atom(k) for k in ("x", "v", "omega"))
        for s, i in enumerate(idx):
            x[i], v[i], w[i] = xs[s], vs[s], ws[s]
        lmp.command("run 1 pre no post no")
    out = {k: [atom(lmp, k, 1), atom(lmp, k, 2)] for k in ("x", "f", "torque")}
    lmp.close()
    return out, mat


def _tangential(out):
    """F_t on sphere 2 (the force minus its part along the line of centres)."""
    n = (out["x"][1] - out["x"][0]) / np.linalg.norm(out["x"][1] - out["x"][0])
    f = out["f"][1]
    return f - np.dot(f, n) * n


@pytest.mark.parametrize("lever", ["radius", "contact_point"])
def test_rolling_sphere_slips_only_with_the_radius_lever(lever):
    """Sphere 2 rolls without slipping (at the contact point) around sphere 1: orbit W, spin
    W d/(r_2 - delta/2). contact_point: F_t = 0. radius: the spurious slip at w delta/2 gives
    |F_t| = k_t (w delta/2) t + gamma_t w delta/2 (the spring turned with the contact)."""
    W, steps = 0.1, 600
    d = R1 + R2 - DELTA
    spin = W * d / (R2 - 0.5 * DELTA)

    def kin(n):
        a = W * n * DT
        x = np.array([d * math.cos(a), d * math.sin(a), 0.0])
        return [[0, 0, 0], x], [[0, 0, 0], [-W * x[1], W * x[0], 0]], [[0, 0, 0], [0, 0, spin]]

    out, mat = _prescribed(kin, steps, lever)
    ft = np.linalg.norm(_tangential(out))
    if lever == "contact_point":
        assert ft < 1e-9 * mat.kn * DELTA
    else:
        slip = spin * 0.5 * DELTA
        assert ft == pytest.approx(mat.kt * slip * steps * DT + mat.gamma_t * slip, rel=1e-6)


@pytest.mark.parametrize("lever", ["radius", "contact_point"])
def test_rigid_turn_keeps_a_loaded_spring_only_at_the_contact_point(lever):
    """A spring loaded by a tangential shift xi_0 = v_t n1 dt, then the pair turned rigidly by
    a quarter turn (orbit and both spins W): contact_point keeps |F_t| = k_t xi_0; radius slips
    by W delta and ends at |1 - delta theta / xi_0| k_t xi_0 (benchmarks/mercury: 7.49)."""
    vt, W, n1 = 0.01, 0.1, 50
    n2 = int(round(0.5 * math.pi / (W * DT)))
    x0 = R1 + R2 - DELTA

    def kin(n):
        if n <= n1:
            return [[0, 0, 0], [x0, vt * n * DT, 0]], [[0, 0, 0], [0, vt, 0]], [[0, 0, 0]] * 2
        a = W * (n - n1) * DT
        p = np.array([x0, vt * n1 * DT])
        x = np.array([math.cos(a) * p[0] - math.sin(a) * p[1],
                      math.sin(a) * p[0] + math.cos(a) * p[1], 0.0])
        return [[0, 0, 0], x], [[0, 0, 0], [-W * x[1], W * x[0], 0]], [[0, 0, W]] * 2

    out, mat = _prescribed(kin, n1 + n2, lever)
    xi0 = vt * n1 * DT
    ratio = np.linalg.norm(_tangential(out)) / (mat.kt * xi0)
    if lever == "contact_point":
        # the spring's rotation into the turned tangent plane (project and rescale) keeps |xi|
        # up to the normal's turn within the shift (MercuryDPM's first-order turn: 0.9997)
        assert ratio == pytest.approx(1.0, abs=2e-3)
    else:
        assert ratio == pytest.approx(abs(1.0 - DELTA * W * n2 * DT / xi0), rel=2e-3)


@pytest.mark.parametrize("lever", ["radius", "contact_point"])
def test_first_evaluation_force_torques_and_power(lever):
    """One force evaluation of a fresh contact (no spring yet) with arbitrary velocities and
    spins: F_t = -gamma_t v_t with the chosen lever; both torques -(r - delta/2) n x F_t (the
    same arm for either lever); with contact_point the forces' and torques' power on the pair is
    F_n v_n + F_t . v_t, with radius it is not."""
    d = R1 + R2 - DELTA
    vel = [[0.01, -0.02, 0.005], [-0.003, 0.004, 0.002]]
    omg = [[0.03, 0.01, -0.02], [-0.01, 0.02, 0.015]]
    lmp, mat = spheres([R1, R2], [[0, 0, 0], [d, 0, 0]], vel, omg, pair="lmpflow", mu=1.0,
                       contact_lever=lever, **NODAMP)
    lmp.command("run 0 post no")
    f1, t1, t2 = atom(lmp, "f", 1), atom(lmp, "torque", 1), atom(lmp, "torque", 2)
    lmp.close()
    n = np.array([-1.0, 0.0, 0.0])      # from sphere 2 to sphere 1 (LAMMPS's x_i - x_j, i = 1)
    v1, v2, w1, w2 = (np.array(a) for a in (*vel, *omg))
    vr = v1 - v2
    vn = np.dot(vr, n)
    shift = 0.5 * DELTA if lever == "contact_point" else 0.0
    lever_w = (R1 - shift) * w1 + (R2 - shift) * w2
    vt = vr - vn * n - np.cross(lever_w, n)
    ft = -mat.gamma_t * vt
    assert np.linalg.norm(ft) < mat.mu * (mat.kn * DELTA)      # not sliding
    fn = mat.kn * DELTA - mat.gamma_n * vn
    np.testing.assert_allclose(f1, fn * n + ft, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(t1, -(R1 - 0.5 * DELTA) * np.cross(n, ft), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(t2, -(R2 - 0.5 * DELTA) * np.cross(n, ft), rtol=1e-12, atol=1e-14)
    # the tangential force's power on the pair: F_t . (the slip at the contact point) in both,
    # which is F_t . v_t (the velocity the spring and dashpot see) only with contact_point
    power_t = np.dot(f1, v1) - np.dot(f1, v2) + np.dot(t1, w1) + np.dot(t2, w2) - fn * vn
    v_cp = vr - vn * n - np.cross((R1 - 0.5 * DELTA) * w1 + (R2 - 0.5 * DELTA) * w2, n)
    assert power_t == pytest.approx(np.dot(ft, v_cp), rel=1e-9)
    if lever == "contact_point":
        assert power_t == pytest.approx(np.dot(ft, vt), rel=1e-9)
    else:
        assert abs(power_t - np.dot(ft, vt)) > 1e-3 * abs(np.dot(ft, vt))    # 0.4 % here


def _unversioned(deck: str) -> str:
    """The deck without the package version in its header line (as tests/test_deck.py)."""
    return re.sub(r"\A# ---- lmpflow \S+:", "# ---- lmpflow X:", deck)


def test_default_decks_name_no_lever_and_contact_point_is_one_line():
    """The default renders the golden decks unchanged (no key, no text); contact_point changes
    the pair_style line only (and adds its comment)."""
    for name in ("default", "chapter"):
        for key in ([], ["material.contact_lever=radius"]):
            scene = config.load(name, ["integration.pair=lmpflow", *key])
            text = render_deck(scene, resolve(scene, plugin_file=PLUGIN)).text
            assert _unversioned(text) == _unversioned(
                (GOLDEN / f"{name}.plugin.lmp").read_text())
    scene = config.load("default", ["integration.pair=lmpflow",
                                    "material.contact_lever=contact_point"])
    text = render_deck(scene, resolve(scene, plugin_file=PLUGIN)).text
    golden = _unversioned((GOLDEN / "default.plugin.lmp").read_text())
    new = [ln for ln in _unversioned(text).splitlines() if ln not in golden.splitlines()]
    # the model block of the first block and of the restart (branch) block
    assert {ln for ln in new if not ln.startswith("#")} == {
        "pair_style      lmpflow/hooke images lever contact_point"}
    assert text.count("pair_style") == golden.count("pair_style")


def test_contact_point_is_refused_with_pair_granular():
    with pytest.raises(ConfigError, match="contact_lever.*granular"):
        config.load("default", ["integration.pair=granular",
                                "material.contact_lever=contact_point"])
    with pytest.raises(ConfigError, match="contact_lever"):
        config.load("default", ["material.contact_lever=rolling"])
    # 'auto' that falls back to pair granular (no plugin here, or a granular restart)
    scene = config.load("default", ["material.contact_lever=contact_point"])
    inputs = resolve(scene, plugin_file=PLUGIN)
    with pytest.raises(ConfigError, match="only the lmpflow/hooke plugin"):
        render_deck(scene, replace(inputs, engine="granular", plugin=None))


def test_the_plugin_refuses_an_unknown_lever():
    lmp, _ = spheres([R1, R2], [[0, 0, 0], [R1 + R2 - DELTA, 0, 0]], pair="lmpflow", mu=1.0)
    with pytest.raises(Exception, match="lever radius\\|contact_point"):
        lmp.command("pair_style lmpflow/hooke images lever rolling")
    lmp.close()
