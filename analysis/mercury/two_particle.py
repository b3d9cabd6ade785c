"""Two-particle laws of the chapter's contact model: lmpflow (the real LAMMPS wheel) against
MercuryDPM (the chapter's engine, through analysis/mercury/two_particle_driver.cpp).

Both engines get the same kinematics (free collisions; prescribed motions, set before each
force evaluation as LAMMPS's fix move and the driver's actionsBeforeTimeStep do) and the same
Table 12.1 parameters; every quantity below is computed from either engine's per-step series by
the same code, with the analytic linear spring-dashpot answer where there is one.

    analysis/mercury/build_and_run.sh /work/scratch/mercury          # builds the driver
    .venv/bin/python analysis/mercury/two_particle.py \
        --driver /work/scratch/mercury/bin/two_particle_driver

writes benchmarks/mercury/two_particle.csv and benchmarks/mercury/two_particle.md.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lmpflow.bench.spheres import spheres
from lmpflow.model import physics
from lmpflow.simulate.observe import local_contacts

ROOT = Path(__file__).resolve().parents[2]

OUT = ROOT / "benchmarks" / "mercury"
DT = physics.CHAPTER_DT
KN, KT, GN, GT, GB, GBR, RHO = 1e5, 0.2e5, 1000.0, 200.0, 100.0, 20.0, 2000.0
COMMAND = ("analysis/mercury/build_and_run.sh /work/scratch/mercury && .venv/bin/python "
           "analysis/mercury/two_particle.py "
           "--driver /work/scratch/mercury/bin/two_particle_driver")


# ---------------------------------------------------------------------------------------------
# per-step series of either engine: the same columns


@dataclass
class Series:
    x: np.ndarray      # (steps, 2, 3) positions after the step
    v: np.ndarray      # (steps, 2, 3)
    w: np.ndarray      # (steps, 2, 3)
    f: np.ndarray      # (steps, 2, 3) force of the step's evaluation
    xi: np.ndarray     # (steps,) |tangential spring| as the engine stores it (0 if none)
    extra: dict = field(default_factory=dict)

    def normal(self):
        """Unit vector from sphere 1 to sphere 2, per step."""
        d = self.x[:, 1] - self.x[:, 0]
        return d / np.linalg.norm(d, axis=1)[:, None]

    def fn(self):
        """Signed normal force (> 0 repulsive) from the force on sphere 1."""
        return -np.einsum("ij,ij->i", self.f[:, 0], self.normal())

    def ft_vec(self):
        """Tangential part of the force on sphere 1."""
        n = self.normal()
        return self.f[:, 0] + self.fn()[:, None] * n


def mercury(driver: Path, experiment: str, **keys) -> Series:
    args = [str(driver), experiment] + [f"{k}={v if isinstance(v, str) else repr(v)}"
                                         for k, v in keys.items()]
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    lines = [ln for ln in out.splitlines() if ln[:1].isdigit() or ln.startswith("step,")]
    rows = list(csv.DictReader(io.StringIO("\n".join(lines))))
    a = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}

    def vec(prefix, suffixes):
        return np.stack([np.stack([a[f"{c}{s}"] for c in prefix], axis=1) for s in suffixes],
                        axis=1)

    return Series(x=vec(("x", "y", "z"), "12"), v=vec(("vx", "vy", "vz"), "12"),
                  w=vec(("wx", "wy", "wz"), "12"), f=vec(("fx", "fy", "fz"), "12"),
                  xi=a["xi"], extra=a)


def _lmp_state(lmp, n):
    ids = list(lmp.numpy.extract_atom("id"))
    idx = [ids.index(k) for k in range(1, n + 1)]
    return idx


def _record(lmp, mat, idx, rec):
    for name, key in (("x", "x"), ("v", "v"), ("omega", "w"), ("f", "f"), ("torque", "t")):
        arr = lmp.numpy.extract_atom(name)
        rec[key].append(np.array([arr[i] for i in idx]))
    c = local_contacts(lmp, mat)
    rec["xi"].append(math.sqrt(2 * c.et[0] / mat.kt) if c.n and mat.mu > 0 else 0.0)
    rec["delta"].append(c.delta[0] if c.n else 0.0)


def _series(rec, n):
    def arr(k):
        a = np.array(rec[k])
        if n == 1:   # a single sphere: pad a second at rest far away
            a = np.concatenate([a, np.zeros_like(a)], axis=1)
        return a
    return Series(x=arr("x"), v=arr("v"), w=arr("w"), f=arr("f"), xi=np.array(rec["xi"]),
                  extra={"delta": np.array(rec["delta"])})


def lammps_free(radii, pos, vel, omg, steps, dt, **mat) -> Series:
    lmp, material = spheres(radii, pos, vel, omg, dt=dt, **mat)
    idx = _lmp_state(lmp, len(radii))
    lmp.command("run 0 post no")
    rec = {k: [] for k in ("x", "v", "w", "f", "t", "xi", "delta")}
    for _ in range(steps):
        lmp.command("run 1 pre no post no")
        _record(lmp, material, idx, rec)
    lmp.close()
    return _series(rec, len(radii))


def lammps_prescribed(radii, pos, kinematics, steps, dt, pair="auto", **mat) -> Series:
    """No integrator: before step n the state at t = n dt is set (LAMMPS's fix move)."""
    lmp, material = spheres(radii, pos, dt=dt, pair=pair, **mat)
    lmp.command("unfix lf_nve")
    idx = _lmp_state(lmp, len(radii))
    lmp.command("run 0 post no")
    rec = {k: [] for k in ("x", "v", "w", "f", "t", "xi", "delta")}
    for n in range(1, steps + 1):
        xs, vs, ws = kinematics(n)
        x, v, w = (lmp.numpy.extract_atom(k) for k in ("x", "v", "omega"))
        for s, i in enumerate(idx):
            x[i], v[i], w[i] = xs[s], vs[s], ws[s]
        lmp.command("run 1 pre no post no")
        _record(lmp, material, idx, rec)
    lmp.close()
    return _series(rec, len(radii))


# ---------------------------------------------------------------------------------------------
# the laws

ROWS: list[dict] = []


def row(law, case, quantity, lmp_value, merc_value, analytic=None, cause="", unit=""):
    rel = (merc_value - lmp_value) / abs(lmp_value) if lmp_value not in (0.0, None) else (
        float("nan") if merc_value != 0 else 0.0)
    ROWS.append({"law": law, "case": case, "quantity": quantity, "unit": unit,
                 "lmpflow": lmp_value, "mercurydpm": merc_value,
                 "analytic": "" if analytic is None else analytic,
                 "rel_diff": rel, "cause": cause})


def mass(r):
    return physics.sphere_mass(r, RHO)


def contact_window(s: Series, radii):
    """Interpolated start and end times of the overlap, and the maximum overlap."""
    d = np.linalg.norm(s.x[:, 1] - s.x[:, 0], axis=1)
    delta = radii[0] + radii[1] - d
    return delta


def collision(driver):
    law = "a: normal head-on collision"
    for dt in (DT / 4, DT):
        for r1, r2 in ((0.5, 0.5), (0.5, 1.0), (0.5, 1.5), (1.0, 1.0)):
            m_r = physics.reduced_mass(mass(r1), mass(r2))
            t_c = physics.collision_time(KN, GN, m_r)
            steps = int(1.5 * t_c / dt) + 5
            v0 = 0.05
            pos = [[0, 0, 0], [r1 + r2 + 1e-9, 0, 0]]
            sl = lammps_free([r1, r2], pos, [[v0, 0, 0], [0, 0, 0]], None, steps, dt, mu=0.0,
                             gammab_over_gamman=0.0, gammabr_over_gamman=0.0)
            sm = mercury(driver, "collision", r1=r1, r2=r2, v0=v0, dt=dt, steps=steps, mu=0.0)
            case = f"r = {r1:g}-{r2:g}, dt = {dt:.6g}"
            res = []
            for s in (sl, sm):
                delta = contact_window(s, (r1, r2))
                t = (np.arange(len(delta)) + 1) * dt
                on = np.nonzero(delta > 0)[0]
                i0, i1 = on[0], on[-1]
                # linear interpolation of the zero crossings (t = 0: delta = -1e-9)
                ta = np.interp(0.0, [delta[i0 - 1] if i0 else -1e-9, delta[i0]],
                               [t[i0 - 1] if i0 else 0.0, t[i0]])
                tb = np.interp(0.0, [delta[i1 + 1], delta[i1]], [t[i1 + 1], t[i1]])
                e = -(s.v[-1, 0, 0] - s.v[-1, 1, 0]) / v0
                fn = s.fn()
                res.append((e, tb - ta, delta.max(), fn[i0:i1 + 1].min()))
            # analytic maximum overlap of the damped oscillator
            w0 = math.sqrt(KN / m_r)
            z = GN / (2 * m_r * w0)
            wd = w0 * math.sqrt(1 - z * z)
            tm = math.atan2(wd, z * w0) / wd
            dmax = v0 / wd * math.exp(-z * w0 * tm) * math.sin(wd * tm)
            e_an = physics.restitution(KN, GN, m_r)
            row(law, case, "restitution e", res[0][0], res[1][0], e_an)
            row(law, case, "contact duration", res[0][1], res[1][1], t_c, unit="time")
            row(law, case, "max overlap", res[0][2], res[1][2], dmax, unit="length")
            row(law, case, "min F_n while touching (< 0: tensile)", res[0][3], res[1][3],
                cause="both apply the dashpot's pull at the end of a contact (no clamp at 0)")


def press(driver):
    law = "a: normal force law F_n(delta, v_n)"
    r1, r2, vn, steps, dt = 0.6, 1.1, 0.05, 400, DT
    half = steps // 2
    x0 = r1 + r2

    def kin(n):
        s = n if n <= half else 2 * half - n
        return ([[0, 0, 0], [x0 - vn * s * dt, 0, 0]],
                [[0, 0, 0], [-vn if n <= half else vn, 0, 0]], [[0, 0, 0]] * 2)

    sl = lammps_prescribed([r1, r2], [[0, 0, 0], [x0, 0, 0]], kin, steps, dt, mu=0.0,
                           gammab_over_gamman=0.0, gammabr_over_gamman=0.0)
    sm = mercury(driver, "press", r1=r1, r2=r2, vn=vn, dt=dt, steps=steps, mu=0.0)
    res = []
    n = np.arange(1, steps + 1)
    ddot = np.where(n <= half, vn, -vn)
    for s in (sl, sm):
        delta = contact_window(s, (r1, r2))
        on = delta > 0
        a = np.stack([delta[on], ddot[on]], axis=1)
        (k, g), *_ = np.linalg.lstsq(a, s.fn()[on], rcond=None)
        last = np.nonzero(on)[0][-1]
        res.append((k, g, s.fn()[last], delta[last]))
    case = f"r = {r1:g}-{r2:g}, |v_n| = {vn:g}, delta up to {vn * half * dt:.3g}"
    row(law, case, "k_n (least squares of F_n on delta, d delta/dt)", res[0][0], res[1][0], KN)
    row(law, case, "gamma_n (same fit)", res[0][1], res[1][1], GN)
    row(law, case, "F_n at the last touching step (receding)", res[0][2], res[1][2],
        KN * res[1][3] - GN * vn,
        cause="tensile k_n delta - gamma_n v_n < 0 kept by both (LAMMPS without limit_damping)")


def slide(driver):
    law = "b: sliding contact"
    r1, r2, delta, vt, mu, dt = 0.6, 1.1, 0.01, 0.01, 0.1, DT
    cap = mu * KN * delta
    n_slip = (cap - GT * vt) / (KT * vt * dt)
    rev = 300
    steps = 700
    x0 = r1 + r2 - delta

    def kin(n):
        y = vt * n * dt if n <= rev else vt * (2 * rev - n) * dt
        return ([[0, 0, 0], [x0, y, 0]], [[0, 0, 0], [0, vt if n <= rev else -vt, 0]],
                [[0, 0, 0]] * 2)

    sl = lammps_prescribed([r1, r2], [[0, 0, 0], [x0, 0, 0]], kin, steps, dt, mu=mu,
                           gammab_over_gamman=0.0, gammabr_over_gamman=0.0)
    sm = mercury(driver, "slide", r1=r1, r2=r2, delta=delta, vt=vt, rev=rev, dt=dt,
                 steps=steps, mu=mu)
    n = np.arange(1, steps + 1)
    res = []
    for s in (sl, sm):
        fn = s.fn()
        ftv = s.ft_vec()               # signed along +y: the drag of sphere 2 on sphere 1
        ft = np.linalg.norm(ftv, axis=1) * np.sign(ftv[:, 1])
        stick = (n <= rev) & (np.abs(ft) < 0.98 * mu * fn)
        slope, icpt = np.polyfit(n[stick] * dt, ft[stick], 1)
        slip_fwd = (n <= rev) & (np.abs(ft) >= mu * fn * (1 - 1e-9))
        first = n[slip_fwd][0]
        ratio = np.median(np.abs(ft[slip_fwd]) / fn[slip_fwd])
        spring = np.median(KT * s.xi[slip_fwd] / (mu * fn[slip_fwd] - GT * vt))
        back = (n > rev) & (ft <= -mu * fn * (1 - 1e-9))
        t_back = n[back][0] - rev
        after = ft[rev] / (mu * fn[rev - 1])   # first step after the reversal
        res.append((slope / vt, icpt / vt, first, ratio, spring, t_back, after))
    case = f"r = {r1:g}-{r2:g}, delta = {delta:g}, v_t = {vt:g}, mu = {mu:g}"
    row(law, case, "k_t from the sticking slope dF_t/dt / v_t", res[0][0], res[1][0], KT)
    row(law, case, "gamma_t from the sticking intercept / v_t", res[0][1], res[1][1], GT)
    row(law, case, "first sliding step", res[0][2], res[1][2], math.ceil(n_slip), unit="step")
    row(law, case, "|F_t| / F_n while sliding", res[0][3], res[1][3], mu)
    row(law, case, "k_t |xi| / (mu F_n - gamma_t v_t) while sliding (1: spring reset)",
        res[0][4], res[1][4], 1.0,
        cause="both reset the spring so that spring + dashpot = mu |F_n| (SlidingFrictionInter"
              "action.cc:153; LAMMPS linear_history)")
    row(law, case, "steps from reversal to sliding the other way", res[0][5], res[1][5],
        math.ceil(2 * (cap - GT * vt) / (KT * vt * dt)), unit="step",
        cause="a reset spring unwinds from mu F_n - gamma_t v_t; a capped-only spring would "
              "take the whole accumulated slip")
    row(law, case, "F_t after the reversal / mu F_n", res[0][6], res[1][6],
        (cap - 2 * GT * vt - KT * vt * dt) / cap)

    # the Coulomb cap on the total or on the elastic normal force: slide while approaching
    vn, vt2, steps2 = 0.02, 0.05, 200

    def kin2(n):
        return ([[0, 0, 0], [x0 - vn * n * dt, vt2 * n * dt, 0]],
                [[0, 0, 0], [-vn, vt2, 0]], [[0, 0, 0]] * 2)

    sl = lammps_prescribed([r1, r2], [[0, 0, 0], [x0, 0, 0]], kin2, steps2, dt, mu=mu,
                           gammab_over_gamman=0.0, gammabr_over_gamman=0.0)
    sm = mercury(driver, "slide", r1=r1, r2=r2, delta=delta, vt=vt2, vn=vn, dt=dt,
                 steps=steps2, mu=mu)
    res = []
    for s in (sl, sm):
        fn = s.fn()
        ft = np.linalg.norm(s.ft_vec(), axis=1)
        dl = contact_window(s, (r1, r2))
        slip = ft >= 0.999 * mu * fn
        res.append((np.median(ft[slip] / (mu * fn[slip])),
                    np.median(ft[slip] / (mu * KN * dl[slip]))))
    case = (f"r = {r1:g}-{r2:g}, delta from {delta:g}, v_t = {vt2:g}, approaching at "
            f"v_n = {vn:g} (gamma_n v_n / k_n delta = 1.2-2 %), mu = {mu:g}")
    row(law, case, "|F_t| / (mu F_n,total) while sliding", res[0][0], res[1][0], 1.0,
        cause="both cap on |k_n delta + gamma_n v_n| (SlidingFrictionInteraction.cc:140-150 "
              "with getAbsoluteNormalForce, LinearViscoelasticInteraction.cc:116-122)")
    row(law, case, "|F_t| / (mu k_n delta) while sliding", res[0][1], res[1][1],
        cause="> 1 by gamma_n v_n/(k_n delta): the cap is not on the elastic part alone")


def rotate(driver):
    law = "c: spring turned with the contact (rigid rotation)"
    r1, r2, delta, vt, mu, dt, W, n1 = 0.6, 1.1, 0.01, 0.01, 1.0, DT, 0.1, 50
    n2 = int(round(0.5 * math.pi / (W * dt)))
    steps = n1 + n2
    x0 = r1 + r2 - delta

    def kin(n):
        if n <= n1:
            return ([[0, 0, 0], [x0, vt * n * dt, 0]], [[0, 0, 0], [0, vt, 0]],
                    [[0, 0, 0]] * 2)
        a = W * (n - n1) * dt
        p = np.array([x0, vt * n1 * dt])
        x = np.array([math.cos(a) * p[0] - math.sin(a) * p[1],
                      math.sin(a) * p[0] + math.cos(a) * p[1], 0.0])
        return ([[0, 0, 0], x], [[0, 0, 0], [-W * x[1], W * x[0], 0]], [[0, 0, W]] * 2)

    sl = lammps_prescribed([r1, r2], [[0, 0, 0], [x0, 0, 0]], kin, steps, dt, mu=mu,
                           gammab_over_gamman=0.0, gammabr_over_gamman=0.0)
    sm = mercury(driver, "rotate", r1=r1, r2=r2, delta=delta, vt=vt, n1=n1, W=W, dt=dt,
                 steps=steps, mu=mu)
    xi0 = vt * n1 * dt
    res = []
    for s in (sl, sm):
        ft = s.ft_vec()
        a = W * n2 * dt
        expect_dir = np.array([-math.sin(a), math.cos(a), 0.0])   # +y turned by a
        mag = np.linalg.norm(ft[-1])
        cosang = float(np.dot(ft[-1], expect_dir) / mag)
        res.append((mag / (KT * xi0), s.xi[-1] / xi0, cosang))
    case = (f"r = {r1:g}-{r2:g}, delta = {delta:g}, spring loaded to k_t xi = "
            f"{KT * xi0:.3g}, then a quarter turn about z at W = {W:g} (both spins W)")
    cause = ("LAMMPS (pair granular and lmpflow/hooke) takes the contact's tangential velocity "
             "with the full radii, v_t - (r_i w_i + r_j w_j) x n, while the distance is "
             "r_i + r_j - delta: a rigid rotation slips by W delta, k_t delta theta = "
             f"{KT * delta * 0.5 * math.pi:.3g} over a quarter turn. MercuryDPM evaluates "
             "both spheres' velocities at one contact point, x_P - (r_P - delta/2) n "
             "(BaseParticle.cc:705, LinearViscoelasticInteraction.cc:108): rigid motion "
             "does not slip")
    row(law, case, "|F_t| after the turn / k_t xi_0", res[0][0], res[1][0], 1.0, cause=cause)
    row(law, case, "|xi| after the turn / xi_0", res[0][1], res[1][1], 1.0,
        cause="MercuryDPM turns xi to first order (v_s = v_t - (xi . v_rel/d) n, "
              "SlidingFrictionInteraction.cc:188-197), LAMMPS projects and rescales; both keep "
              "|xi| when nothing slips")
    row(law, case, "cos(F_t, the loaded direction turned with the pair)", res[0][2],
        res[1][2], 1.0)
    sg = lammps_prescribed([r1, r2], [[0, 0, 0], [x0, 0, 0]], kin, steps, dt, pair="granular",
                           mu=mu, gammab_over_gamman=0.0, gammabr_over_gamman=0.0)
    row(law, case, "|F_t| after the turn / k_t xi_0, lmpflow with pair granular",
        float(np.linalg.norm(sg.ft_vec()[-1])) / (KT * xi0), res[1][0],
        abs(1.0 - KT * delta * 0.5 * math.pi / (KT * xi0)),
        cause="LAMMPS's own pair granular does the same (analytic: |1 - k_t delta theta / "
              "k_t xi_0|, the spurious slip against the loaded spring)")


def roll(driver):
    law = "c: rolling sphere on a sphere"
    r1, r2, delta, mu, dt, W = 0.6, 1.1, 0.01, 1.0, DT, 0.1
    steps = int(round(0.5 * math.pi / (W * dt)))
    d = r1 + r2 - delta
    spin = W * d / (r2 - 0.5 * delta)

    def kin(n):
        a = W * n * dt
        x = np.array([d * math.cos(a), d * math.sin(a), 0.0])
        return ([[0, 0, 0], x], [[0, 0, 0], [-W * x[1], W * x[0], 0]],
                [[0, 0, 0], [0, 0, spin]])

    sl = lammps_prescribed([r1, r2], [[0, 0, 0], [d, 0, 0]], kin, steps, dt, mu=mu,
                           gammab_over_gamman=0.0, gammabr_over_gamman=0.0)
    sm = mercury(driver, "roll", r1=r1, r2=r2, delta=delta, W=W, dt=dt, steps=steps, mu=mu)
    slip_v = spin * 0.5 * delta   # LAMMPS's lever r_2 against the contact point's r_2 - delta/2
    t = steps * dt
    lmp_an = KT * slip_v * t + GT * slip_v
    fl = np.linalg.norm(sl.ft_vec()[-1])
    fm = np.linalg.norm(sm.ft_vec()[-1])
    sg = lammps_prescribed([r1, r2], [[0, 0, 0], [d, 0, 0]], kin, steps, dt, pair="granular",
                           mu=mu, gammab_over_gamman=0.0, gammabr_over_gamman=0.0)
    fg = np.linalg.norm(sg.ft_vec()[-1])
    case = (f"r = {r1:g}-{r2:g}, delta = {delta:g}, sphere 2 rolls a quarter turn on sphere 1 "
            f"(orbit W = {W:g}, spin W d/(r_2 - delta/2) = {spin:.4g})")
    row(law, case, "|F_t| after the roll", fl, fm, 0.0,
        cause=f"no slip at MercuryDPM's contact point; LAMMPS's lever r_2 instead of "
              f"r_2 - delta/2 slips at w delta/2: k_t w (delta/2) t + gamma_t w delta/2 = "
              f"{lmp_an:.4g} expected for lmpflow")
    row(law, case, "|F_t| after the roll, lmpflow with pair granular", fg, fm, lmp_an,
        cause="the same in LAMMPS's pair granular (analytic: the LAMMPS lever's slip)")


def spin(driver):
    law = "d: background damping of velocity and spin"
    steps, v0, w0 = 2000, 0.1, 0.3
    t = steps * DT
    for r in (0.5, 1.5):
        m = mass(r)
        inertia = 0.4 * m * r * r
        sl = lammps_free([r], [[0, 0, 0]], [[v0, 0, 0]], [[0, 0, w0]], steps, DT)
        sm = mercury(driver, "spin", r1=r, v0=v0, w0=w0, steps=steps)
        sq = mercury(driver, "spin", r1=r, v0=v0, w0=w0, steps=steps, torque="omega2")
        s0 = mercury(driver, "spin", r1=r, v0=v0, w0=w0, steps=steps, gbr_over_gn=0.0)
        case = f"single sphere r = {r:g}, v0 = {v0:g}, w0 = {w0:g}, t = {t:.4g}"
        rate_v = [-math.log(s.v[-1, 0, 0] / v0) / t for s in (sl, sm)]
        rate_w = [-math.log(s.w[-1, 0, 2] / w0) / t for s in (sl, sm)]
        row(law, case, "velocity decay rate -ln(v/v0)/t", rate_v[0], rate_v[1], GB / m,
            cause="both: f = -gamma_b v (DPMBase.cc:3175 setBackgroundDrag; fix viscous)")
        row(law, case, "spin decay rate -ln(w/w0)/t (torque -gamma_br r^2 w)", rate_w[0],
            rate_w[1], GBR * r * r / inertia,
            cause="MercuryDPM's Kernel has no background torque: the driver adds "
                  "-gamma_br r^2 w in computeExternalForces, as the chapter's authors must have")
        aq = GBR * r * r / inertia
        row(law, case, "w/w0 at t with the torque -gamma_br r^2 |w| w (eq. 12.5's w^2)",
            sl.w[-1, 0, 2] / w0, sq.w[-1, 0, 2] / w0, 1.0 / (1.0 + aq * w0 * t),
            cause="the chapter's text writes q = -gamma_br r^2 w^2: at |w| << 1 it barely "
                  "damps spin (lmpflow value: its linear law)")
        row(law, case, "w/w0 at t with MercuryDPM's Kernel alone (no torque damping)",
            sl.w[-1, 0, 2] / w0, s0.w[-1, 0, 2] / w0, 1.0,
            cause="DPMBase::computeExternalForces (DPMBase.cc:3166-3179) damps v only")


def periodic(driver):
    law = "e: energy and stress bookkeeping across a periodic boundary (MercuryDPM Kernel)"
    r1, r2, delta, v0 = 0.6, 1.1, 0.01, 0.1
    L = 20.0
    e_el = 0.5 * KN * delta**2
    ek = 0.5 * mass(r1) * v0**2
    p_an = KN * delta * (r1 + r2 - delta) / (3 * L**3)
    for across in (0, 1):
        sm = mercury(driver, "periodic", r1=r1, r2=r2, delta=delta, v0=v0, L=L,
                     across=across, steps=1, dt=1e-9, mu=0.1)
        a = {k: v[-1] for k, v in sm.extra.items()}
        # lmpflow on the same pair (the box of lmpflow/bench/spheres.py is [-10, 10]^3: L = 20)
        if across:
            pos = [[-10 + 0.3, 0, 0], [10 + 0.3 - (r1 + r2 - delta), 0, 0]]
        else:
            pos = [[-0.5 * (r1 + r2 - delta), 0, 0], [0.5 * (r1 + r2 - delta), 0, 0]]
        lmp, mat = spheres([r1, r2], pos, [[0, v0, 0], [0, 0, 0]], dt=1e-9, mu=0.1)
        lmp.command("run 0 post no")
        c = local_contacts(lmp, mat)
        ee_l = float(np.sum(0.5 * KN * c.delta**2 + c.et))
        p_l = float(lmp.numpy.extract_compute("lf_press", 0, 0))
        ke_l = float(lmp.numpy.extract_compute("lf_ke", 0, 0))
        lmp.close()
        case = f"r = {r1:g}-{r2:g}, delta = {delta:g}, cube L = {L:g}, " + (
            "contact across the x boundary" if across else "contact inside the box")
        note = ("the interactions of the contact with a periodic image: MercuryDPM keeps one "
                "per real sphere (P-ghost and ghost-P), computeInternalForce skips only "
                "ghost-ghost (DPMBase.cc:3124); removeDuplicatePeriodicParticles "
                "(DPMBase.cc:4369) runs before actionsAfterTimeStep")
        row(law, case, "interactions during the force loop", 1.0, a["nint_g"], 1.0,
            cause=note if across else "")
        row(law, case, "interactions after the step", 1.0, a["nint"], 1.0)
        row(law, case, "E_el / (1/2 k_n delta^2) during the force loop", ee_l / e_el,
            a["ee_g"] / e_el, 1.0,
            cause="DPMBase::getElasticEnergy sums every interaction (DPMBase.cc:1528-1537)")
        row(law, case, "E_el / (1/2 k_n delta^2) after the step (the .ene file's time)",
            ee_l / e_el, a["ee"] / e_el, 1.0)
        row(law, case, "static pressure / (F_n d / 3V) after the step", p_l / p_an,
            a["p_static"] / p_an, 1.0,
            cause="getStaticStress sums f (x) n d over interactions / V (DPMBase.cc:5425-5440)")
        row(law, case, "E_k / (1/2 m v^2), DPMBase::getKineticEnergy, force loop", ke_l / ek,
            a["ek_dpm_g"] / ek, 1.0,
            cause="DPMBase::getKineticEnergy loops over every particle, periodic images "
                  "included (DPMBase.cc:1542-1553); ParticleHandler::getKineticEnergy skips "
                  "them (ParticleHandler.cc:560-571): .ene uses the latter (DPMBase.cc:2113)")
        row(law, case, "E_k / (1/2 m v^2), ParticleHandler::getKineticEnergy", ke_l / ek,
            a["ek"] / ek, 1.0)


# ---------------------------------------------------------------------------------------------


def fmt(v):
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if float(v).is_integer() and abs(v) < 1e6:
        return f"{int(v)}"
    return f"{v:.6g}"


def write(commit: str):
    OUT.mkdir(parents=True, exist_ok=True)
    keys = ["law", "case", "quantity", "unit", "lmpflow", "mercurydpm", "analytic", "rel_diff",
            "cause"]
    with open(OUT / "two_particle.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, keys)
        w.writeheader()
        for r in ROWS:
            w.writerow({k: (repr(float(r[k])) if isinstance(r[k], (float, np.floating, int))
                            and k in ("lmpflow", "mercurydpm", "analytic", "rel_diff")
                            else r[k]) for k in keys})
    lines = ["## Cross-engine check, step 1: two-particle laws (lmpflow against MercuryDPM)", "",
             f"MercuryDPM: github:kuwt/MercuryDPM_fork at {commit}, Kernel only, built in a "
             "scratch folder; driver `analysis/mercury/two_particle_driver.cpp` "
             "(LinearViscoelasticSlidingFrictionSpecies, Table 12.1). lmpflow: the LAMMPS "
             "wheel with lmpflow's model block (`lmpflow/bench/spheres.py`), default pair. Same "
             "kinematics in both (prescribed motions are set before each force evaluation). "
             "Relative difference = (MercuryDPM - lmpflow)/|lmpflow|.", "",
             f"Regenerate: `{COMMAND}`", ""]
    law = None
    for r in ROWS:
        if r["law"] != law:
            law = r["law"]
            lines += ["", f"### {law}", "",
                      "| case | quantity | lmpflow | MercuryDPM | analytic | rel. diff | cause |",
                      "|---|---|---|---|---|---|---|"]
        rel = r["rel_diff"]
        rels = "" if rel is None or (isinstance(rel, float) and math.isnan(rel)) else (
            f"{rel:.2e}")
        lines.append(f"| {r['case']} | {r['quantity']} | {fmt(r['lmpflow'])} | "
                     f"{fmt(r['mercurydpm'])} | {fmt(r['analytic'])} | {rels} | {r['cause']} |")
    (OUT / "two_particle.md").write_text("\n".join(lines) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--driver", type=Path, required=True)
    ap.add_argument("--only", nargs="*", default=None)
    args = ap.parse_args(argv)
    commit_file = args.driver.resolve().parents[1] / "src" / "MERCURY_COMMIT"
    commit = commit_file.read_text().strip() if commit_file.exists() else "unknown commit"
    laws = {"collision": collision, "press": press, "slide": slide, "rotate": rotate,
            "roll": roll, "spin": spin, "periodic": periodic}
    for name, fn in laws.items():
        if args.only is None or name in args.only:
            fn(args.driver)
            print(f"{name}: done", file=sys.stderr)
    write(commit)


if __name__ == "__main__":
    main()
