// lmpflow/hooke: lmpflow's contact model as one specialised LAMMPS pair style (a plugin).
//
// The model is the one lmpflow renders with pair granular,
//   pair_coeff * * hooke KN ETA_N tangential linear_history KT X_GAMMA_T MU damping velocity,
// evaluated in one loop without the per-contact dispatch of pair granular's sub-models:
//
//   delta = r_i + r_j - |x_ij|,  n = x_ij / |x_ij|,  v_r = v_i - v_j,  v_n = v_r . n
//   F_n   = k_n delta - eta_n v_n                                 (normal, constant viscosity)
//   v_t   = v_r - v_n n - (r_i w_i + r_j w_j) x n                  (relative tangential velocity)
//   xi   <- rot_n(xi) + v_t dt                        (spring, rotated into the tangent plane)
//   F_t   = -k_t xi - gamma_t v_t,  gamma_t = x_gamma_t eta_n
//   |F_t| > mu |F_n|:  F_t <- mu |F_n| F_t / |F_t|,  xi <- -(F_t + gamma_t v_t) / k_t
//   F_i  += F_n n + F_t,  T_i += -(r_i - delta/2) n x F_t,  T_j += -(r_j - delta/2) n x F_t
//
// The floating-point operations are those of pair granular in the same order: forces agree with
// the wheel's pair granular to roundoff, bitwise on a first step (lmpflow's tests/test_plugin.py).
//
// The tangential springs xi live in the neighbour-list order while atoms stay put and in per-atom
// partner lists (tag of the partner and xi as seen from this atom) across re-neighbouring, atom
// migration, sorting and restart files. FixContactHistory moves them between the two.
// With mu = 0 there is no tangential force and no history is kept at all.

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "fix.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "output.h"
#include "pair.h"
#include "update.h"
#include "utils.h"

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

inline double dot3(const double *a, const double *b)
{
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
inline double len3(const double *a) { return std::sqrt(dot3(a, a)); }

// project v on the plane normal to n, keeping its length
inline void rotate_rescale(double *v, const double *n)
{
  const double rsht = dot3(v, n);
  const double shrmag = len3(v);
  v[0] -= rsht * n[0];
  v[1] -= rsht * n[1];
  v[2] -= rsht * n[2];
  const double prjmag = len3(v);
  const double s = prjmag > 0 ? shrmag / prjmag : 0.0;
  v[0] *= s;
  v[1] *= s;
  v[2] *= s;
}
}    // namespace

/* ---------------------------------------------------------------------------------------------
   FixContactHistory: tangential springs of every contact, per neighbour entry and per atom
--------------------------------------------------------------------------------------------- */

class FixContactHistory : public Fix {
 public:
  NeighList *list = nullptr;    // the pair's list (set by the pair's init_list)
  std::vector<double> entry;    // xi per neighbour entry: entry[3 * (first[i] + jj)]
  std::vector<bigint> first;    // offset of atom i's entries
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
    if (!entries_newer || !list) return;
    const int nlocal = atom->nlocal;
    const int nall = nlocal + atom->nghost;
    const int newton = force->newton_pair;
    tagint *tag = atom->tag;
    for (int i = 0; i < nall; i++) npartner[i] = 0;
    for (int ii = 0; ii < list->inum; ii++) {
      const int i = list->ilist[ii];
      const int *jlist = list->firstneigh[i];
      const double *e = entry.data() + 3 * first[i];
      for (int jj = 0; jj < list->numneigh[i]; jj++) {
        const double *h = e + 3 * jj;
        if (h[0] == 0.0 && h[1] == 0.0 && h[2] == 0.0) continue;
        const int j = jlist[jj] & NEIGHMASK;
        add(i, tag[j], h, 1.0);
        if (newton || j < nlocal) add(j, tag[i], h, -1.0);
      }
    }
    // with newton on, the partner lists built on ghosts belong to their owners
    if (newton) comm->reverse_comm(this);
    entries_newer = false;
  }

  // per-atom lists -> entries, after every neighbour-list build
  void setup_post_neighbor() override { post_neighbor(); }
  void post_neighbor() override
  {
    if (!list) return;
    const int nlocal = atom->nlocal;
    tagint *tag = atom->tag;
    first.assign(nlocal, 0);
    bigint total = 0;
    for (int ii = 0; ii < list->inum; ii++) {
      const int i = list->ilist[ii];
      first[i] = total;
      total += list->numneigh[i];
    }
    entry.assign(3 * total, 0.0);
    for (int ii = 0; ii < list->inum; ii++) {
      const int i = list->ilist[ii];
      const int *jlist = list->firstneigh[i];
      const int np = npartner[i];
      if (np == 0) continue;
      double *e = entry.data() + 3 * first[i];
      for (int jj = 0; jj < list->numneigh[i]; jj++) {
        const tagint tj = tag[jlist[jj] & NEIGHMASK];
        for (int k = 0; k < np; k++) {
          if (partner[i][k] != tj) continue;
          std::memcpy(e + 3 * jj, &xi[i][3 * k], 3 * sizeof(double));
          break;
        }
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
    if (!list || i >= static_cast<int>(first.size())) return;
    const int *jlist = list->firstneigh[i];
    for (int jj = 0; jj < list->numneigh[i]; jj++)
      if ((jlist[jj] & NEIGHMASK) == j) {
        std::memcpy(h, &entry[3 * (first[i] + jj)], 3 * sizeof(double));
        return;
      }
    if (j >= atom->nlocal || j >= static_cast<int>(first.size())) return;
    jlist = list->firstneigh[j];
    for (int jj = 0; jj < list->numneigh[j]; jj++)
      if ((jlist[jj] & NEIGHMASK) == i) {
        const double *e = &entry[3 * (first[j] + jj)];
        h[0] = -e[0];
        h[1] = -e[1];
        h[2] = -e[2];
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
        static_cast<double>(entry.size()) * sizeof(double);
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
    if (history && modify && modify->get_fix_by_id(HISTORY_ID) == history) history->list = nullptr;
    if (allocated) {
      memory->destroy(setflag);
      memory->destroy(cutsq);
    }
  }

  void settings(int narg, char **) override
  {
    if (narg != 0) error->all(FLERR, "pair_style lmpflow/hooke takes no arguments");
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
    if (!comm->ghost_velocity) error->all(FLERR, "pair lmpflow/hooke needs comm_modify vel yes");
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
    }
  }

  void init_list(int id, NeighList *ptr) override
  {
    Pair::init_list(id, ptr);
    if (history) history->list = ptr;
  }

  double init_one(int, int) override { return 2.0 * maxrad; }

  void compute(int eflag, int vflag) override
  {
    ev_init(eflag, vflag);

    double **x = atom->x, **v = atom->v, **f = atom->f;
    double **omega = atom->omega, **torque = atom->torque;
    const double *radius = atom->radius;
    const int nlocal = atom->nlocal;
    const int newton_pair = force->newton_pair;
    const double dt = update->dt;
    const bool update_history = update->setupflag == 0;
    const bool tangential = history != nullptr;
    if (tangential && update_history) history->entries_newer = true;

    for (int ii = 0; ii < list->inum; ii++) {
      const int i = list->ilist[ii];
      const double xi0 = x[i][0], xi1 = x[i][1], xi2 = x[i][2];
      const double radi = radius[i];
      const int *jlist = list->firstneigh[i];
      const int jnum = list->numneigh[i];
      double *hist_i = tangential ? history->entry.data() + 3 * history->first[i] : nullptr;

      for (int jj = 0; jj < jnum; jj++) {
        const int j = jlist[jj] & NEIGHMASK;
        const double dx[3] = {xi0 - x[j][0], xi1 - x[j][1], xi2 - x[j][2]};
        const double rsq = dot3(dx, dx);
        const double radj = radius[j];
        const double radsum = radi + radj;
        if (rsq >= radsum * radsum) {
          if (tangential) {
            double *h = hist_i + 3 * jj;
            h[0] = h[1] = h[2] = 0.0;
          }
          continue;
        }

        double fpair[3], ti[3], tj[3];
        const double r = std::sqrt(rsq);
        const double delta = contact(v, omega, radius, i, j, dx, r, dt, update_history,
                                     tangential ? hist_i + 3 * jj : nullptr, fpair, ti);
        f[i][0] += fpair[0];
        f[i][1] += fpair[1];
        f[i][2] += fpair[2];
        if (tangential) {
          const double di = radi - 0.5 * delta, dj = radj - 0.5 * delta;
          for (int k = 0; k < 3; k++) {
            tj[k] = ti[k] * dj;
            ti[k] *= di;
          }
          torque[i][0] += ti[0];
          torque[i][1] += ti[1];
          torque[i][2] += ti[2];
        }
        if (newton_pair || j < nlocal) {
          f[j][0] -= fpair[0];
          f[j][1] -= fpair[1];
          f[j][2] -= fpair[2];
          if (tangential) {
            torque[j][0] += tj[0];
            torque[j][1] += tj[1];
            torque[j][2] += tj[2];
          }
        }
        if (evflag)
          ev_tally_xyz(i, j, nlocal, newton_pair, 0.0, 0.0, fpair[0], fpair[1], fpair[2], dx[0],
                       dx[1], dx[2]);
      }
    }
    if (vflag_fdotr) virial_fdotr_compute();
  }

  // per-contact outputs for compute pair/local: "force" = r * fforce = F_n (with damping);
  // as pair granular: p1-p3 = F_t on i, p4 = |F_t|, p10-p12 = x_i - x_j (p5-p9, rolling and
  // twisting, are zero); lmpflow's: p13 = 1/2 k_t |xi|^2 (the stored spring), p14, p15 = atom
  // ids of i and j, p16 = delta, p17 = smaller diameter. One compute gives all lmpflow samples.
  double single(int i, int j, int, int, double rsq, double, double, double &fforce) override
  {
    for (int k = 0; k < single_extra; k++) svector[k] = 0.0;
    fforce = 0.0;
    const double radsum = atom->radius[i] + atom->radius[j];
    if (rsq >= radsum * radsum) return 0.0;
    double **x = atom->x;
    const double dx[3] = {x[i][0] - x[j][0], x[i][1] - x[j][1], x[i][2] - x[j][2]};
    const double r = std::sqrt(rsq);
    double h[3] = {0.0, 0.0, 0.0}, fpair[3], t[3];
    if (history) history->pair_history(i, j, h);
    double fn = 0.0;
    const double delta = contact(atom->v, atom->omega, atom->radius, i, j, dx, r, update->dt,
                                 false, history ? h : nullptr, fpair, t, &fn, svector);
    fforce = fn / r;
    svector[3] = len3(svector);
    svector[9] = dx[0];
    svector[10] = dx[1];
    svector[11] = dx[2];
    svector[12] = history ? 0.5 * kt * dot3(h, h) : 0.0;
    svector[13] = static_cast<double>(atom->tag[i]);
    svector[14] = static_cast<double>(atom->tag[j]);
    svector[15] = delta;
    svector[16] = 2.0 * std::min(atom->radius[i], atom->radius[j]);
    return 0.0;
  }

 private:
  double kn = 0.0, eta_n = 0.0, kt = 0.0, gamma_t = 0.0, mu = 0.0, maxrad = 0.0;
  FixContactHistory *history = nullptr;

  void allocate()
  {
    allocated = 1;
    const int n = atom->ntypes + 1;
    memory->create(setflag, n, n, "pair:setflag");
    memory->create(cutsq, n, n, "pair:cutsq");
    for (int i = 0; i < n; i++)
      for (int j = 0; j < n; j++) setflag[i][j] = 0;
  }

  // force on i of one touching pair (fpair), the unscaled torque direction -(n x F_t) (tdir),
  // the normal force F_n (fn) and the tangential force F_t (ft); updates the spring h
  double contact(double **v, double **omega, const double *radius, int i, int j,
                 const double *dx, double r, double dt, bool update_history, double *h,
                 double *fpair, double *tdir, double *fn = nullptr, double *ft = nullptr) const
  {
    const double rinv = 1.0 / r;
    const double delta = radius[i] + radius[j] - r;
    const double nx[3] = {dx[0] * rinv, dx[1] * rinv, dx[2] * rinv};
    const double vr[3] = {v[i][0] - v[j][0], v[i][1] - v[j][1], v[i][2] - v[j][2]};
    const double vnnr = dot3(vr, nx);
    const double fntot = kn * delta + -eta_n * vnnr;
    fpair[0] = fntot * nx[0];
    fpair[1] = fntot * nx[1];
    fpair[2] = fntot * nx[2];
    if (fn) *fn = fntot;
    if (!h) return delta;

    const double vt[3] = {vr[0] - vnnr * nx[0], vr[1] - vnnr * nx[1], vr[2] - vnnr * nx[2]};
    const double ri = radius[i], rj = radius[j];
    const double wr[3] = {ri * omega[i][0] + rj * omega[j][0], ri * omega[i][1] + rj * omega[j][1],
                          ri * omega[i][2] + rj * omega[j][2]};
    const double vtr[3] = {vt[0] - (wr[1] * nx[2] - wr[2] * nx[1]),
                           vt[1] - (wr[2] * nx[0] - wr[0] * nx[2]),
                           vt[2] - (wr[0] * nx[1] - wr[1] * nx[0])};
    const double fscrit = std::fabs(fntot) * mu;
    if (update_history) {
      if (std::fabs(dot3(h, nx)) * kt > EPS_FRAME * fscrit) rotate_rescale(h, nx);
      h[0] += dt * vtr[0];
      h[1] += dt * vtr[1];
      h[2] += dt * vtr[2];
    }
    const double fdamp[3] = {-gamma_t * vtr[0], -gamma_t * vtr[1], -gamma_t * vtr[2]};
    double fs[3] = {-kt * h[0] + fdamp[0], -kt * h[1] + fdamp[1], -kt * h[2] + fdamp[2]};
    const double magfs = len3(fs);
    if (magfs > fscrit) {
      if (len3(h) != 0.0) {
        const double s = fscrit / magfs;
        const double back = -1.0 / kt;
        for (int k = 0; k < 3; k++) {
          fs[k] *= s;
          h[k] = (fs[k] - fdamp[k]) * back;
        }
      } else {
        fs[0] = fs[1] = fs[2] = 0.0;
      }
    }
    fpair[0] += fs[0];
    fpair[1] += fs[1];
    fpair[2] += fs[2];
    tdir[0] = -(nx[1] * fs[2] - nx[2] * fs[1]);
    tdir[1] = -(nx[2] * fs[0] - nx[0] * fs[2]);
    tdir[2] = -(nx[0] * fs[1] - nx[1] * fs[0]);
    if (ft) {
      ft[0] = fs[0];
      ft[1] = fs[1];
      ft[2] = fs[2];
    }
    return delta;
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
}
}
