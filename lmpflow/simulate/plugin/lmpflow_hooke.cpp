// lmpflow/hooke: lmpflow's contact model as one specialised LAMMPS pair style (a plugin).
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
//
// The tangential springs xi live in the neighbour-list order while atoms stay put and in per-atom
// partner lists (tag of the partner and xi as seen from this atom) across re-neighbouring, atom
// migration, sorting and restart files. FixContactHistory moves them between the two.
// With mu = 0 there is no tangential force and no history is kept at all.
//
// pair_style lmpflow/hooke images (newton off for pairs): a ghost that is a periodic image of a
// sphere this process owns is read from that owned copy (velocity, spin) and the contact's
// reaction is put on it, so that no force is summed back. LAMMPS's newton-off list holds such a
// pair twice (i with j's image, j with i's); the entry LAMMPS's newton-on rule keeps (by the
// tags, as compute pair/local) is evaluated, so each contact is computed once. A ghost of a
// sphere owned elsewhere is evaluated as with newton off (by both processes, each for its own
// sphere), with the velocity and spin of its first copy on this process. With comm_modify vel
// no, LAMMPS sends the ghosts their positions only, and the pair sends velocities and spins
// itself, in the exchanges with other processes only (none on one process): the first copy of
// a sphere owned elsewhere always arrives from another process.
//
// compute lmpflow/network: a sample's contact statistics (z, z*, rattlers, E_n, E_t, max
// overlap) from the pair's entries, for lmpflow's driver (see the class).

#include "atom.h"
#include "comm.h"
#include "compute.h"
#include "domain.h"
#include "error.h"
#include "fix.h"
#include "force.h"
#include "input.h"
#include "memory.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "output.h"
#include "pair.h"
#include "update.h"
#include "utils.h"
#include "variable.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

using namespace LAMMPS_NS;

namespace {
constexpr int MAXPARTNER = 64;        // contacts one sphere can keep history for
constexpr int PARTNER_SIZE = 4;       // tag + xi[3] per partner
constexpr double EPS_FRAME = 1e-10;   // rotate xi only when its normal part matters
const char *const HISTORY_ID = "LMPFLOW_CONTACT_HISTORY";
const char *const HISTORY_STYLE = "lmpflow/history";
const char *const NVE_STYLE = "lmpflow/nve/sphere";
const char *const NETWORK_STYLE = "lmpflow/network";
const char *const SAMPLE_STYLE = "lmpflow/sample";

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

// per-atom arrays (contiguous, 3 per atom) and the time step
struct Atoms {
  const double *x, *v, *omega, *radius;
  double dt;
};

// pass 1's outputs per neighbour entry, by component: touching (1 or 0), the force on i, the
// torques on i and on j
constexpr int NOUT = 10;
struct Out {
  double *base;
  bigint n;
  double *touch() const { return base; }
  double *fx() const { return base + n; }
  double *fy() const { return base + 2 * n; }
  double *fz() const { return base + 3 * n; }
  double *tix() const { return base + 4 * n; }
  double *tiy() const { return base + 5 * n; }
  double *tiz() const { return base + 6 * n; }
  double *tjx() const { return base + 7 * n; }
  double *tjy() const { return base + 8 * n; }
  double *tjz() const { return base + 9 * n; }
};

// pass 1 over the flat neighbour list: no entry writes what another reads, so it vectorises
// (gathers of the atoms' data; an entry out of contact gets touch = 0, zero force and torques
// and a zero spring). The plugin is built with -march=native: AVX-512 where the CPU has it.
template <bool TANGENTIAL, bool UPDATE>
inline __attribute__((always_inline)) void
contacts(const Model &m, const Atoms &a, bigint n, const int *__restrict pi,
         const int *__restrict pj, const int *__restrict po, double *const *h, const Out &o)
{
  double *__restrict hx = h[0], *__restrict hy = h[1], *__restrict hz = h[2];
  double *__restrict touch = o.touch(), *__restrict fx = o.fx(), *__restrict fy = o.fy(),
                     *__restrict fz = o.fz(), *__restrict tix = o.tix(), *__restrict tiy = o.tiy(),
                     *__restrict tiz = o.tiz(), *__restrict tjx = o.tjx(),
                     *__restrict tjy = o.tjy(), *__restrict tjz = o.tjz();
  const double *__restrict x = a.x, *__restrict v = a.v, *__restrict w = a.omega,
                           *__restrict rad = a.radius;
#pragma GCC ivdep
  for (bigint e = 0; e < n; e++) {
    const int i = pi[e], j = pj[e], k = po[e];    // k: j's velocity, spin (and radius)
    const double dx[3] = {x[3 * i] - x[3 * j], x[3 * i + 1] - x[3 * j + 1],
                          x[3 * i + 2] - x[3 * j + 2]};
    const double rsq = dot3(dx, dx);
    const double ri = rad[i], rj = rad[k];
    const bool touching = rsq < (ri + rj) * (ri + rj);
    const double vi[3] = {v[3 * i], v[3 * i + 1], v[3 * i + 2]};
    const double vj[3] = {v[3 * k], v[3 * k + 1], v[3 * k + 2]};
    double hh[3] = {0.0, 0.0, 0.0}, fpair[3], tdir[3], ft[3], fn;
    double delta;
    if (TANGENTIAL) {
      const double wi[3] = {w[3 * i], w[3 * i + 1], w[3 * i + 2]};
      const double wj[3] = {w[3 * k], w[3 * k + 1], w[3 * k + 2]};
      hh[0] = hx[e], hh[1] = hy[e], hh[2] = hz[e];
      delta = contact_law<true, UPDATE>(m, dx, rsq, ri, rj, vi, vj, wi, wj, a.dt, hh, fpair,
                                        tdir, fn, ft);
      const double di = ri - 0.5 * delta, dj = rj - 0.5 * delta;
      tix[e] = touching ? tdir[0] * di : 0.0;
      tiy[e] = touching ? tdir[1] * di : 0.0;
      tiz[e] = touching ? tdir[2] * di : 0.0;
      tjx[e] = touching ? tdir[0] * dj : 0.0;
      tjy[e] = touching ? tdir[1] * dj : 0.0;
      tjz[e] = touching ? tdir[2] * dj : 0.0;
      hx[e] = touching ? hh[0] : 0.0;
      hy[e] = touching ? hh[1] : 0.0;
      hz[e] = touching ? hh[2] : 0.0;
    } else {
      delta = contact_law<false, false>(m, dx, rsq, ri, rj, vi, vj, vi, vj, a.dt, hh, fpair,
                                        tdir, fn, ft);
    }
    (void) delta;
    touch[e] = touching ? 1.0 : 0.0;
    fx[e] = touching ? fpair[0] : 0.0;
    fy[e] = touching ? fpair[1] : 0.0;
    fz[e] = touching ? fpair[2] : 0.0;
  }
}

}    // namespace

/* ---------------------------------------------------------------------------------------------
   FixContactHistory: tangential springs of every contact, per neighbour entry and per atom
--------------------------------------------------------------------------------------------- */

class FixContactHistory : public Fix {
 public:
  NeighList *list = nullptr;    // the pair's list (set by the pair's init_list)
  Entries *entries = nullptr;   // the pair's flat entries (set by the pair's init_style)
  std::vector<double> hx, hy, hz;  // xi per flat entry e, by component
  bool entries_newer = false;   // entries hold updates the per-atom lists do not have yet

  FixContactHistory(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
  {
    if (narg != 3) error->all(FLERR, "Illegal fix {} command: no arguments allowed", HISTORY_STYLE);
    restart_peratom = 1;
    create_attribute = 1;
    maxexchange = 1 + PARTNER_SIZE * MAXPARTNER;
    comm_reverse = 1 + PARTNER_SIZE * MAXPARTNER;
    FixContactHistory::grow_arrays(atom->nmax);
    atom->add_callback(Atom::GROW);
    atom->add_callback(Atom::RESTART);
    for (int i = 0; i < atom->nmax; i++) npartner[i] = 0;
  }

  ~FixContactHistory() override
  {
    atom->delete_callback(id, Atom::GROW);
    atom->delete_callback(id, Atom::RESTART);
    memory->destroy(npartner);
    memory->destroy(partner);
    memory->destroy(xi);
  }

  int setmask() override
  {
    return FixConst::PRE_EXCHANGE | FixConst::POST_NEIGHBOR | FixConst::POST_RUN;
  }

  void init() override
  {
    if (update->whichflag == 2)
      error->all(FLERR, "pair lmpflow/hooke: minimize is not supported (the springs are carried "
                        "across re-neighbouring in dynamics runs only); use pair granular");
    if (output->restart_flag)
      error->all(FLERR, "pair lmpflow/hooke: periodic restart output during a run is not "
                        "supported; write_restart between runs keeps the contact history");
  }

  // entries -> per-atom lists, before atoms move (and at the end of every run)
  void setup_pre_exchange() override { pre_exchange(); }
  void post_run() override { pre_exchange(); }
  void pre_exchange() override
  {
    if (!entries_newer || !list || !entries) return;
    const int nlocal = atom->nlocal;
    const int nall = nlocal + atom->nghost;
    const int newton = force->newton_pair;
    tagint *tag = atom->tag;
    for (int i = 0; i < nall; i++) npartner[i] = 0;
    const std::vector<int> &pi = entries->pi, &pj = entries->pj, &po = entries->po;
    for (size_t e = 0; e < pi.size(); e++) {
      const double h[3] = {hx[e], hy[e], hz[e]};
      if (h[0] == 0.0 && h[1] == 0.0 && h[2] == 0.0) continue;
      add(pi[e], tag[pj[e]], h, 1.0);
      if (newton || po[e] < nlocal) add(po[e], tag[pi[e]], h, -1.0);
    }
    // with newton on, the partner lists built on ghosts belong to their owners
    if (newton) comm->reverse_comm(this);
    entries_newer = false;
  }

  // per-atom lists -> entries, after every neighbour-list build
  void setup_post_neighbor() override { post_neighbor(); }
  void post_neighbor() override
  {
    if (!list || !entries) return;
    tagint *tag = atom->tag;
    entries->build(list, atom, error);    // the pair evaluates these entries, in this order
    const size_t total = entries->pi.size();
    hx.assign(total, 0.0);
    hy.assign(total, 0.0);
    hz.assign(total, 0.0);
    for (size_t e = 0; e < total; e++) {
      const int i = entries->pi[e];
      const int np = npartner[i];
      if (np == 0) continue;
      const tagint tj = tag[entries->pj[e]];
      for (int k = 0; k < np; k++) {
        if (partner[i][k] != tj) continue;
        hx[e] = xi[i][3 * k];
        hy[e] = xi[i][3 * k + 1];
        hz[e] = xi[i][3 * k + 2];
        break;
      }
    }
    entries_newer = true;
  }

  // xi of the pair (i, j) as seen from i (zero if not in contact): between runs from i's partner
  // list (current even after atoms moved), inside a run from the neighbour entries
  void pair_history(int i, int j, double *h) const
  {
    h[0] = h[1] = h[2] = 0.0;
    if (!entries_newer) {
      const tagint tj = atom->tag[j];
      for (int k = 0; k < npartner[i]; k++)
        if (partner[i][k] == tj) {
          std::memcpy(h, &xi[i][3 * k], 3 * sizeof(double));
          return;
        }
      return;
    }
    if (!entries || hx.size() != entries->pi.size()) return;
    const int nfirst = static_cast<int>(entries->first.size());
    if (i < nfirst)
      for (bigint e = entries->first[i]; e < entries->first[i] + entries->count[i]; e++)
        if (entries->pj[e] == j) {
          h[0] = hx[e], h[1] = hy[e], h[2] = hz[e];
          return;
        }
    if (j >= atom->nlocal || j >= nfirst) return;
    for (bigint e = entries->first[j]; e < entries->first[j] + entries->count[j]; e++)
      if (entries->pj[e] == i) {
        h[0] = -hx[e], h[1] = -hy[e], h[2] = -hz[e];
        return;
      }
  }

  // ---- per-atom storage: growth, copies, migration, reverse communication, restart files ----

  void grow_arrays(int nmax) override
  {
    memory->grow(npartner, nmax, "lmpflow/history:npartner");
    memory->grow(partner, nmax, MAXPARTNER, "lmpflow/history:partner");
    memory->grow(xi, nmax, 3 * MAXPARTNER, "lmpflow/history:xi");
  }

  void copy_arrays(int i, int j, int /*delflag*/) override
  {
    npartner[j] = npartner[i];
    for (int k = 0; k < npartner[i]; k++) partner[j][k] = partner[i][k];
    std::memcpy(xi[j], xi[i], 3 * npartner[i] * sizeof(double));
  }

  void set_arrays(int i) override { npartner[i] = 0; }

  int pack_exchange(int i, double *buf) override { return pack(i, buf); }
  int unpack_exchange(int nlocal, double *buf) override { return unpack(nlocal, buf); }

  int pack_reverse_comm(int n, int first_atom, double *buf) override
  {
    int m = 0;
    for (int i = first_atom; i < first_atom + n; i++) m += pack(i, buf + m);
    return m;
  }

  void unpack_reverse_comm(int n, int *atoms, double *buf) override
  {
    int m = 0;
    for (int a = 0; a < n; a++) {
      const int j = atoms[a];
      const int np = static_cast<int>(buf[m++]);
      for (int k = 0; k < np; k++, m += PARTNER_SIZE)
        add(j, static_cast<tagint>(ubuf(buf[m]).i), buf + m + 1, 1.0);
    }
  }

  int pack_restart(int i, double *buf) override
  {
    buf[0] = size_restart(i);
    return 1 + pack(i, buf + 1);
  }

  void unpack_restart(int nlocal, int nth) override
  {
    double **extra = atom->extra;
    int m = 0;
    for (int k = 0; k < nth; k++) m += static_cast<int>(extra[nlocal][m]);
    unpack(nlocal, &extra[nlocal][m + 1]);
  }

  int size_restart(int i) override { return 2 + PARTNER_SIZE * npartner[i]; }
  int maxsize_restart() override { return 2 + PARTNER_SIZE * MAXPARTNER; }

  double memory_usage() override
  {
    return static_cast<double>(atom->nmax) * (1 + MAXPARTNER) * sizeof(int) +
        static_cast<double>(atom->nmax) * 3 * MAXPARTNER * sizeof(double) +
        static_cast<double>(3 * hx.size()) * sizeof(double);
  }

 private:
  int *npartner = nullptr;     // partners of atom i
  tagint **partner = nullptr;  // their tags
  double **xi = nullptr;       // xi[i][3k..3k+2]: spring of contact k as seen from atom i

  void add(int i, tagint t, const double *h, double sign)
  {
    const int k = npartner[i];
    if (k >= MAXPARTNER)
      error->one(FLERR, "pair lmpflow/hooke: atom {} has more than {} contacts with history",
                 atom->tag[i], MAXPARTNER);
    partner[i][k] = t;
    xi[i][3 * k] = sign * h[0];
    xi[i][3 * k + 1] = sign * h[1];
    xi[i][3 * k + 2] = sign * h[2];
    npartner[i] = k + 1;
  }

  int pack(int i, double *buf) const
  {
    int m = 0;
    buf[m++] = npartner[i];
    for (int k = 0; k < npartner[i]; k++) {
      buf[m++] = ubuf(partner[i][k]).d;
      buf[m++] = xi[i][3 * k];
      buf[m++] = xi[i][3 * k + 1];
      buf[m++] = xi[i][3 * k + 2];
    }
    return m;
  }

  int unpack(int i, const double *buf)
  {
    int m = 0;
    npartner[i] = static_cast<int>(buf[m++]);
    for (int k = 0; k < npartner[i]; k++) {
      partner[i][k] = static_cast<tagint>(ubuf(buf[m++]).i);
      xi[i][3 * k] = buf[m++];
      xi[i][3 * k + 1] = buf[m++];
      xi[i][3 * k + 2] = buf[m++];
    }
    return m;
  }
};

/* ---------------------------------------------------------------------------------------------
   PairLmpflowHooke
--------------------------------------------------------------------------------------------- */

class PairLmpflowHooke : public Pair {
 public:
  explicit PairLmpflowHooke(LAMMPS *lmp) : Pair(lmp)
  {
    single_enable = 1;
    restartinfo = 0;    // lmpflow re-issues the model after read_restart
    one_coeff = 1;
    finitecutflag = 1;
    single_extra = 17;  // p1-p12 as pair granular, p13-p17 lmpflow's (see single())
    svector = new double[single_extra];
  }

  ~PairLmpflowHooke() override
  {
    delete[] svector;
    if (history && modify && modify->get_fix_by_id(HISTORY_ID) == history) {
      history->list = nullptr;
      history->entries = nullptr;    // they were this pair's
    }
    if (allocated) {
      memory->destroy(setflag);
      memory->destroy(cutsq);
    }
  }

  // pair_style lmpflow/hooke [images] [lever radius|contact_point]
  void settings(int narg, char **arg) override
  {
    bool images = false, ok = true;
    double l = 0.0;
    for (int k = 0; k < narg && ok; k++) {
      if (std::strcmp(arg[k], "images") == 0 && !images) {
        images = true;
      } else if (std::strcmp(arg[k], "lever") == 0 && k + 1 < narg) {
        k++;
        if (std::strcmp(arg[k], "radius") == 0) l = 0.0;
        else if (std::strcmp(arg[k], "contact_point") == 0) l = 0.5;
        else ok = false;
      } else {
        ok = false;
      }
    }
    if (!ok)
      error->all(FLERR, "pair_style lmpflow/hooke takes [images] [lever radius|contact_point]:"
                 " got '{}'", utils::join_words(std::vector<std::string>(arg, arg + narg), " "));
    entries.images = images;
    lever = l;
  }

  // pair_coeff * * KN ETA_N KT X_GAMMA_T MU
  void coeff(int narg, char **arg) override
  {
    if (narg != 7)
      error->all(FLERR, "pair_coeff * * KN ETA_N KT X_GAMMA_T MU for pair lmpflow/hooke: "
                        "got {} values, need 5", narg - 2);
    if (!allocated) allocate();
    const char *names[5] = {"KN", "ETA_N", "KT", "X_GAMMA_T", "MU"};
    double c[5];
    for (int k = 0; k < 5; k++) {
      c[k] = utils::numeric(FLERR, arg[k + 2], false, lmp);
      if (c[k] < 0.0 || !std::isfinite(c[k]))
        error->all(FLERR, "pair lmpflow/hooke: {} = {} must be finite and >= 0", names[k],
                   arg[k + 2]);
    }
    if (c[0] <= 0.0) error->all(FLERR, "pair lmpflow/hooke: KN = {} must be > 0", arg[2]);
    if (c[4] > 0.0 && c[2] <= 0.0)
      error->all(FLERR, "pair lmpflow/hooke: KT = {} must be > 0 when MU = {} > 0", arg[4], arg[6]);
    kn = c[0];
    eta_n = c[1];
    kt = c[2];
    gamma_t = c[3] * c[1];
    mu = c[4];
    for (int i = 1; i <= atom->ntypes; i++)
      for (int j = i; j <= atom->ntypes; j++) setflag[i][j] = 1;
  }

  void init_style() override
  {
    if (!atom->radius_flag || !atom->omega_flag || !atom->torque_flag)
      error->all(FLERR, "pair lmpflow/hooke needs atom_style sphere");
    // images mode with vel no on several processes: the pair sends velocities and spins itself
    own_velocities = entries.images && !comm->ghost_velocity && comm->nprocs > 1;
    comm_forward = own_velocities ? 6 : 0;
    // the reverse probe (one double per ghost): LAMMPS sizes its buffers for it under newton
    // off (lmpflow's decks: newton off off) only from comm_reverse_off
    comm_reverse = comm_reverse_off = own_velocities ? 1 : 0;
    swap_self.clear();
    if (entries.images) {
      if (own_velocities && comm->style != Comm::BRICK)
        error->all(FLERR, "pair_style lmpflow/hooke images with comm_modify vel no on {} "
                   "processes needs comm_style brick (it sends the ghosts' velocities in the "
                   "brick's exchanges with other processes); use comm_modify vel yes",
                   comm->nprocs);
      if (force->newton_pair)
        error->all(FLERR, "pair_style lmpflow/hooke images needs newton off for pairs (it "
                   "applies each contact to both spheres itself): newton off on");
      if (atom->map_style == Atom::MAP_NONE)
        error->all(FLERR, "pair_style lmpflow/hooke images needs an atom map (atom_modify map "
                   "array)");
      if (force->newton_bond && comm->me == 0)
        error->warning(FLERR, "pair_style lmpflow/hooke images: newton on for bonds (set when "
                       "the box was made, or kept from a restart file) sums the ghosts' zero "
                       "forces back every step; newton off off before the box avoids it");
    } else if (!comm->ghost_velocity) {
      error->all(FLERR, "pair lmpflow/hooke needs comm_modify vel yes (or pair_style "
                 "lmpflow/hooke images on one process)");
    }
    // images: forces are put on owned spheres, so the virial is summed per contact, not as
    // sum(x f) over owned and ghost atoms
    no_virial_fdotr_compute = entries.images ? 1 : 0;
    neighbor->add_request(this, NeighConst::REQ_SIZE);

    double rmax = 0.0;
    for (int i = 0; i < atom->nlocal; i++) rmax = std::max(rmax, atom->radius[i]);
    MPI_Allreduce(&rmax, &maxrad, 1, MPI_DOUBLE, MPI_MAX, world);

    history = nullptr;
    if (mu > 0.0) {
      history = dynamic_cast<FixContactHistory *>(modify->get_fix_by_id(HISTORY_ID));
      if (!history)
        history = dynamic_cast<FixContactHistory *>(
            modify->add_fix(std::string(HISTORY_ID) + " all " + HISTORY_STYLE));
      if (!history)
        error->all(FLERR, "pair lmpflow/hooke: fix {} is not {}", HISTORY_ID, HISTORY_STYLE);
      history->entries = &entries;
    }
  }

  void init_list(int id, NeighList *ptr) override
  {
    Pair::init_list(id, ptr);
    if (history) history->list = ptr;
    entries.from = nullptr;    // a new list (or the same address reused): read it again
  }

  double init_one(int, int) override { return 2.0 * maxrad; }

  void compute(int eflag, int vflag) override
  {
    ev_init(eflag, vflag);
    computed_at = update->ntimestep;
    computed_nall = atom->nlocal + atom->nghost;
    // with history, its fix reads every list built (post_neighbor) with the springs; without,
    // a list built this step (ago = 0: Verlet's setup resets neighbor->ncalls, so a count of
    // builds would miss the re-sorted list of a run's setup) is read again here
    if (!history && (neighbor->ago == 0 || list != entries.from)) entries.build(list, atom, error);
    if (entries.images && domain->deform_vremap)
      error->all(FLERR, "pair_style lmpflow/hooke images needs fix deform remap x (or none): "
                 "with remap v a ghost's velocity differs from its sphere's");
    if (list != entries.from || (history && history->hx.size() != entries.pi.size()))
      error->one(FLERR, "pair lmpflow/hooke: {} neighbour entries but {} springs (internal "
                 "error: the entries were not re-read after a neighbour-list build)",
                 entries.pi.size(), history ? history->hx.size() : 0);
    if (own_velocities) send_velocities();    // after the check: it reads the entries
    const std::vector<int> &pi = entries.pi, &pj = entries.pj, &po = entries.po;

    const int nlocal = atom->nlocal;
    const int newton_pair = force->newton_pair;
    const bool advance = update->setupflag == 0;    // the springs move (not in setup)
    const bool tangential = history != nullptr;
    if (tangential && advance) history->entries_newer = true;

    // pass 1, vectorised: every neighbour entry's force, torques and spring
    const bigint n = static_cast<bigint>(pi.size());
    buf.resize(NOUT * n);
    Out o{buf.data(), n};
    const Model m{kn, eta_n, kt, gamma_t, mu, lever};
    const Atoms a{atom->x[0], atom->v[0], atom->omega[0], atom->radius, update->dt};
    double *h[3] = {nullptr, nullptr, nullptr};
    if (tangential) h[0] = history->hx.data(), h[1] = history->hy.data(), h[2] = history->hz.data();
    if (!tangential) contacts<false, false>(m, a, n, pi.data(), pj.data(), po.data(), h, o);
    else if (advance) contacts<true, true>(m, a, n, pi.data(), pj.data(), po.data(), h, o);
    else contacts<true, false>(m, a, n, pi.data(), pj.data(), po.data(), h, o);

    // pass 2, in the order of the neighbour list: sums onto the atoms (an entry out of contact
    // adds zeros, which is cheaper than a branch that mispredicts); the reaction goes onto po
    // (j, or in images mode the owned copy) with newton on, or where this process owns it
    if (tangential) sum_onto_atoms<true>(o, n, nlocal, newton_pair);
    else sum_onto_atoms<false>(o, n, nlocal, newton_pair);
    if (evflag) {    // images: a pair with an owned copy is tallied whole, onto that copy
      double **x = atom->x;
      for (bigint e = 0; e < n; e++) {
        if (o.touch()[e] == 0.0) continue;
        const int i = pi[e], j = pj[e], k = po[e];
        const bool whole = entries.images && k < nlocal;
        ev_tally_xyz(i, whole ? k : j, nlocal, whole ? 1 : newton_pair, 0.0, 0.0, o.fx()[e],
                     o.fy()[e], o.fz()[e], x[i][0] - x[j][0], x[i][1] - x[j][1],
                     x[i][2] - x[j][2]);
      }
    }
    if (vflag_fdotr) virial_fdotr_compute();
  }

  // images mode, vel no, several processes: the ghosts' velocities and spins, in the brick's
  // swaps with other processes only, and only those of the ghosts an entry reads. Both are
  // found at every neighbour-list build (the swaps are rebuilt with the ghosts):
  //   forward, each swap sends its sender's rank: a swap within this process gets its own;
  //   reverse (the swaps backwards), each receiver sends the sender which of the swap's ghosts
  //   it reads (the first copy of a sphere owned elsewhere that an entry names, or that a
  //   later swap forwards: marked by then, as the sweep runs backwards).
  // The first copy of a sphere owned elsewhere arrives from another process (a swap within
  // this process only copies what it has), and atom->map gives every ghost its owned sphere or
  // that copy: the other copies are not sent, and nothing reads them.
  void send_velocities()
  {
    if (neighbor->ago == 0 || swap_self.empty()) {
      const int nall = atom->nlocal + atom->nghost;
      needed.assign(nall, 0);
      for (const int k : entries.po) needed[k] = 1;
      swap_self.clear();
      probe_sent.clear();
      send_from.clear();
      recv_into.clear();
      probing = FORWARD;
      comm_call = 0;
      comm->forward_comm(this);
      send_from.resize(swap_self.size());
      recv_into.resize(swap_self.size());
      probing = NEEDED;
      comm_call = static_cast<int>(swap_self.size()) - 1;
      comm->reverse_comm(this);
      probing = NONE;
    }
    comm_call = 0;
    comm->forward_comm(this);
  }

  int pack_forward_comm(int n, int *list, double *buffer, int, int *) override
  {
    if (probing == FORWARD) {
      probe_sent.push_back(n);
      for (int a = 0; a < n; a++) buffer[a] = comm->me;
      return n;
    }
    if (comm_call >= static_cast<int>(swap_self.size()))
      error->one(FLERR, "pair lmpflow/hooke images: {} swaps probed, swap {} sent (internal "
                 "error: the swaps changed without a neighbour-list build)", swap_self.size(),
                 comm_call);
    const double *v = atom->v[0], *w = atom->omega[0];
    int m = 0;
    for (const int k : send_from[comm_call]) {
      for (int c = 0; c < 3; c++) buffer[m++] = v[3 * k + c];
      for (int c = 0; c < 3; c++) buffer[m++] = w[3 * k + c];
    }
    return m;
  }

  void unpack_forward_comm(int n, int, double *buffer) override
  {
    const int swap = comm_call++;
    if (probing == FORWARD) {
      swap_self.push_back(n > 0 ? static_cast<int>(buffer[0]) == comm->me : probe_sent[swap] == 0);
      return;
    }
    double *v = atom->v[0], *w = atom->omega[0];
    int m = 0;
    for (const int i : recv_into[swap]) {
      for (int c = 0; c < 3; c++) v[3 * i + c] = buffer[m++];
      for (int c = 0; c < 3; c++) w[3 * i + c] = buffer[m++];
    }
  }

  int pack_reverse_comm(int n, int first, double *buffer) override
  {
    if (probing != NEEDED || swap_self[comm_call]) return 0;
    std::vector<int> &into = recv_into[comm_call];
    for (int a = 0; a < n; a++) {
      buffer[a] = needed[first + a];
      if (needed[first + a]) into.push_back(first + a);
    }
    return n;
  }

  void unpack_reverse_comm(int n, int *list, double *buffer) override
  {
    const int swap = comm_call--;
    if (probing != NEEDED || swap_self[swap]) return;
    std::vector<int> &from = send_from[swap];
    for (int a = 0; a < n; a++) {
      if (buffer[a] == 0.0) continue;
      const int k = atom->map(atom->tag[list[a]]);    // owned, or received in an earlier swap
      from.push_back(k);
      needed[k] = 1;
    }
  }

  // the flat neighbour entries of the last force evaluation, and whether they belong to the
  // current neighbour list (compute lmpflow/network reads them)
  const Entries &flat_entries() const { return entries; }
  bool entries_current() const
  {
    return list != nullptr && entries.from == list && computed_at == update->ntimestep &&
        computed_nall == atom->nlocal + atom->nghost;
  }
  double normal_stiffness() const { return kn; }

  // per-contact outputs for compute pair/local: "force" = r * fforce = F_n (with damping);
  // as pair granular: p1-p3 = F_t on i, p4 = |F_t|, p10-p12 = x_i - x_j (p5-p9, rolling and
  // twisting, are zero); lmpflow's: p13 = 1/2 k_t |xi|^2 (the stored spring), p14, p15 = atom
  // ids of i and j, p16 = delta, p17 = smaller diameter. One compute gives all lmpflow samples.
  double single(int i, int j, int, int, double rsq, double, double, double &fforce) override
  {
    for (int k = 0; k < single_extra; k++) svector[k] = 0.0;
    fforce = 0.0;
    const double *radius = atom->radius;
    if (rsq >= (radius[i] + radius[j]) * (radius[i] + radius[j])) return 0.0;
    double **x = atom->x, **v = atom->v, **omega = atom->omega;
    const double dx[3] = {x[i][0] - x[j][0], x[i][1] - x[j][1], x[i][2] - x[j][2]};
    // images mode: a ghost is read from the sphere it images, or from the first copy of a
    // sphere owned elsewhere (the copies the pair sends velocities to)
    int k = j;
    if (entries.images && j >= atom->nlocal) {
      const int first_copy = atom->map(atom->tag[j]);    // owned, or this process's first copy
      if (first_copy >= 0) k = first_copy;
    }
    double h[3] = {0.0, 0.0, 0.0}, fpair[3], t[3], fn;
    if (history) history->pair_history(i, j, h);
    const Model m{kn, eta_n, kt, gamma_t, mu, lever};
    const double delta = history
        ? contact_law<true, false>(m, dx, rsq, radius[i], radius[j], v[i], v[k], omega[i],
                                   omega[k], update->dt, h, fpair, t, fn, svector)
        : contact_law<false, false>(m, dx, rsq, radius[i], radius[j], v[i], v[k], omega[i],
                                    omega[k], update->dt, h, fpair, t, fn, svector);
    fforce = fn / std::sqrt(rsq);
    svector[3] = len3(svector);
    svector[9] = dx[0];
    svector[10] = dx[1];
    svector[11] = dx[2];
    svector[12] = history ? 0.5 * kt * dot3(h, h) : 0.0;
    svector[13] = static_cast<double>(atom->tag[i]);
    svector[14] = static_cast<double>(atom->tag[j]);
    svector[15] = delta;
    svector[16] = 2.0 * std::min(radius[i], radius[j]);
    return 0.0;
  }

 private:
  double kn = 0.0, eta_n = 0.0, kt = 0.0, gamma_t = 0.0, mu = 0.0, maxrad = 0.0;
  double lever = 0.0;           // the spin's lever r - lever delta (settings: lever CHOICE)
  FixContactHistory *history = nullptr;
  Entries entries;              // the neighbour list, flat
  bool own_velocities = false;  // the pair sends the ghosts' velocities (send_velocities)
  enum { NONE, FORWARD, NEEDED } probing = NONE;    // the communications that find the swaps
  std::vector<char> swap_self;  // per swap: within this process (nothing to send)
  std::vector<int> probe_sent;  // per swap: atoms sent while probing
  std::vector<char> needed;     // per atom: an entry or a later swap reads its velocity
  std::vector<std::vector<int>> send_from, recv_into;    // per swap: the atoms sent, filled
  int comm_call = 0;            // swap of the communication under way
  bigint computed_at = -1;      // the step of the last force evaluation, and its atoms
  int computed_nall = -1;
  std::vector<double> buf;      // pass 1's outputs (Out)

  void allocate()
  {
    allocated = 1;
    const int n = atom->ntypes + 1;
    memory->create(setflag, n, n, "pair:setflag");
    memory->create(cutsq, n, n, "pair:cutsq");
    for (int i = 0; i < n; i++)
      for (int j = 0; j < n; j++) setflag[i][j] = 0;
  }

  template <bool TANGENTIAL>
  void sum_onto_atoms(const Out &o, bigint n, int nlocal, int newton_pair)
  {
    const std::vector<int> &pi = entries.pi, &pj = entries.pj, &po = entries.po;
    double *f = atom->f[0], *t = atom->torque[0];
    const double *fx = o.fx(), *fy = o.fy(), *fz = o.fz(), *tix = o.tix(), *tiy = o.tiy(),
                 *tiz = o.tiz(), *tjx = o.tjx(), *tjy = o.tjy(), *tjz = o.tjz();
    for (bigint e = 0; e < n; e++) {
      const int i = pi[e], j = po[e];
      f[3 * i] += fx[e];
      f[3 * i + 1] += fy[e];
      f[3 * i + 2] += fz[e];
      if (TANGENTIAL) {
        t[3 * i] += tix[e];
        t[3 * i + 1] += tiy[e];
        t[3 * i + 2] += tiz[e];
      }
      if (newton_pair || j < nlocal) {
        f[3 * j] -= fx[e];
        f[3 * j + 1] -= fy[e];
        f[3 * j + 2] -= fz[e];
        if (TANGENTIAL) {
          t[3 * j] += tjx[e];
          t[3 * j + 1] += tjy[e];
          t[3 * j + 2] += tjz[e];
        }
      }
    }
  }
};

/* ---------------------------------------------------------------------------------------------
   ComputeLmpflowNetwork: one sample's contact statistics, from the pair's own neighbour entries
   (no neighbour list of its own: compute pair/local invokes an occasional one at every call,
   and lmpflow's driver would then post-process its rows in Python):

     compute ID all lmpflow/network MIN_CONTACTS

   A global vector (lmpflow.post.contacts.network_stats computes the same from compute
   pair/local's rows and is the reference the plugin is tested against):
     1 N_c touching pairs            2 z = 2 N_c / N
     3 z* over the non-rattlers      4 rattlers: spheres with fewer than MIN_CONTACTS contacts
                                       among the remaining ones, removed until every sphere
                                       left has MIN_CONTACTS
     5, 6 z* with 2 and with 4       7 z* with 4 after one removal pass
     8 E_n = sum 1/2 k_n delta^2     9 E_t = sum 1/2 k_t |xi|^2
    10 max delta / d_min (smaller diameter of the pair)
   Each touching pair is counted once, with the copy compute pair/local keeps, and evaluated by
   the pair's single() as compute pair/local evaluates it. The iterated removal is the
   MIN_CONTACTS-core of the contact graph (unique), found with a queue. Valid right after the
   pair's force evaluation of this step (a run's end): refused otherwise.
--------------------------------------------------------------------------------------------- */

class ComputeLmpflowNetwork : public Compute {
 public:
  static constexpr int NSTAT = 10;

  ComputeLmpflowNetwork(LAMMPS *lmp, int narg, char **arg) : Compute(lmp, narg, arg)
  {
    if (narg != 4)
      error->all(FLERR, "compute {} takes MIN_CONTACTS: got {} values", NETWORK_STYLE, narg - 3);
    min_contacts = utils::inumeric(FLERR, arg[3], false, lmp);
    if (min_contacts < 1)
      error->all(FLERR, "compute {}: MIN_CONTACTS = {} must be >= 1", NETWORK_STYLE, arg[3]);
    vector_flag = 1;
    size_vector = NSTAT;
    extvector = 0;
    vector = new double[NSTAT]();
  }

  ~ComputeLmpflowNetwork() override { delete[] vector; }

  void init() override
  {
    if (igroup != 0) error->all(FLERR, "compute {} is for group all", NETWORK_STYLE);
    find_pair();
  }

  void compute_vector() override
  {
    find_pair();    // also when invoked before any run (no init yet)
    int stale = pair->entries_current() ? 0 : 1, any = 0;
    MPI_Allreduce(&stale, &any, 1, MPI_INT, MPI_MAX, world);
    if (any)
      error->all(FLERR, "compute {}: pair lmpflow/hooke has not evaluated the current neighbour "
                 "list at this step (invoke it right after a run, e.g. run 0)", NETWORK_STYLE);
    double local[3] = {0.0, 0.0, 0.0}, global[3];    // E_n, E_t, then max overlap
    touching();
    for (const Contact &c : mine) {
      local[0] += 0.5 * pair->normal_stiffness() * c.delta * c.delta;
      local[1] += c.et;
      local[2] = std::max(local[2], c.delta / c.dmin);
    }
    MPI_Allreduce(local, global, 2, MPI_DOUBLE, MPI_SUM, world);
    MPI_Allreduce(&local[2], &global[2], 1, MPI_DOUBLE, MPI_MAX, world);
    gather_tags();
    graph();
    const double n = static_cast<double>(natoms);
    const bigint nc = static_cast<bigint>(ends.size() / 2);
    vector[0] = static_cast<double>(nc);
    vector[1] = 2.0 * static_cast<double>(nc) / n;
    int kept = 0;
    vector[2] = core(min_contacts, kept);
    vector[3] = static_cast<double>(natoms - kept);
    vector[4] = min_contacts == 2 ? vector[2] : core(2, kept);
    vector[5] = min_contacts == 4 ? vector[2] : core(4, kept);
    vector[6] = once(4);
    vector[7] = global[0];
    vector[8] = global[1];
    vector[9] = global[2];
    invoked_vector = update->ntimestep;
  }

 private:
  struct Contact {
    tagint ti, tj;
    double delta, et, dmin;
  };
  int min_contacts = 0;
  PairLmpflowHooke *pair = nullptr;
  std::vector<Contact> mine;          // this process's touching pairs
  std::vector<tagint> ends;           // all processes' pairs: tags i, j, i, j, ...
  int natoms = 0;
  std::vector<int> degree, start, adj, deg, queue;
  std::vector<char> gone;

  void find_pair()
  {
    pair = dynamic_cast<PairLmpflowHooke *>(force->pair_match("lmpflow/hooke", 1, 0));
    if (!pair) error->all(FLERR, "compute {} needs pair_style lmpflow/hooke", NETWORK_STYLE);
  }

  // this process's touching pairs, each once (the copy compute pair/local keeps)
  void touching()
  {
    mine.clear();
    const Entries &en = pair->flat_entries();
    const int nlocal = atom->nlocal, newton = force->newton_pair;
    double **x = atom->x;
    const double *radius = atom->radius;
    const tagint *tag = atom->tag;
    const int *type = atom->type;
    for (size_t e = 0; e < en.pi.size(); e++) {
      const int i = en.pi[e], j = en.pj[e];
      // a ghost of a sphere owned elsewhere (or any ghost outside the images mode, newton off):
      // both copies of the pair are listed, LAMMPS's newton-on rule counts one
      const bool listed_twice = !newton && j >= nlocal && en.po[e] >= nlocal;
      if (listed_twice && !newton_keeps(tag[i], tag[j], x[i], x[j])) continue;
      const double dx[3] = {x[i][0] - x[j][0], x[i][1] - x[j][1], x[i][2] - x[j][2]};
      const double rsq = dot3(dx, dx), rs = radius[i] + radius[j];
      if (rsq >= rs * rs) continue;
      double fforce;
      pair->single(i, j, type[i], type[j], rsq, 0.0, 0.0, fforce);
      const double *sv = pair->svector;
      mine.push_back({tag[i], tag[j], sv[15], sv[12], sv[16]});
    }
  }

  // every process's pairs on every process (the statistics are of the whole network)
  void gather_tags()
  {
    std::vector<tagint> own;
    own.reserve(2 * mine.size());
    for (const Contact &c : mine) {
      own.push_back(c.ti);
      own.push_back(c.tj);
    }
    bigint here = static_cast<bigint>(own.size()), total = 0;
    MPI_Allreduce(&here, &total, 1, MPI_LMP_BIGINT, MPI_SUM, world);
    if (total > MAXSMALLINT)
      error->all(FLERR, "compute {}: more than {} contact ends", NETWORK_STYLE, MAXSMALLINT);
    const int nprocs = comm->nprocs;
    if (nprocs == 1) {
      ends.swap(own);
      return;
    }
    int count = static_cast<int>(here);
    std::vector<int> counts(nprocs), displs(nprocs, 0);
    MPI_Allgather(&count, 1, MPI_INT, counts.data(), 1, MPI_INT, world);
    for (int p = 1; p < nprocs; p++) displs[p] = displs[p - 1] + counts[p - 1];
    ends.resize(static_cast<size_t>(displs[nprocs - 1]) + counts[nprocs - 1]);
    MPI_Allgatherv(own.data(), count, MPI_LMP_TAGINT, ends.data(), counts.data(), displs.data(),
                   MPI_LMP_TAGINT, world);
  }

  // the contact graph: degree of each sphere (index tag - 1) and its neighbours
  void graph()
  {
    if (atom->natoms > MAXSMALLINT)
      error->all(FLERR, "compute {}: more than {} atoms", NETWORK_STYLE, MAXSMALLINT);
    natoms = static_cast<int>(atom->natoms);
    degree.assign(natoms, 0);
    for (const tagint t : ends) {
      if (t < 1 || t > natoms)
        error->all(FLERR, "compute {}: atom id {} outside 1..{} (the statistics index spheres "
                   "by id; reset_atoms id makes them consecutive)", NETWORK_STYLE, t, natoms);
      degree[t - 1]++;
    }
    start.assign(natoms + 1, 0);
    for (int a = 0; a < natoms; a++) start[a + 1] = start[a] + degree[a];
    adj.resize(ends.size());
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (size_t c = 0; c < ends.size(); c += 2) {
      const int a = static_cast<int>(ends[c] - 1), b = static_cast<int>(ends[c + 1] - 1);
      adj[fill[a]++] = b;
      adj[fill[b]++] = a;
    }
  }

  // z* of the k-core: spheres with fewer than k contacts among those left are removed until
  // every sphere left has k; z* = (sum of the remaining degrees) / (spheres left), 0 if none
  double core(int k, int &kept)
  {
    deg = degree;
    gone.assign(natoms, 0);
    queue.clear();
    for (int a = 0; a < natoms; a++)
      if (deg[a] < k) gone[a] = 1, queue.push_back(a);
    for (size_t q = 0; q < queue.size(); q++) {
      const int a = queue[q];
      for (int s = start[a]; s < start[a + 1]; s++) {
        const int b = adj[s];
        if (gone[b]) continue;
        if (--deg[b] < k) gone[b] = 1, queue.push_back(b);
      }
    }
    kept = natoms - static_cast<int>(queue.size());
    double sum = 0.0;
    for (int a = 0; a < natoms; a++)
      if (!gone[a]) sum += deg[a];
    return kept ? sum / kept : 0.0;
  }

  // z* after one pass: spheres with fewer than k contacts dropped once
  double once(int k) const
  {
    bigint inside = 0;
    int rest = 0;
    for (int a = 0; a < natoms; a++) rest += degree[a] >= k;
    for (size_t c = 0; c < ends.size(); c += 2)
      inside += degree[ends[c] - 1] >= k && degree[ends[c + 1] - 1] >= k;
    return rest ? 2.0 * static_cast<double>(inside) / rest : 0.0;
  }
};

/* ---------------------------------------------------------------------------------------------
   FixNVESphereDamped: fix nve/sphere, fix viscous GAMMA_B and fix viscous/sphere GAMMA_BR
   scale v_r2 (r2 = radius^2) in one fix, each loop over the atoms once and vectorised:
     post_force:  f -= gamma_b v,  tau -= (gamma_br r^2) omega
     initial:     v += dtf/m f,  x += dt v,  omega += dtf/(0.4 r^2 m) tau
     final:       v += dtf/m f,  omega += dtf/(0.4 r^2 m) tau
   with the floating-point operations of those three fixes (lmpflow's tests/test_plugin.py).
--------------------------------------------------------------------------------------------- */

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

/* ---------------------------------------------------------------------------------------------
   FixSample: lmpflow's samples inside a run, so that the driver runs one LAMMPS run per batch
   of samples instead of one per sample (each "run N pre no" parses, prints a thermo line with
   its computes, and ends with the run's statistics):

     fix ID all lmpflow/sample N PRESSURE KE EROT PHI NETWORK

   At the end of every step that is a multiple of N (after the other fixes' end_of_step: it
   is issued after fix deform), but the run's last one (lmpflow's driver samples that one
   itself), it records one row of the values lmpflow's driver reads after a run (observe.py,
   global_values and network_vector), evaluated as the driver's calls of the library
   (lammps_get_thermo, lammps_extract_variable, lammps_extract_compute) evaluate them:
     step, time = step dt, volume, v_PHI, c_PRESSURE, c_KE, c_EROT,
     and the 10 values of c_NETWORK (compute lmpflow/network).
   The rows are a local array (one row per sample, the same on every process): those of the
   last run that recorded one (the driver keeps the rows within its chunk). The pressure's
   virial is requested for the steps recorded.
--------------------------------------------------------------------------------------------- */

class FixSample : public Fix {
 public:
  static constexpr int NCOL = 7 + ComputeLmpflowNetwork::NSTAT;

  FixSample(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
  {
    if (narg != 9)
      error->all(FLERR, "fix {} takes N PRESSURE KE EROT PHI NETWORK: got {} values",
                 SAMPLE_STYLE, narg - 3);
    nevery = utils::inumeric(FLERR, arg[3], false, lmp);
    if (nevery < 1) error->all(FLERR, "fix {}: N = {} must be >= 1", SAMPLE_STYLE, arg[3]);
    for (int k = 0; k < 3; k++) ids[k] = arg[4 + k];
    phi = arg[7];
    ids[3] = arg[8];
    local_flag = 1;
    size_local_cols = NCOL;
    size_local_rows = 0;
    local_freq = nevery;
    array_local = nullptr;
  }

  ~FixSample() override { memory->destroy(array_local); }

  int setmask() override { return FixConst::END_OF_STEP; }

  void init() override
  {
    for (int k = 0; k < 4; k++) {
      computes[k] = modify->get_compute_by_id(ids[k]);
      if (!computes[k]) error->all(FLERR, "fix {}: no compute {}", SAMPLE_STYLE, ids[k]);
    }
    for (int k = 0; k < 3; k++)
      if (!computes[k]->scalar_flag)
        error->all(FLERR, "fix {}: compute {} has no global scalar", SAMPLE_STYLE, ids[k]);
    if (!computes[3]->vector_flag || computes[3]->size_vector < ComputeLmpflowNetwork::NSTAT)
      error->all(FLERR, "fix {}: compute {} is not {}", SAMPLE_STYLE, ids[3], NETWORK_STYLE);
    ivar = input->variable->find(phi.c_str());
    if (ivar < 0 || !input->variable->equalstyle(ivar))
      error->all(FLERR, "fix {}: no equal-style variable {}", SAMPLE_STYLE, phi);
  }

  void setup(int) override { schedule(); }

  void end_of_step() override
  {
    const bigint step = update->ntimestep;
    if (!rows.empty() && rows.front() < static_cast<double>(update->firststep))
      rows.clear();    // a new run's first sample (a "pre no" run calls no setup())
    if (step < update->laststep) {
      double row[NCOL];
      row[0] = static_cast<double>(step);
      row[1] = static_cast<double>(step) * update->dt;
      row[2] = domain->xprd * domain->yprd * domain->zprd;
      row[3] = input->variable->compute_equal(ivar);
      for (int k = 0; k < 3; k++) {
        Compute *c = computes[k];
        if (c->invoked_scalar != step) c->compute_scalar();
        row[4 + k] = c->scalar;
      }
      Compute *net = computes[3];
      if (net->invoked_vector != step) net->compute_vector();
      for (int k = 0; k < ComputeLmpflowNetwork::NSTAT; k++) row[7 + k] = net->vector[k];
      rows.insert(rows.end(), row, row + NCOL);
      const int n = static_cast<int>(rows.size() / NCOL);
      memory->destroy(array_local);
      memory->create(array_local, n, NCOL, "lmpflow/sample:rows");
      std::memcpy(array_local[0], rows.data(), rows.size() * sizeof(double));
      size_local_rows = n;
    }
    schedule();
  }

 private:
  std::string ids[4], phi;
  Compute *computes[4] = {nullptr, nullptr, nullptr, nullptr};
  int ivar = -1;
  std::vector<double> rows;

  // the pressure needs the virial tallied on the next step recorded (every compute: this fix
  // invokes them directly, so LAMMPS's invoked flags do not mark them)
  void schedule()
  {
    modify->addstep_compute_all((update->ntimestep / nevery) * nevery + nevery);
  }
};

/* ---------------------------------------------------------------------------------------------
   plugin entry point. The wheel ships no lammpsplugin.h, so the plugin ABI of LAMMPS' PLUGIN
   package (its Developer Guide, "Writing plugins") is declared here.
--------------------------------------------------------------------------------------------- */

extern "C" {
typedef void *(lammpsplugin_factory1)(void *);
typedef void *(lammpsplugin_factory2)(void *, int, char **);
typedef struct {
  const char *version;
  const char *style;
  const char *name;
  const char *info;
  const char *author;
  union {
    lammpsplugin_factory1 *v1;
    lammpsplugin_factory2 *v2;
  } creator;
  void *handle;
} lammpsplugin_t;
typedef void (*lammpsplugin_regfunc)(lammpsplugin_t *, void *);

static void *create_pair(void *lmp) { return new PairLmpflowHooke(static_cast<LAMMPS *>(lmp)); }
static void *create_fix(void *lmp, int narg, char **arg)
{
  return new FixContactHistory(static_cast<LAMMPS *>(lmp), narg, arg);
}
static void *create_nve(void *lmp, int narg, char **arg)
{
  return new FixNVESphereDamped(static_cast<LAMMPS *>(lmp), narg, arg);
}
static void *create_network(void *lmp, int narg, char **arg)
{
  return new ComputeLmpflowNetwork(static_cast<LAMMPS *>(lmp), narg, arg);
}
static void *create_sample(void *lmp, int narg, char **arg)
{
  return new FixSample(static_cast<LAMMPS *>(lmp), narg, arg);
}

#ifndef LMPFLOW_LAMMPS_VERSION
#error "build with -DLMPFLOW_LAMMPS_VERSION=<the LAMMPS version string>"
#endif

void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  auto reg = reinterpret_cast<lammpsplugin_regfunc>(regfunc);
  lammpsplugin_t plugin;
  plugin.version = LMPFLOW_LAMMPS_VERSION;
  plugin.author = "lmpflow";
  plugin.handle = handle;

  plugin.style = "pair";
  plugin.name = "lmpflow/hooke";
  plugin.info = "lmpflow's linear spring-dashpot contact with tangential history";
  plugin.creator.v1 = &create_pair;
  (*reg)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = HISTORY_STYLE;
  plugin.info = "tangential springs of pair lmpflow/hooke";
  plugin.creator.v2 = &create_fix;
  (*reg)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = NVE_STYLE;
  plugin.info = "nve/sphere with lmpflow's background damping of force and torque";
  plugin.creator.v2 = &create_nve;
  (*reg)(&plugin, lmp);

  plugin.style = "compute";
  plugin.name = NETWORK_STYLE;
  plugin.info = "contact-network statistics of pair lmpflow/hooke for lmpflow's samples";
  plugin.creator.v2 = &create_network;
  (*reg)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = SAMPLE_STYLE;
  plugin.info = "lmpflow's samples inside a run (the driver's observables every N steps)";
  plugin.creator.v2 = &create_sample;
  (*reg)(&plugin, lmp);
}
}
