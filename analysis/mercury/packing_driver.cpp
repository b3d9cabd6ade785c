// lmpflow's packing driver for MercuryDPM (issue 29 item 1, the packing-level cross-engine check).
//
// Our own code, compiled against a MercuryDPM build in a scratch folder by build_and_run.sh
// (nothing of MercuryDPM is kept in lmpflow). It reads a packing exported by
// analysis/mercury/packing.py from lmpflow's phi = 0.5 checkpoint (positions, radii, periodic
// box; velocities, spins and contact history zero) and compresses it isotropically at a
// constant true volumetric strain rate with MercuryDPM's StressStrainControlBoundary (three
// periodic boundaries; each step the box edges grow by L eps_ii dt and every position moves
// affinely by eps_ii dt (x - centre), eps_ii = -rate/3 per axis; velocities are not touched, so
// they stay the non-affine ones, as with lmpflow's fix deform ... remap x), with the chapter's
// contact model and Table 12.1:
//   F_n = k_n delta - gamma_n v_n                          (LinearViscoelasticInteraction)
//   F_t = -k_t xi - gamma_t v_t, |F_t| <= mu |F_n|          (SlidingFrictionInteraction;
//         mu = 0: no tangential force, as lmpflow)
//   f_b = -gamma_b v                                       (DPMBase::setBackgroundDrag)
//   tau_b = -gamma_br r^2 omega                            (added here, as in
//         two_particle_driver.cpp: MercuryDPM's Kernel has no background torque)
// k_n = 1e5, k_t = 0.2 k_n, gamma_n = 1000, gamma_t = 0.2 gamma_n, gamma_b = 0.1 gamma_n,
// gamma_br = 0.02 gamma_n, rho = 2000, dt = 0.0037, until p = P d / k_n >= until_p
// (d = 2 <r>, P the contact virial Sum_c F_c . n_c d_c / (3 V)).
//
//   packing_driver PACKING [key=value ...] > series.csv
//
// PACKING: a text file, first line "N", second "xlo xhi ylo yhi zlo zhi", then N lines
// "x y z r" (ids 1..N in order).
// keys: mu rate until_p every max_steps max_phi dt kn kt_over_kn gamma_n gt_over_gn gb_over_gn
//       gbr_over_gn rho min_contacts (0: lmpflow's rule, 4 if mu = 0 else 2) hgrid_levels
//       (levels of MercuryDPM's hierarchical grid: speed only) approach_rate approach_phi (if
//       approach_rate > 0: that rate until phi >= approach_phi, then rate; lmpflow's two
//       compress stages, switched at the first step that reaches approach_phi) drop_p drop_rate
//       (if drop_rate > 0: a rate drop, drop_rate from the first sample with p >= drop_p on,
//       lmpflow's compress stage to until_p = drop_p followed by one at drop_rate; p is read
//       at the samples, every `every` steps)
//
// One CSV row every `every` steps (and at the start and the end), after the whole step (the
// velocities are then those of the full step, as LAMMPS reports them), in lmpflow's series
// column names: step,time,phi,p,p_kinetic,ek_trans,ek_rot,ep_normal,ep_tangential,ek_ep,z,
// z_star,n_contacts,n_rattlers,z_star_2,z_star_4,max_overlap,cpu_s.
//   z        2 N_c / N over the touching pairs (overlap > 0) after the step
//   z_star   over the non-rattlers: particles with fewer than min_contacts contacts are
//            removed, repeatedly, until every remaining one has min_contacts among the rest
//            (lmpflow.post.contacts.rattlers)
//   E_p      Sum_c 1/2 k_n delta^2 (ep_normal) + 1/2 k_t |xi|^2 (ep_tangential)
//   E_k      Sum 1/2 m v^2 (ek_trans), Sum 1/2 I w^2 (ek_rot), real particles only

#include <Boundaries/StressStrainControlBoundary.h>
#include <Interactions/BaseInteraction.h>
#include <Mercury3D.h>
#include <Particles/SphericalParticle.h>
#include <Species/LinearViscoelasticSlidingFrictionSpecies.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <map>
#include <string>
#include <vector>

namespace {

std::map<std::string, double> P;

double par(const std::string &k) { return P.at(k); }

// rattlers by iterated removal; returns (z*, number of rattlers)
std::pair<double, int> zStar(const std::vector<int> &a, const std::vector<int> &b, int n,
                             int minContacts)
{
  std::vector<char> keep(n, 1);
  std::vector<int> z(n);
  for (;;) {
    std::fill(z.begin(), z.end(), 0);
    for (size_t c = 0; c < a.size(); c++)
      if (keep[a[c]] && keep[b[c]]) {
        z[a[c]]++;
        z[b[c]]++;
      }
    bool dropped = false;
    for (int i = 0; i < n; i++)
      if (keep[i] && z[i] < minContacts) {
        keep[i] = 0;
        dropped = true;
      }
    if (!dropped) break;
  }
  long live = 0, rest = 0;
  for (size_t c = 0; c < a.size(); c++) live += keep[a[c]] && keep[b[c]];
  for (int i = 0; i < n; i++) rest += keep[i];
  return {rest ? 2.0 * live / rest : 0.0, static_cast<int>(n - rest)};
}

class Packing : public Mercury3D {
 public:
  double gammaBr = 0.0, vSolid = 0.0, kn = 0.0, kt = 0.0, d = 2.0, untilP = 0.03;
  long step = 0, every = 1000, maxSteps = 0;
  int minContacts = 2, nReal = 0;
  double maxPhi = 0.9, lastP = 0.0;
  std::clock_t start = 0;

  void setupInitialConditions() override {}

  void computeExternalForces(BaseParticle *p) override
  {
    DPMBase::computeExternalForces(p);
    if (gammaBr > 0.0 && !p->isFixed() && p->getPeriodicFromParticle() == nullptr) {
      const double r2 = p->getRadius() * p->getRadius();
      p->addTorque(-gammaBr * r2 * p->getAngularVelocity());
    }
  }

  StressStrainControlBoundary *boundary = nullptr;
  double approachPhi = 0.0, loadRate = 0.0, dropP = 0.0, dropRate = 0.0;
  bool approaching = false, dropped = false;

  void setRate(double rateV)
  {
    Matrix3D rate;
    rate.setZero();
    rate.XX = rate.YY = rate.ZZ = -rateV / 3.0;   // per axis: eps_v = 3 eps_ii
    boundary->setStrainRate(rate);
  }

  void computeOneTimeStep() override
  {
    DPMBase::computeOneTimeStep();
    step++;
    if (approaching && phi() >= approachPhi) {
      approaching = false;
      setRate(loadRate);
      std::fprintf(stderr, "approach ended at step %ld, phi %.6f\n", step, phi());
    }
    if (step % every == 0) {
      row();
      if (dropRate > 0.0 && !dropped && !approaching && lastP >= dropP) {
        dropped = true;
        setRate(dropRate);
        std::fprintf(stderr, "rate dropped to %g at step %ld, p %.6g\n", dropRate, step, lastP);
      }
    }
  }

  bool continueSolve() const override
  {
    return lastP < untilP && step < maxSteps && phi() < maxPhi;
  }

  double volume() const
  {
    return (getXMax() - getXMin()) * (getYMax() - getYMin()) * (getZMax() - getZMin());
  }

  double phi() const { return vSolid / volume(); }

  static void header()
  {
    std::printf("step,time,phi,p,p_kinetic,ek_trans,ek_rot,ep_normal,ep_tangential,ek_ep,z,"
                "z_star,n_contacts,n_rattlers,z_star_2,z_star_4,max_overlap,cpu_s\n");
  }

  void row()
  {
    std::map<unsigned, int> index;
    int k = 0;
    for (BaseParticle *p : particleHandler)
      if (p->getPeriodicFromParticle() == nullptr) index[p->getId()] = k++;
    std::vector<int> a, b;
    double en = 0.0, et = 0.0, virial = 0.0, maxOverlap = 0.0;
    for (BaseInteraction *c : interactionHandler) {
      const double delta = c->getOverlap();
      if (delta <= 0.0) continue;
      const BaseInteractable *P1 = c->getP(), *P2 = c->getI();
      auto ia = index.find(P1->getId()), ib = index.find(P2->getId());
      if (ia == index.end() || ib == index.end()) {
        std::fprintf(stderr, "interaction with a particle not in the handler\n");
        std::exit(3);
      }
      a.push_back(ia->second);
      b.push_back(ib->second);
      const double enc = 0.5 * kn * delta * delta;
      en += enc;
      et += c->getElasticEnergy() - enc;   // the sliding spring's 1/2 k_t |xi|^2
      virial += Vec3D::dot(c->getForce(), c->getNormal()) * c->getDistance();
      const double r1 = static_cast<const BaseParticle *>(P1)->getRadius();
      const double r2 = static_cast<const BaseParticle *>(P2)->getRadius();
      maxOverlap = std::max(maxOverlap, delta / (2.0 * std::min(r1, r2)));
    }
    const double V = volume();
    const double press = virial / (3.0 * V);
    lastP = press * d / kn;
    double ek = 0.0, er = 0.0, pk = 0.0;
    for (BaseParticle *p : particleHandler) {
      if (p->getPeriodicFromParticle() != nullptr) continue;
      ek += p->getKineticEnergy();
      er += p->getRotationalEnergy();
      pk += p->getMass() * p->getVelocity().getLengthSquared();
    }
    const int n = nReal;
    const double z = 2.0 * a.size() / n;
    const auto zs = zStar(a, b, n, minContacts);
    const double z2 = minContacts == 2 ? zs.first : zStar(a, b, n, 2).first;
    const double z4 = minContacts == 4 ? zs.first : zStar(a, b, n, 4).first;
    const double ep = en + et;
    std::printf("%ld,%.10g,%.12g,%.10g,%.6g,%.10g,%.10g,%.10g,%.10g,%.6g,%.8g,%.8g,%zu,%d,%.8g,"
                "%.8g,%.6g,%.3f\n",
                step, step * getTimeStep(), phi(), lastP, pk / (3.0 * V) * d / kn, ek, er, en, et,
                ep > 0 ? ek / ep : (ek > 0 ? INFINITY : NAN), z, zs.first, a.size(), zs.second,
                z2, z4, maxOverlap, double(std::clock() - start) / CLOCKS_PER_SEC);
    std::fflush(stdout);
  }
};

}    // namespace

int main(int argc, char *argv[])
{
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s PACKING [key=value ...]\n", argv[0]);
    return 2;
  }
  P = {{"mu", 0.0}, {"rate", 1e-4}, {"until_p", 0.03}, {"every", 1000}, {"max_steps", 5e6},
       {"max_phi", 0.8}, {"dt", 0.0037}, {"kn", 1e5}, {"kt_over_kn", 0.2}, {"gamma_n", 1000.0},
       {"gt_over_gn", 0.2}, {"gb_over_gn", 0.1}, {"gbr_over_gn", 0.02}, {"rho", 2000.0},
       {"min_contacts", 0}, {"hgrid_levels", 1}, {"approach_rate", 0.0},
       {"approach_phi", 0.0}, {"drop_p", 0.0}, {"drop_rate", 0.0}};
  for (int k = 2; k < argc; k++) {
    std::string arg = argv[k];
    const auto eq = arg.find('=');
    if (eq == std::string::npos) {
      std::fprintf(stderr, "bad argument %s (key=value)\n", argv[k]);
      return 2;
    }
    const std::string key = arg.substr(0, eq);
    if (!P.count(key)) {
      std::fprintf(stderr, "unknown key %s\n", key.c_str());
      return 2;
    }
    P[key] = std::atof(arg.substr(eq + 1).c_str());
  }
  if (!(par("rate") > 0.0 && par("rate") <= 1.0)) {
    std::fprintf(stderr, "rate = %g: allowed range 0 < rate <= 1\n", par("rate"));
    return 2;
  }
  if (!(par("mu") >= 0.0)) {
    std::fprintf(stderr, "mu = %g: allowed range mu >= 0\n", par("mu"));
    return 2;
  }

  std::ifstream in(argv[1]);
  int n = 0;
  double lo[3], hi[3];
  if (!(in >> n) || n < 2) {
    std::fprintf(stderr, "%s: first line must be the number of particles (>= 2)\n", argv[1]);
    return 2;
  }
  for (int k = 0; k < 3; k++) in >> lo[k] >> hi[k];
  std::vector<double> x(n), y(n), z(n), r(n);
  for (int i = 0; i < n; i++) {
    if (!(in >> x[i] >> y[i] >> z[i] >> r[i]) || r[i] <= 0.0) {
      std::fprintf(stderr, "%s: particle line %d unreadable (x y z r, r > 0)\n", argv[1], i + 1);
      return 2;
    }
  }

  Packing sim;
  sim.setName("lmpflow_packing");
  sim.setFileType(FileType::NO_FILE);
  sim.setSystemDimensions(3);
  sim.setParticleDimensions(3);
  sim.setGravity(Vec3D(0, 0, 0));
  sim.setTimeStep(par("dt"));
  sim.setTimeMax(1e300);
  // max first: setMin refuses a lower bound above the current (default unit) upper one
  sim.setMax(Vec3D(hi[0], hi[1], hi[2]));
  sim.setMin(Vec3D(lo[0], lo[1], lo[2]));
  sim.setSaveCount(static_cast<unsigned>(1e9));   // no progress lines (printTime)

  const double mu = par("mu");
  LinearViscoelasticSlidingFrictionSpecies s;
  s.setDensity(par("rho"));
  s.setStiffness(par("kn"));
  s.setDissipation(par("gamma_n"));
  if (mu > 0.0) {   // mu = 0: no tangential force and no spring (lmpflow's kt = 0 at mu = 0)
    s.setSlidingStiffness(par("kt_over_kn") * par("kn"));
    s.setSlidingDissipation(par("gt_over_gn") * par("gamma_n"));
    s.setSlidingFrictionCoefficient(mu);   // sets the static coefficient too (mu_s = mu_d)
  }
  auto *species = sim.speciesHandler.copyAndAddObject(s);
  // MercuryDPM's hierarchical grid: one level measured fastest here (radii 0.5-1.5)
  sim.setHGridMaxLevels(static_cast<unsigned>(par("hgrid_levels")));
  sim.setRotation(true);
  sim.setBackgroundDrag(par("gb_over_gn") * par("gamma_n"));
  sim.gammaBr = par("gbr_over_gn") * par("gamma_n");
  sim.kn = par("kn");
  sim.kt = mu > 0.0 ? par("kt_over_kn") * par("kn") : 0.0;
  sim.untilP = par("until_p");
  sim.every = static_cast<long>(par("every"));
  sim.maxSteps = static_cast<long>(par("max_steps"));
  sim.maxPhi = par("max_phi");
  const int rule = static_cast<int>(par("min_contacts"));
  sim.minContacts = rule > 0 ? rule : (mu == 0.0 ? 4 : 2);
  sim.nReal = n;

  double rsum = 0.0;
  for (int i = 0; i < n; i++) {
    SphericalParticle p;
    p.setSpecies(species);
    p.setRadius(r[i]);
    p.setPosition(Vec3D(x[i], y[i], z[i]));
    p.setVelocity(Vec3D(0, 0, 0));
    p.setAngularVelocity(Vec3D(0, 0, 0));
    sim.particleHandler.copyAndAddObject(p);
    sim.vSolid += 4.0 / 3.0 * constants::pi * r[i] * r[i] * r[i];
    rsum += r[i];
  }
  sim.d = 2.0 * rsum / n;

  Matrix3D zero;
  zero.setZero();
  StressStrainControlBoundary b;
  b.setHandler(&sim.boundaryHandler);
  b.set(zero, zero, zero, true);
  sim.boundary = sim.boundaryHandler.copyAndAddObject(b);
  sim.loadRate = par("rate");
  sim.approachPhi = par("approach_phi");
  sim.dropP = par("drop_p");
  sim.dropRate = par("drop_rate");
  if (!(sim.dropRate >= 0.0 && sim.dropRate <= 1.0)) {
    std::fprintf(stderr, "drop_rate = %g: allowed range 0 <= drop_rate <= 1\n", sim.dropRate);
    return 2;
  }
  sim.approaching = par("approach_rate") > 0.0 && sim.phi() < sim.approachPhi;
  sim.setRate(sim.approaching ? par("approach_rate") : sim.loadRate);

  Packing::header();
  sim.start = std::clock();
  sim.solve();
  sim.row();   // the last state
  return 0;
}
