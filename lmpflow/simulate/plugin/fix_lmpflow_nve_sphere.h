#ifndef LMPFLOW_FIX_NVE_SPHERE_H
#define LMPFLOW_FIX_NVE_SPHERE_H

// fix ID all lmpflow/nve/sphere GAMMA_B GAMMA_BR
//
// fix nve/sphere, fix viscous GAMMA_B and fix viscous/sphere GAMMA_BR
// scale v_r2 (r2 = radius^2) in one fix, each loop over the atoms once and vectorised:
//   post_force:  f -= gamma_b v,  tau -= (gamma_br r^2) omega
//   initial:     v += dtf/m f,  x += dt v,  omega += dtf/(0.4 r^2 m) tau
//   final:       v += dtf/m f,  omega += dtf/(0.4 r^2 m) tau
// with the floating-point operations of those three fixes (lmpflow's tests/test_plugin.py).

#include "atom.h"
#include "error.h"
#include "fix.h"
#include "force.h"
#include "update.h"
#include "utils.h"

#include <cmath>

namespace lmpflow {
using namespace LAMMPS_NS;

const char *const NVE_STYLE = "lmpflow/nve/sphere";

class FixNVESphereDamped : public Fix {
 public:
  FixNVESphereDamped(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
  {
    if (narg != 5)
      error->all(FLERR, "fix {} takes GAMMA_B GAMMA_BR: got {} values", NVE_STYLE, narg - 3);
    const char *names[2] = {"GAMMA_B", "GAMMA_BR"};
    double g[2];
    for (int k = 0; k < 2; k++) {
      g[k] = utils::numeric(FLERR, arg[k + 3], false, lmp);
      if (!(g[k] >= 0.0) || !std::isfinite(g[k]))
        error->all(FLERR, "fix {}: {} = {} must be finite and >= 0", NVE_STYLE, names[k],
                   arg[k + 3]);
    }
    gamma_b = g[0];
    gamma_br = g[1];
    if (!atom->radius_flag || !atom->rmass_flag || !atom->omega_flag || !atom->torque_flag)
      error->all(FLERR, "fix {} requires atom style sphere", NVE_STYLE);
    time_integrate = 1;
  }

  int setmask() override
  {
    return FixConst::INITIAL_INTEGRATE | FixConst::POST_FORCE | FixConst::FINAL_INTEGRATE;
  }

  void init() override
  {
    if (update->whichflag == 2)
      error->all(FLERR, "fix {}: minimize is not supported (the damping would be lost); use fix "
                        "nve/sphere with fix viscous and fix viscous/sphere", NVE_STYLE);
    reset_dt();
    for (int i = 0; i < atom->nlocal; i++)
      if ((atom->mask[i] & groupbit) && atom->radius[i] == 0.0)
        error->one(FLERR, "fix {} requires extended particles", NVE_STYLE);
  }

  void reset_dt() override
  {
    dtv = update->dt;
    dtf = 0.5 * update->dt * force->ftm2v;
  }

  // as fix viscous and fix viscous/sphere: the drag enters the forces of the setup too
  void setup(int vflag) override { post_force(vflag); }

  void post_force(int) override
  {
    if (igroup == 0) drag<true>();
    else drag<false>();
  }

  // group all (igroup 0, as lmpflow's decks) skips the mask test, so that the loop vectorises
  void initial_integrate(int) override
  {
    if (igroup == 0) integrate<true, true>();
    else integrate<true, false>();
  }
  void final_integrate() override
  {
    if (igroup == 0) integrate<false, true>();
    else integrate<false, false>();
  }

 private:
  double gamma_b = 0.0, gamma_br = 0.0, dtv = 0.0, dtf = 0.0;

  template <bool ALL> void drag()
  {
    const int n = atom->nlocal;
    const int *__restrict mask = atom->mask;
    const double *__restrict v = atom->v[0], *__restrict w = atom->omega[0],
                             *__restrict rad = atom->radius;
    double *__restrict f = atom->f[0], *__restrict t = atom->torque[0];
    const double gb = gamma_b, gbr = gamma_br;
#pragma GCC ivdep
    for (int i = 0; i < n; i++) {
      if (!ALL && !(mask[i] & groupbit)) continue;
      const double drag = gbr * (rad[i] * rad[i]);
      for (int k = 0; k < 3; k++) {
        f[3 * i + k] -= gb * v[3 * i + k];
        t[3 * i + k] -= drag * w[3 * i + k];
      }
    }
  }

  template <bool POSITIONS, bool ALL> void integrate()
  {
    int n = atom->nlocal;
    if (igroup == atom->firstgroup) n = atom->nfirst;
    const int *__restrict mask = atom->mask;
    const double *__restrict f = atom->f[0], *__restrict t = atom->torque[0],
                             *__restrict rad = atom->radius, *__restrict m = atom->rmass;
    double *__restrict x = atom->x[0], *__restrict v = atom->v[0], *__restrict w = atom->omega[0];
    const double dt = dtv, half = dtf, dtfrotate = dtf / 0.4;    // inertia 0.4 m r^2
    const int bit = groupbit;
#pragma GCC ivdep
    for (int i = 0; i < n; i++) {
      if (!ALL && !(mask[i] & bit)) continue;
      const double dtfm = half / m[i];
      const double dtirotate = dtfrotate / (rad[i] * rad[i] * m[i]);
      const double v0 = v[3 * i] + dtfm * f[3 * i], v1 = v[3 * i + 1] + dtfm * f[3 * i + 1],
                   v2 = v[3 * i + 2] + dtfm * f[3 * i + 2];
      v[3 * i] = v0, v[3 * i + 1] = v1, v[3 * i + 2] = v2;
      if (POSITIONS) {
        x[3 * i] += dt * v0;
        x[3 * i + 1] += dt * v1;
        x[3 * i + 2] += dt * v2;
      }
      w[3 * i] += dtirotate * t[3 * i];
      w[3 * i + 1] += dtirotate * t[3 * i + 1];
      w[3 * i + 2] += dtirotate * t[3 * i + 2];
    }
  }
};

}    // namespace lmpflow

#endif    // LMPFLOW_FIX_NVE_SPHERE_H
