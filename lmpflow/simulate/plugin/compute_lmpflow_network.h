#ifndef LMPFLOW_COMPUTE_NETWORK_H
#define LMPFLOW_COMPUTE_NETWORK_H

// compute ID all lmpflow/network MIN_CONTACTS
//
// One sample's contact statistics, from the pair's own neighbour entries
// (no neighbour list of its own: compute pair/local invokes an occasional one at every call,
// and lmpflow's driver would then post-process its rows in Python):
//
// A global vector (lmpflow.post.contacts.network_stats computes the same from compute
// pair/local's rows and is the reference the plugin is tested against):
//   1 N_c touching pairs            2 z = 2 N_c / N
//   3 z* over the non-rattlers      4 rattlers: spheres with fewer than MIN_CONTACTS contacts
//                                     among the remaining ones, removed until every sphere
//                                     left has MIN_CONTACTS
//   5, 6 z* with 2 and with 4       7 z* with 4 after one removal pass
//   8 E_n = sum 1/2 k_n delta^2     9 E_t = sum 1/2 k_t |xi|^2
//  10 max delta / d_min (smaller diameter of the pair)
// Each touching pair is counted once, with the copy compute pair/local keeps, and evaluated by
// the pair's single() as compute pair/local evaluates it. The iterated removal is the
// MIN_CONTACTS-core of the contact graph (unique), found with a queue. Valid right after the
// pair's force evaluation of this step (a run's end): refused otherwise.

#include "pair_lmpflow_hooke.h"

#include "atom.h"
#include "comm.h"
#include "compute.h"
#include "error.h"
#include "force.h"
#include "update.h"
#include "utils.h"

#include <algorithm>
#include <vector>

namespace lmpflow {
using namespace LAMMPS_NS;

const char *const NETWORK_STYLE = "lmpflow/network";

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

}    // namespace lmpflow

#endif    // LMPFLOW_COMPUTE_NETWORK_H
