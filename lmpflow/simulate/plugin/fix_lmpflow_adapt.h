#ifndef LMPFLOW_FIX_ADAPT_H
#define LMPFLOW_FIX_ADAPT_H

// fix ID all lmpflow/adapt N compress|expand rate MIN MAX inertial I d D density RHO kn KN
//     pressure VAR phi VAR [slow P_BELOW I_SLOW] [target PHI] [stop VAR]
//
// An isotropic (de)compression at a true volumetric rate that adapts to the pressure, inside
// LAMMPS (it replaces fix deform: one box-changing fix at a time). Each box edge follows
//   L(t) = L_ref exp(s rate (t - t_ref) dt / 3)     (s = -1 compress, +1 expand; remap x),
// the form of fix deform's trate, about the box's fixed centre, with the atoms mapped affinely
// (their velocities are left alone: the non-affine ones). At its decision steps (the first run's
// set-up, every multiple of N, and the step a phi target is due) it evaluates the equal-style
// variables VAR (lmpflow's v_lf_p = P d / k_n and v_lf_phi) and sets
//   rate = min(MAX, MIN 2^(k/4)),  k = floor(4 log2(I_v(p) sqrt(p KN / (D RHO)) / D / MIN) + 1e-9)
// (MIN where that is below MIN or p <= 0; I_v(p) = I_SLOW below P_BELOW, else I): the rate that
// keeps the inertial number at most I_v, on a grid of quarter octaves, as
// lmpflow.model.physics.adaptive_rate. A new rate starts a new segment (t_ref = now, L_ref = the
// box now); an unchanged one continues the segment. With target, the step at which phi reaches
// PHI at the current rate, ceil(ln(PHI/phi) s' / (rate dt) - 1e-9) steps on (at least one), is a
// decision step too. At a decision step after the set-up, the stage is done when phi is at or
// past PHI (within 1e-12) or v_VAR of stop is > 0.5: the fix ends the run there (as fix halt
// ... error continue; later runs are allowed) and says so in its vector.
//
// A global vector: 1 the signed volumetric rate of the last step's box (> 0 compresses, as
// lmpflow's series stores it), 2 done (1 once the stage ended), 3 the signed rate of the next
// step. Every run's set-up starts a new segment from the box it finds, at the rate in use (the
// first one takes the first decision): a run continued after write_restart and one resumed
// from that restart file (a fresh fix, whose set-up decides at that step, which is a decision
// step as every end of lmpflow's chunks is) go on alike, and a stage run in one piece under
// plain lmp takes the same steps as lmpflow's chunked run of it. Nothing goes into restart
// files.

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix.h"
#include "input.h"
#include "modify.h"
#include "timer.h"
#include "update.h"
#include "utils.h"
#include "variable.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace lmpflow {
using namespace LAMMPS_NS;

const char *const ADAPT_STYLE = "lmpflow/adapt";

// lmpflow.model.physics.adaptive_rate, with the same floating-point operations in its order
inline double adaptive_rate(double max_inertial, double d, double density, double p, double kn,
                            double rate_min, double rate_max, int steps_per_octave = 4)
{
  if (!(p > 0)) return rate_min;
  const double target = max_inertial * std::sqrt(p * kn / (d * density)) / d;
  if (target <= rate_min) return rate_min;
  const double k = std::floor(steps_per_octave * std::log2(target / rate_min) + 1e-9);
  return std::min(rate_min * std::pow(2.0, k / steps_per_octave), rate_max);
}

class FixAdapt : public Fix {
 public:
  FixAdapt(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
  {
    if (narg < 4) error->all(FLERR, "fix {}: N and its keywords needed", ADAPT_STYLE);
    every = utils::inumeric(FLERR, arg[3], false, lmp);
    if (every < 1) error->all(FLERR, "fix {}: N = {} must be >= 1", ADAPT_STYLE, arg[3]);
    bool have[8] = {false, false, false, false, false, false, false, false};
    for (int k = 4; k < narg; k++) {
      const std::string w = arg[k];
      auto need = [&](int n) {
        if (k + n >= narg)
          error->all(FLERR, "fix {}: keyword {} needs {} value(s)", ADAPT_STYLE, w, n);
      };
      auto positive = [&](int at) {
        const double v = utils::numeric(FLERR, arg[at], false, lmp);
        if (!(v > 0.0) || !std::isfinite(v))
          error->all(FLERR, "fix {}: {} = {} must be finite and > 0", ADAPT_STYLE, w, arg[at]);
        return v;
      };
      if (w == "compress" || w == "expand") {
        sign = w == "compress" ? -1 : 1;
        have[0] = true;
      } else if (w == "rate") {
        need(2);
        rate_min = positive(k + 1);
        rate_max = positive(k + 2);
        k += 2;
        have[1] = true;
      } else if (w == "inertial") {
        need(1);
        max_inertial = positive(++k);
        have[2] = true;
      } else if (w == "d") {
        need(1);
        d = positive(++k);
        have[3] = true;
      } else if (w == "density") {
        need(1);
        density = positive(++k);
        have[4] = true;
      } else if (w == "kn") {
        need(1);
        kn = positive(++k);
        have[5] = true;
      } else if (w == "pressure") {
        need(1);
        pvar = arg[++k];
        have[6] = true;
      } else if (w == "phi") {
        need(1);
        phivar = arg[++k];
        have[7] = true;
      } else if (w == "slow") {
        need(2);
        slow_below_p = positive(k + 1);
        slow_max_inertial = positive(k + 2);
        k += 2;
      } else if (w == "target") {
        need(1);
        target_phi = positive(++k);
        has_target = true;
      } else if (w == "stop") {
        need(1);
        stopvar = arg[++k];
      } else {
        error->all(FLERR, "fix {}: unknown keyword {}", ADAPT_STYLE, w);
      }
    }
    const char *names[8] = {"compress|expand", "rate", "inertial", "d", "density", "kn",
                            "pressure", "phi"};
    for (int k = 0; k < 8; k++)
      if (!have[k]) error->all(FLERR, "fix {}: keyword {} missing", ADAPT_STYLE, names[k]);
    if (!(rate_max > rate_min))
      error->all(FLERR, "fix {}: rate MAX = {} must be above MIN = {}", ADAPT_STYLE, rate_max,
                 rate_min);
    if (domain->triclinic)
      error->all(FLERR, "fix {} needs an orthogonal box", ADAPT_STYLE);
    rate = rate_min;
    nevery = 1;
    box_change |= BOX_CHANGE_SIZE;
    no_change_box = 1;
    time_depend = 1;
    vector_flag = 1;
    size_vector = 3;
    global_freq = 1;
    extvector = 0;
  }

  int setmask() override { return FixConst::END_OF_STEP | FixConst::POST_RUN; }

  void init() override
  {
    ip = variable_index(pvar, "pressure");
    iphi = variable_index(phivar, "phi");
    istop = stopvar.empty() ? -1 : variable_index(stopvar, "stop");
    for (const Fix *f : modify->get_fix_list())
      if (f != this && (f->box_change & BOX_CHANGE_SIZE))
        error->all(FLERR, "fix {} changes the box, and so does fix {} ({}): one at a time",
                   ADAPT_STYLE, f->id, f->style);
  }

  // every set-up starts a new segment from the box it finds; the fix's first takes the first
  // decision (no stop: the stage runs at least to its next decision step)
  void setup(int) override
  {
    t_ref = update->ntimestep;
    for (int i = 0; i < 3; i++) lo_ref[i] = domain->boxlo[i], hi_ref[i] = domain->boxhi[i];
    if (!started) {
      started = true;
      decide(false);
      applied = rate;
    }
    modify->addstep_compute_all(next_decision);
  }

  void end_of_step() override
  {
    if (done) return;    // the box stays once the stage has ended
    move_box();
    applied = rate;
    if (update->ntimestep >= next_decision) {
      decide(true);
      if (done) {
        timer->force_timeout();
        halted = true;
        if (comm->me == 0)
          utils::logmesg(lmp, "fix {} {}: stage done at step {} (phi {} p {})\n", ADAPT_STYLE,
                         id, update->ntimestep, last_phi, last_p);
      }
      modify->addstep_compute_all(next_decision);    // the pressure's virial is needed then
    }
  }

  void post_run() override
  {
    if (halted) timer->reset_timeout();    // as fix halt ... error continue
    halted = false;
  }

  double compute_vector(int n) override
  {
    if (n == 0) return -sign * applied;
    if (n == 1) return done ? 1.0 : 0.0;
    return -sign * rate;
  }

 private:
  int every = 1, sign = 1;
  double rate_min = 0.0, rate_max = 0.0, max_inertial = 0.0, d = 0.0, density = 0.0, kn = 0.0;
  double slow_below_p = 0.0, slow_max_inertial = 0.0, target_phi = 0.0;
  bool has_target = false;
  std::string pvar, phivar, stopvar;
  int ip = -1, iphi = -1, istop = -1;
  // state
  bool started = false, done = false, halted = false;
  bigint t_ref = 0, next_decision = 0;
  double lo_ref[3] = {0.0, 0.0, 0.0}, hi_ref[3] = {0.0, 0.0, 0.0};
  double rate = 0.0, applied = 0.0, last_p = 0.0, last_phi = 0.0;

  int variable_index(const std::string &name, const char *what)
  {
    const int i = input->variable->find(name.c_str());
    if (i < 0 || !input->variable->equalstyle(i))
      error->all(FLERR, "fix {}: {} variable {} is not an equal-style variable", ADAPT_STYLE,
                 what, name);
    return i;
  }

  // the box of this step in the segment, the atoms mapped with it
  void move_box()
  {
    const double delt = static_cast<double>(update->ntimestep - t_ref) * update->dt;
    const double axis = sign * rate / 3.0;
    double lo[3], hi[3];
    for (int i = 0; i < 3; i++) {
      lo[i] = 0.5 * (lo_ref[i] + hi_ref[i]) - 0.5 * ((hi_ref[i] - lo_ref[i]) * std::exp(axis * delt));
      hi[i] = 0.5 * (lo_ref[i] + hi_ref[i]) + 0.5 * ((hi_ref[i] - lo_ref[i]) * std::exp(axis * delt));
    }
    double **x = atom->x;
    const int *mask = atom->mask;
    const int nlocal = atom->nlocal;
    for (int i = 0; i < nlocal; i++)
      if (mask[i] & groupbit) domain->x2lamda(x[i], x[i]);
    for (int i = 0; i < 3; i++) domain->boxlo[i] = lo[i], domain->boxhi[i] = hi[i];
    domain->set_global_box();
    domain->set_local_box();
    for (int i = 0; i < nlocal; i++)
      if (mask[i] & groupbit) domain->lamda2x(x[i], x[i]);
  }

  // a decision step: done (after the set-up), else the rate and the next decision step
  void decide(bool may_stop)
  {
    const bigint now = update->ntimestep;
    // as fix halt: the computes the variables name are evaluated afresh at this step (a flag
    // left from an earlier step's evaluation would hand back that step's pressure)
    modify->clearstep_compute();
    last_p = input->variable->compute_equal(ip);
    last_phi = input->variable->compute_equal(iphi);
    const bool stop = may_stop && istop >= 0 && input->variable->compute_equal(istop) > 0.5;
    if (may_stop) {
      const bool reached = has_target && -sign * (last_phi - target_phi) >= -1e-12;
      if (reached || stop) {
        done = true;
        return;
      }
    }
    const double bound = (slow_max_inertial > 0.0 && last_p < slow_below_p) ? slow_max_inertial
                                                                            : max_inertial;
    const double fresh = adaptive_rate(bound, d, density, last_p, kn, rate_min, rate_max);
    if (fresh != rate) {    // a new segment from this step's box
      rate = fresh;
      t_ref = now;
      for (int i = 0; i < 3; i++) lo_ref[i] = domain->boxlo[i], hi_ref[i] = domain->boxhi[i];
    }
    next_decision = (now / every + 1) * every;
    if (has_target) {
      const double left = std::log(target_phi / last_phi) * -sign / (rate * update->dt);
      const double n = std::max(1.0, std::min(std::ceil(left - 1e-9), 1e15));
      next_decision = std::min(next_decision, now + static_cast<bigint>(n));
    }
  }
};

}    // namespace lmpflow

#endif    // LMPFLOW_FIX_ADAPT_H
