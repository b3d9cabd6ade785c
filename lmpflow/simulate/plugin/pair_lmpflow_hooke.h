#ifndef LMPFLOW_PAIR_HOOKE_H
#define LMPFLOW_PAIR_HOOKE_H

// pair_style lmpflow/hooke [images] [lever radius|contact_point]
// pair_coeff * * KN ETA_N KT X_GAMMA_T MU
//
// lmpflow's contact model (lmpflow_contact.h) as one specialised LAMMPS pair style, evaluated
// without the per-contact dispatch of pair granular's sub-models, in two passes over the
// neighbour list: the contact law for every entry (vectorised, contacts() below), then the sums
// onto atoms. The tangential springs live in fix lmpflow/history, which the pair creates.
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
// compute pair/local reads the pair's single(): p1-p12 as pair granular's, p13-p17 lmpflow's.
//
// Over 500 lines because it is one LAMMPS class: its two passes, the images mode and single()
// share the class's members and its neighbour-list layout.

#include "fix_lmpflow_history.h"
#include "lmpflow_contact.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "pair.h"
#include "update.h"
#include "utils.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

namespace lmpflow {
using namespace LAMMPS_NS;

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

}    // namespace lmpflow

#endif    // LMPFLOW_PAIR_HOOKE_H
