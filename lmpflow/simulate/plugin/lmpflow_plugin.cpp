// lmpflow's LAMMPS plugin: the entry point that registers its styles. One translation unit:
// each style is a header of its own, included here.
//
//   lmpflow_contact.h            the contact law and the pair's flat neighbour entries (shared)
//   pair_lmpflow_hooke.h         pair_style lmpflow/hooke
//   fix_lmpflow_history.h        fix lmpflow/history (the pair's tangential springs)
//   fix_lmpflow_nve_sphere.h     fix lmpflow/nve/sphere (velocity Verlet with background damping)
//   compute_lmpflow_network.h    compute lmpflow/network (a sample's contact statistics)
//   fix_lmpflow_sample.h         fix lmpflow/sample (lmpflow's samples inside a run)
//   fix_lmpflow_adapt.h          fix lmpflow/adapt (a (de)compression at a pressure-adapted rate)

#include "compute_lmpflow_network.h"
#include "fix_lmpflow_adapt.h"
#include "fix_lmpflow_history.h"
#include "fix_lmpflow_nve_sphere.h"
#include "fix_lmpflow_sample.h"
#include "pair_lmpflow_hooke.h"

using namespace LAMMPS_NS;
using namespace lmpflow;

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
static void *create_adapt(void *lmp, int narg, char **arg)
{
  return new FixAdapt(static_cast<LAMMPS *>(lmp), narg, arg);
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

  plugin.style = "fix";
  plugin.name = ADAPT_STYLE;
  plugin.info = "lmpflow's (de)compression at a rate adapted to the pressure (inertial number)";
  plugin.creator.v2 = &create_adapt;
  (*reg)(&plugin, lmp);
}
}
