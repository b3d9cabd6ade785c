#ifndef LMPFLOW_FIX_HISTORY_H
#define LMPFLOW_FIX_HISTORY_H

// fix lmpflow/history: the tangential springs of pair lmpflow/hooke's contacts (created by
// the pair, ID LMPFLOW_CONTACT_HISTORY; not issued by hand).
//
// The tangential springs xi live in the neighbour-list order while atoms stay put and in per-atom
// partner lists (tag of the partner and xi as seen from this atom) across re-neighbouring, atom
// migration, sorting and restart files. FixContactHistory moves them between the two.
// With mu = 0 there is no tangential force and no history is kept at all.

#include "lmpflow_contact.h"

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "fix.h"
#include "force.h"
#include "memory.h"
#include "output.h"
#include "update.h"

#include <cstring>
#include <vector>

namespace lmpflow {
using namespace LAMMPS_NS;

constexpr int MAXPARTNER = 64;        // contacts one sphere can keep history for
constexpr int PARTNER_SIZE = 4;       // tag + xi[3] per partner
const char *const HISTORY_ID = "LMPFLOW_CONTACT_HISTORY";
const char *const HISTORY_STYLE = "lmpflow/history";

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

}    // namespace lmpflow

#endif    // LMPFLOW_FIX_HISTORY_H
