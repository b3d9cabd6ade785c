#ifndef LMPFLOW_FIX_SAMPLE_H
#define LMPFLOW_FIX_SAMPLE_H

// fix ID all lmpflow/sample N PRESSURE KE EROT PHI NETWORK
//
// lmpflow's samples inside a run, so that the driver runs one LAMMPS run per batch
// of samples instead of one per sample (each "run N pre no" parses, prints a thermo line with
// its computes, and ends with the run's statistics):
//
// At the end of every step that is a multiple of N (after the other fixes' end_of_step: it
// is issued after fix deform), but the run's last one (lmpflow's driver samples that one
// itself), it records one row of the values lmpflow's driver reads after a run (observe.py,
// global_values and network_vector), evaluated as the driver's calls of the library
// (lammps_get_thermo, lammps_extract_variable, lammps_extract_compute) evaluate them:
//   step, time = step dt, volume, v_PHI, c_PRESSURE, c_KE, c_EROT,
//   and the 10 values of c_NETWORK (compute lmpflow/network).
// The rows are a local array (one row per sample, the same on every process): those of the
// last run that recorded one (the driver keeps the rows within its chunk). The pressure's
// virial is requested for the steps recorded.

#include "compute_lmpflow_network.h"

#include "compute.h"
#include "domain.h"
#include "error.h"
#include "fix.h"
#include "input.h"
#include "memory.h"
#include "modify.h"
#include "update.h"
#include "utils.h"
#include "variable.h"

#include <cstring>
#include <string>
#include <vector>

namespace lmpflow {
using namespace LAMMPS_NS;

const char *const SAMPLE_STYLE = "lmpflow/sample";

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

}    // namespace lmpflow

#endif    // LMPFLOW_FIX_SAMPLE_H
