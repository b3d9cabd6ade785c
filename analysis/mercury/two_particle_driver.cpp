// lmpflow's two-particle driver for MercuryDPM (issue 29, the cross-engine check).
//
// Our own code, compiled against a MercuryDPM build in a scratch folder by build_and_run.sh
// (nothing of MercuryDPM is kept in lmpflow). It runs the two-particle laws of the chapter's
// contact model with MercuryDPM's own species, LinearViscoelasticSlidingFrictionSpecies:
//   F_n = k_n delta - gamma_n v_n                          (LinearViscoelasticInteraction)
//   F_t = -k_t xi - gamma_t v_t, |F_t| <= mu |F_n|          (SlidingFrictionInteraction)
//   f_b = -gamma_b v                                       (DPMBase::setBackgroundDrag)
//   tau_b = -gamma_br r^2 omega  (or -gamma_br r^2 |omega| omega with torque=omega2): added
//           here, MercuryDPM's Kernel has no background torque (DPMBase::computeExternalForces
//           applies gravity and the translational drag only)
// with Table 12.1's parameters (k_n = 1e5, k_t = 0.2 k_n, gamma_n = 1000, gamma_t = 0.2
// gamma_n, gamma_b = 0.1 gamma_n, gamma_br = 0.02 gamma_n, rho = 2000), and prints one CSV row
// per time step on stdout.
//
//   two_particle_driver EXPERIMENT [key=value ...]
//
// EXPERIMENT (the same kinematics as analysis/mercury/two_particle.py gives LAMMPS):
//   collision  free head-on collision: sphere 1 (r1) at the origin moving +x at v0 onto sphere 2
//              (r2) at rest at x = r1 + r2 + 1e-9; no background damping
//   press      prescribed: sphere 2 approaches along -x at vn from first touch for steps/2 steps,
//              then recedes at vn (the normal law F_n(delta, v_n), its tensile end)
//   slide      prescribed: sphere 1 at rest at the origin, sphere 2 at x = r1 + r2 - delta moving
//              at (-vn, vt, 0); at step rev (if > 0) its y velocity reverses
//   rotate     prescribed: as slide (vn = 0) for n1 steps (the spring loads, sticking), then the
//              pair turns rigidly about z through sphere 1's centre at angular velocity W (both
//              spheres spin at W): the spring must turn with the normal
//   roll       prescribed: sphere 2 rolls on sphere 1 (fixed, no spin) about z at orbital
//              angular velocity W with the spin W d/(r2 - delta/2) that makes MercuryDPM's
//              contact-point velocity zero
//   spin       free single sphere (r1) with velocity v0 x and spin w0 z, background damping on
//   periodic   two spheres at rest in a periodic cube of edge L touching across the x
//              boundary (across=1) or in the middle (across=0); one step; bookkeeping of the
//              energies, the interactions and the stress with periodic images
//
// keys: r1 r2 v0 vn vt delta rev n1 W w0 L across dt steps mu kn kt_over_kn gamma_n
//       gt_over_gn gb_over_gn gbr_over_gn rho torque(=omega|omega2) every

#include <Boundaries/PeriodicBoundary.h>
#include <Interactions/BaseInteraction.h>
#include <Mercury3D.h>
#include <Particles/SphericalParticle.h>
#include <Species/LinearViscoelasticSlidingFrictionSpecies.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

namespace {

std::map<std::string, double> P;

double par(const std::string &k) { return P.at(k); }

class TwoParticle : public Mercury3D {
 public:
  std::string experiment;
  LinearViscoelasticSlidingFrictionSpecies *species = nullptr;
  bool torqueSquared = false;
  double gammaBr = 0.0;
  long step = 0;
  // prescribed-motion state
  Vec3D x2start, x2rev;
  // with ghosts (inside computeAllForces, before MercuryDPM removes the periodic images)
  double eeGhosts = 0.0, stressGhosts = 0.0;
  unsigned nintGhosts = 0, nparticlesGhosts = 0;
  double ekDpmGhosts = 0.0, ekHandlerGhosts = 0.0;

  void setupInitialConditions() override {}

  // prescribed kinematics for the force evaluation of the step being taken: MercuryDPM calls
  // actionsBeforeTimeStep after integrateBeforeForceComputation and before computeAllForces
  // (DPMBase::computeOneTimeStep), so this is LAMMPS's fix move: the state at t + dt.
  void actionsBeforeTimeStep() override
  {
    const double t = getTime() + getTimeStep();
    const long n = step + 1;
    BaseParticle *p1 = particleHandler.getObject(0);
    BaseParticle *p2 = particleHandler.getNumberOfObjects() > 1 ? particleHandler.getObject(1)
                                                               : nullptr;
    const double dt = getTimeStep();
    if (experiment == "press") {
      const long half = static_cast<long>(par("steps")) / 2;
      const double vn = par("vn");
      const double s = n <= half ? n : 2.0 * half - n;   // approach, then recede
      set(p1, Vec3D(0, 0, 0), Vec3D(0, 0, 0), Vec3D(0, 0, 0));
      set(p2, x2start - Vec3D(vn * s * dt, 0, 0), Vec3D(n <= half ? -vn : vn, 0, 0),
          Vec3D(0, 0, 0));
    } else if (experiment == "slide") {
      const long rev = static_cast<long>(par("rev"));
      const Vec3D v(-par("vn"), par("vt"), 0.0);
      Vec3D x, vel;
      if (rev <= 0 || n <= rev) {
        x = x2start + v * (n * dt);
        vel = v;
      } else {
        const Vec3D vr(-par("vn"), -par("vt"), 0.0);
        x = x2start + v * (rev * dt) + vr * ((n - rev) * dt);
        vel = vr;
      }
      set(p1, Vec3D(0, 0, 0), Vec3D(0, 0, 0), Vec3D(0, 0, 0));
      set(p2, x, vel, Vec3D(0, 0, 0));
    } else if (experiment == "rotate") {
      const long n1 = static_cast<long>(par("n1"));
      const Vec3D v(0.0, par("vt"), 0.0);
      if (n <= n1) {
        set(p1, Vec3D(0, 0, 0), Vec3D(0, 0, 0), Vec3D(0, 0, 0));
        set(p2, x2start + v * (n * dt), v, Vec3D(0, 0, 0));
      } else {
        const Vec3D x1 = x2start + v * (n1 * dt);   // sphere 2 where the loading ended
        const double W = par("W"), a = W * (n - n1) * dt;
        const Vec3D x(std::cos(a) * x1.X - std::sin(a) * x1.Y,
                      std::sin(a) * x1.X + std::cos(a) * x1.Y, 0.0);
        set(p1, Vec3D(0, 0, 0), Vec3D(0, 0, 0), Vec3D(0, 0, W));
        set(p2, x, Vec3D(-W * x.Y, W * x.X, 0.0), Vec3D(0, 0, W));
      }
    } else if (experiment == "roll") {
      const double W = par("W"), a = W * n * dt;
      const double d = x2start.X, r2 = par("r2"), delta = par("delta");
      const Vec3D x(d * std::cos(a), d * std::sin(a), 0.0);
      set(p1, Vec3D(0, 0, 0), Vec3D(0, 0, 0), Vec3D(0, 0, 0));
      set(p2, x, Vec3D(-W * x.Y, W * x.X, 0.0), Vec3D(0, 0, W * d / (r2 - 0.5 * delta)));
    }
  }

  // background torque, as the chapter's eq. 12.1 / 12.6 (linear in omega, or omega |omega|)
  void computeExternalForces(BaseParticle *p) override
  {
    DPMBase::computeExternalForces(p);
    if (gammaBr > 0.0 && !p->isFixed() && p->getPeriodicFromParticle() == nullptr) {
      const Vec3D w = p->getAngularVelocity();
      const double r2 = p->getRadius() * p->getRadius();
      const double scale = torqueSquared ? w.getLength() : 1.0;
      p->addTorque(-gammaBr * r2 * scale * w);
    }
  }

  void computeAllForces() override
  {
    DPMBase::computeAllForces();
    // the bookkeeping with the periodic images still present
    eeGhosts = getElasticEnergy();
    nintGhosts = interactionHandler.getNumberOfObjects();
    nparticlesGhosts = particleHandler.getNumberOfObjects();
    stressGhosts = getTotalStress().trace() / 3.0;
    ekDpmGhosts = getKineticEnergy();
    ekHandlerGhosts = particleHandler.getKineticEnergy();
  }

  // one row after the whole step (MercuryDPM's actionsAfterTimeStep comes before the second
  // half kick, integrateAfterForceComputation: velocities there are v(t + dt/2))
  void computeOneTimeStep() override
  {
    DPMBase::computeOneTimeStep();
    step++;
    const long every = static_cast<long>(par("every"));
    if (every > 1 && step % every != 0) return;
    row();
  }

  static void header()
  {
    std::printf("step,t,x1,y1,z1,x2,y2,z2,vx1,vy1,vz1,vx2,vy2,vz2,wx1,wy1,wz1,wx2,wy2,wz2,"
                "fx1,fy1,fz1,fx2,fy2,fz2,tx1,ty1,tz1,tx2,ty2,tz2,nint,overlap,fn,ft,xi,"
                "ee,ek,erot,ek_dpm,p_static,p_kinetic,nint_g,npart_g,ee_g,p_total_g,ek_dpm_g,"
                "ek_handler_g\n");
  }

 private:
  static void set(BaseParticle *p, const Vec3D &x, const Vec3D &v, const Vec3D &w)
  {
    if (p == nullptr) return;
    p->setPosition(x);
    p->setVelocity(v);
    p->setAngularVelocity(w);
  }

  void row()
  {
    const unsigned np = particleHandler.getNumberOfObjects();
    BaseParticle *p1 = particleHandler.getObject(0);
    BaseParticle *p2 = np > 1 ? particleHandler.getObject(1) : nullptr;
    auto put = [](const Vec3D &a) { std::printf(",%.17g,%.17g,%.17g", a.X, a.Y, a.Z); };
    std::printf("%ld,%.17g", step, getTime());
    const Vec3D z(0, 0, 0);
    put(p1->getPosition());
    put(p2 ? p2->getPosition() : z);
    put(p1->getVelocity());
    put(p2 ? p2->getVelocity() : z);
    put(p1->getAngularVelocity());
    put(p2 ? p2->getAngularVelocity() : z);
    put(p1->getForce());
    put(p2 ? p2->getForce() : z);
    put(p1->getTorque());
    put(p2 ? p2->getTorque() : z);
    double overlap = 0.0, fn = 0.0, ft = 0.0, xi = 0.0;
    for (BaseInteraction *c : interactionHandler) {
      overlap = c->getOverlap();
      fn = Vec3D::dot(c->getForce(), c->getNormal());   // signed: < 0 is tensile
      ft = (c->getForce() - fn * c->getNormal()).getLength();   // the force's tangential part
      xi = -c->getTangentialOverlap();                   // |xi| (MercuryDPM returns -|xi|)
    }
    const Matrix3D ss = getStaticStress(), ks = getKineticStress();
    std::printf(",%u,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g", 
                interactionHandler.getNumberOfObjects(), overlap, fn, ft, xi,
                getElasticEnergy(), particleHandler.getKineticEnergy(),
                particleHandler.getRotationalEnergy(), getKineticEnergy(), ss.trace() / 3.0,
                ks.trace() / 3.0);
    std::printf(",%u,%u,%.17g,%.17g,%.17g,%.17g\n", nintGhosts, nparticlesGhosts, eeGhosts,
                stressGhosts, ekDpmGhosts, ekHandlerGhosts);
  }
};

}    // namespace

int main(int argc, char *argv[])
{
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s EXPERIMENT [key=value ...]\n", argv[0]);
    return 2;
  }
  // defaults: Table 12.1
  P = {{"r1", 1.0}, {"r2", 1.0}, {"v0", 0.05}, {"vn", 0.0}, {"vt", 0.01}, {"delta", 0.01},
       {"rev", 0}, {"n1", 100}, {"W", 0.1}, {"w0", 0.3}, {"L", 10.0}, {"across", 1},
       {"dt", 0.0037}, {"steps", 1000}, {"mu", 0.1}, {"kn", 1e5}, {"kt_over_kn", 0.2},
       {"gamma_n", 1000.0}, {"gt_over_gn", 0.2}, {"gb_over_gn", 0.1}, {"gbr_over_gn", 0.02},
       {"rho", 2000.0}, {"every", 1}};
  std::string torque = "omega";
  for (int k = 2; k < argc; k++) {
    std::string a = argv[k];
    const auto eq = a.find('=');
    if (eq == std::string::npos) {
      std::fprintf(stderr, "bad argument %s (key=value)\n", argv[k]);
      return 2;
    }
    const std::string key = a.substr(0, eq), val = a.substr(eq + 1);
    if (key == "torque") {
      torque = val;
      continue;
    }
    if (!P.count(key)) {
      std::fprintf(stderr, "unknown key %s\n", key.c_str());
      return 2;
    }
    P[key] = std::atof(val.c_str());
  }

  TwoParticle sim;
  sim.experiment = argv[1];
  sim.torqueSquared = torque == "omega2";
  sim.setName("lmpflow_two_particle_" + sim.experiment);
  sim.setFileType(FileType::NO_FILE);
  sim.setSystemDimensions(3);
  sim.setParticleDimensions(3);
  sim.setGravity(Vec3D(0, 0, 0));
  sim.setTimeStep(par("dt"));
  sim.setTimeMax(par("steps") * par("dt") * (1.0 - 1e-12));

  LinearViscoelasticSlidingFrictionSpecies s;
  s.setDensity(par("rho"));
  s.setStiffness(par("kn"));
  s.setDissipation(par("gamma_n"));
  s.setSlidingStiffness(par("kt_over_kn") * par("kn"));
  s.setSlidingDissipation(par("gt_over_gn") * par("gamma_n"));
  s.setSlidingFrictionCoefficient(par("mu"));   // sets the static coefficient too (mu_s = mu_d)
  sim.species = sim.speciesHandler.copyAndAddObject(s);
  sim.setRotation(true);

  const std::string e = sim.experiment;
  const double r1 = par("r1"), r2 = par("r2"), delta = par("delta");
  bool damping = e == "spin";
  double box = 20.0;
  SphericalParticle a, b;
  a.setSpecies(sim.species);
  b.setSpecies(sim.species);
  a.setRadius(r1);
  b.setRadius(r2);
  a.setPosition(Vec3D(0, 0, 0));
  if (e == "collision") {
    a.setVelocity(Vec3D(par("v0"), 0, 0));
    b.setPosition(Vec3D(r1 + r2 + 1e-9, 0, 0));
  } else if (e == "press") {
    b.setPosition(Vec3D(r1 + r2, 0, 0));
  } else if (e == "slide" || e == "rotate" || e == "roll") {
    b.setPosition(Vec3D(r1 + r2 - delta, 0, 0));
  } else if (e == "spin") {
    a.setVelocity(Vec3D(par("v0"), 0, 0));
    a.setAngularVelocity(Vec3D(0, 0, par("w0")));
  } else if (e == "periodic") {
    box = par("L");
    if (par("across") > 0) {
      a.setPosition(Vec3D(0.3, 0.5 * box, 0.5 * box));
      b.setPosition(Vec3D(0.3 - (r1 + r2 - delta) + box, 0.5 * box, 0.5 * box));
    } else {
      a.setPosition(Vec3D(0.5 * box - 0.5 * (r1 + r2 - delta), 0.5 * box, 0.5 * box));
      b.setPosition(Vec3D(0.5 * box + 0.5 * (r1 + r2 - delta), 0.5 * box, 0.5 * box));
    }
    a.setVelocity(Vec3D(0, par("v0"), 0));   // tangential to the contact: the KE bookkeeping
  } else {
    std::fprintf(stderr, "unknown experiment %s\n", e.c_str());
    return 2;
  }
  if (e == "periodic") {
    sim.setMin(Vec3D(0, 0, 0));
    sim.setMax(Vec3D(box, box, box));
    PeriodicBoundary pb;
    pb.set(Vec3D(1, 0, 0), 0.0, box);
    sim.boundaryHandler.copyAndAddObject(pb);
    pb.set(Vec3D(0, 1, 0), 0.0, box);
    sim.boundaryHandler.copyAndAddObject(pb);
    pb.set(Vec3D(0, 0, 1), 0.0, box);
    sim.boundaryHandler.copyAndAddObject(pb);
  } else {
    sim.setMin(Vec3D(-box, -box, -box));
    sim.setMax(Vec3D(box, box, box));
  }
  sim.particleHandler.copyAndAddObject(a);
  if (e != "spin") sim.particleHandler.copyAndAddObject(b);
  sim.x2start = sim.particleHandler.getNumberOfObjects() > 1
                    ? sim.particleHandler.getObject(1)->getPosition()
                    : Vec3D(0, 0, 0);
  if (damping) {
    sim.setBackgroundDrag(par("gb_over_gn") * par("gamma_n"));
    sim.gammaBr = par("gbr_over_gn") * par("gamma_n");
  }
  TwoParticle::header();
  sim.solve();
  return 0;
}
