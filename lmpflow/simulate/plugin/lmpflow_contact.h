#ifndef LMPFLOW_CONTACT_H
#define LMPFLOW_CONTACT_H

// The contact law of lmpflow's plugin, shared by its styles: pair lmpflow/hooke evaluates it
// over the neighbour list, compute lmpflow/network through the pair's single(), both over the
// pair's flat neighbour entries (Entries), whose springs fix lmpflow/history carries.
//
// The model is the one lmpflow renders with pair granular,
//   pair_coeff * * hooke KN ETA_N tangential linear_history KT X_GAMMA_T MU damping velocity,
// evaluated without the per-contact dispatch of pair granular's sub-models, in two passes over
// the neighbour list: the contact law for every entry (vectorised), then the sums onto atoms:
//
//   delta = r_i + r_j - |x_ij|,  n = x_ij / |x_ij|,  v_r = v_i - v_j,  v_n = v_r . n
//   F_n   = k_n delta - eta_n v_n                                 (normal, constant viscosity)
//   v_t   = v_r - v_n n - (l_i w_i + l_j w_j) x n                  (relative tangential velocity)
//   xi   <- rot_n(xi) + v_t dt                        (spring, rotated into the tangent plane)
//   F_t   = -k_t xi - gamma_t v_t,  gamma_t = x_gamma_t eta_n
//   |F_t| > mu |F_n|:  F_t <- mu |F_n| F_t / |F_t|,  xi <- -(F_t + gamma_t v_t) / k_t
//   F_i  += F_n n + F_t,  T_i += -(r_i - delta/2) n x F_t,  T_j += -(r_j - delta/2) n x F_t
//
// The spin's lever l in the contact velocity (pair_style lmpflow/hooke ... lever CHOICE):
//   radius (the default, LAMMPS's pair granular):  l_i = r_i, l_j = r_j
//   contact_point (MercuryDPM's):                   l_i = r_i - delta/2, l_j = r_j - delta/2
// The torque's arm is r - delta/2 in both (as pair granular's dist_to_contact). With
// contact_point both spheres' velocities are taken at the one contact point, as MercuryDPM does
// (BaseParticle.cc:705 c = x_P - (r_P - delta/2) n; BaseInteractable.cc:375-378 the velocity at
// c; DPMBase.cc:3154-3160 the torque (x - c) x F): lever and arm agree, so a rigid motion of a
// pair or a sphere rolling on another does not slip, and the contact force's power on the pair
// is F_n v_n + F_t . v_t. With radius a rolling contact slips by (delta/2)(w_i + w_j) x n. The
// radius lever is evaluated as r - 0 delta, which is r exactly: its forces are unchanged.
//
// The floating-point operations are those of pair granular in the same order, but for the length
// ratio of the spring's rotation (one square root, where pair granular takes two): forces agree
// with the wheel's pair granular to roundoff, bitwise on a first step (lmpflow's
// tests/test_plugin.py).

#include "atom.h"
#include "error.h"
#include "lmptype.h"
#include "neigh_list.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace lmpflow {
using namespace LAMMPS_NS;

constexpr double EPS_FRAME = 1e-10;   // rotate xi only when its normal part matters

inline double dot3(const double *a, const double *b)
{
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
inline double len3(const double *a) { return std::sqrt(dot3(a, a)); }

struct Model {
  double kn, eta_n, kt, gamma_t, mu;
  double lever;    // l = r - lever delta: 0 (radius) or 0.5 (contact_point)
};

// One touching pair: dx = x_i - x_j, rsq = |dx|^2 < (r_i + r_j)^2. Returns delta and gives the
// force on i (fpair), the unscaled torque direction -(n x F_t) (tdir), F_n (fn) and F_t (ft);
// advances the spring h (UPDATE) and caps it (always, as pair granular). Every branch of pair
// granular is a select of the same values here, so that a loop of it vectorises, and the
// floating-point operations are pair granular's in its order (but the rotation's length ratio).
template <bool TANGENTIAL, bool UPDATE>
inline __attribute__((always_inline)) double
contact_law(const Model &m, const double *dx, double rsq, double ri, double rj, const double *vi,
            const double *vj, const double *wi, const double *wj, double dt, double *h,
            double *fpair, double *tdir, double &fn, double *ft)
{
  const double r = std::sqrt(rsq);
  const double rinv = 1.0 / r;
  const double delta = ri + rj - r;
  const double nx[3] = {dx[0] * rinv, dx[1] * rinv, dx[2] * rinv};
  const double vr[3] = {vi[0] - vj[0], vi[1] - vj[1], vi[2] - vj[2]};
  const double vnnr = dot3(vr, nx);
  const double fntot = m.kn * delta + -m.eta_n * vnnr;
  fn = fntot;
  for (int k = 0; k < 3; k++) fpair[k] = fntot * nx[k];
  if (!TANGENTIAL) {
    for (int k = 0; k < 3; k++) tdir[k] = ft[k] = 0.0;
    return delta;
  }

  const double vt[3] = {vr[0] - vnnr * nx[0], vr[1] - vnnr * nx[1], vr[2] - vnnr * nx[2]};
  const double li = ri - m.lever * delta, lj = rj - m.lever * delta;    // = r_i, r_j if radius
  const double wr[3] = {li * wi[0] + lj * wj[0], li * wi[1] + lj * wj[1],
                        li * wi[2] + lj * wj[2]};
  const double vtr[3] = {vt[0] - (wr[1] * nx[2] - wr[2] * nx[1]),
                         vt[1] - (wr[2] * nx[0] - wr[0] * nx[2]),
                         vt[2] - (wr[0] * nx[1] - wr[1] * nx[0])};
  const double fscrit = std::fabs(fntot) * m.mu;
  if (UPDATE) {
    // rotate h into the tangent plane keeping its length, when its normal part matters
    const double rsht = dot3(h, nx);
    const bool rotate = std::fabs(rsht) * m.kt > EPS_FRAME * fscrit;
    // |h| / |p| as one square root of the squared lengths' ratio (pair granular takes two
    // square roots: the same to an ulp, and a square root less per entry); capped where |p| is
    // 1e-150 |h| or less (a spring along the normal: its projection is roundoff either way)
    const double shrmag2 = dot3(h, h);
    const double p[3] = {h[0] - rsht * nx[0], h[1] - rsht * nx[1], h[2] - rsht * nx[2]};
    const double prjmag2 = dot3(p, p);
    const double ratio = std::sqrt(std::min(shrmag2 / prjmag2, 1e300));    // used if |p| > 0
    const double s = prjmag2 > 0 ? ratio : 0.0;
    for (int k = 0; k < 3; k++) h[k] = (rotate ? p[k] * s : h[k]) + dt * vtr[k];
  }
  const double fdamp[3] = {-m.gamma_t * vtr[0], -m.gamma_t * vtr[1], -m.gamma_t * vtr[2]};
  double fs[3] = {-m.kt * h[0] + fdamp[0], -m.kt * h[1] + fdamp[1], -m.kt * h[2] + fdamp[2]};
  // Coulomb: |F_t| <= mu |F_n|, the spring set back to what the capped force needs
  const double magfs = len3(fs);
  const bool slide = magfs > fscrit;
  const bool spring = dot3(h, h) != 0.0;
  const bool capped_spring = slide & spring;
  const double sc = fscrit / magfs;
  const double back = -1.0 / m.kt;
  for (int k = 0; k < 3; k++) {
    const double capped = fs[k] * sc;
    const double reset = (capped - fdamp[k]) * back;
    const double held = spring ? capped : 0.0;
    h[k] = capped_spring ? reset : h[k];
    fs[k] = slide ? held : fs[k];
    fpair[k] += fs[k];
    ft[k] = fs[k];
  }
  tdir[0] = -(nx[1] * fs[2] - nx[2] * fs[1]);
  tdir[1] = -(nx[2] * fs[0] - nx[0] * fs[2]);
  tdir[2] = -(nx[0] * fs[1] - nx[1] * fs[0]);
  return delta;
}

// LAMMPS's rule for the one copy of a pair with a ghost j that newton on lists (and compute
// pair/local evaluates with newton off): by the parity of the tags, else (i's own image) by
// position
inline bool newton_keeps(tagint itag, tagint jtag, const double *xi, const double *xj)
{
  if (itag > jtag) return (itag + jtag) % 2 != 0;
  if (itag < jtag) return (itag + jtag) % 2 != 1;
  if (xj[2] != xi[2]) return xj[2] > xi[2];
  if (xj[1] != xi[1]) return xj[1] > xi[1];
  return xj[0] >= xi[0];
}

// The neighbour list as flat entries e: owned atom pi[e], neighbour pj[e] (its position) and
// po[e], the atom that carries j's velocity, spin and reaction: j itself, or in images mode
// atom->map(tag j): the owned sphere that the ghost j images (po < nlocal: the reaction is this
// process's to apply), else the first copy of j on this process (owned elsewhere: no reaction).
// Atom i's entries are first[i] .. first[i] + count[i].
struct Entries {
  std::vector<int> pi, pj, po;
  std::vector<bigint> first;
  std::vector<int> count;
  NeighList *from = nullptr;    // the list they were read from
  bool images = false;

  void build(NeighList *list, Atom *atom, Error *error)
  {
    const int nlocal = atom->nlocal;
    const tagint *tag = atom->tag;
    double **x = atom->x;
    pi.clear();
    pj.clear();
    po.clear();
    first.assign(nlocal, 0);
    count.assign(nlocal, 0);
    for (int ii = 0; ii < list->inum; ii++) {
      const int i = list->ilist[ii];
      const int *jlist = list->firstneigh[i];
      first[i] = static_cast<bigint>(pi.size());
      for (int jj = 0; jj < list->numneigh[i]; jj++) {
        const int j = jlist[jj] & NEIGHMASK;
        int o = j;
        if (images && j >= nlocal) {
          const int first_copy = atom->map(tag[j]);
          if (first_copy < 0)
            error->one(FLERR, "pair lmpflow/hooke images: ghost of atom {} is not in the atom "
                       "map", tag[j]);
          if (first_copy < nlocal && !newton_keeps(tag[i], tag[j], x[i], x[j])) continue;
          o = first_copy;
        }
        pi.push_back(i);
        pj.push_back(j);
        po.push_back(o);
      }
      count[i] = static_cast<int>(pi.size() - first[i]);
    }
    from = list;
  }
};

}    // namespace lmpflow

#endif    // LMPFLOW_CONTACT_H
