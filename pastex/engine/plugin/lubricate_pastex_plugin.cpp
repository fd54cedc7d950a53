/* ----------------------------------------------------------------------
   pastex: registration of pair styles lubricate/pastex, cohesion/pastex and
   contact/clm/pastex, of compute stress/atom/lubricate/pastex (its per-atom
   stress) and of fix nve/implicit/pastex (its squeeze taken implicitly) as a
   LAMMPS plugin.

   The lammps wheel ships no lammpsplugin.h, so the C interface that
   LAMMPS's "plugin load" expects is declared here; its layout must match
   src/PLUGIN/lammpsplugin.h of LAMMPS (stable since 2021).
------------------------------------------------------------------------- */

#include "lammps.h"
#include "compute_stress_atom_lubricate_pastex.h"
#include "fix_nve_implicit_pastex.h"
#include "pair_cohesion_pastex.h"
#include "pair_contact_clm_pastex.h"
#include "pair_lubricate_pastex.h"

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

void lammpsplugin_init(void *lmp, void *handle, void *regfunc);
}

using namespace LAMMPS_NS;

static Pair *lubricate_pastex_creator(LAMMPS *lmp)
{
  return new PairLubricatePastex(lmp);
}

static Pair *cohesion_pastex_creator(LAMMPS *lmp)
{
  return new PairCohesionPastex(lmp);
}

static Pair *contact_clm_pastex_creator(LAMMPS *lmp)
{
  return new PairContactClmPastex(lmp);
}

static Fix *nve_implicit_pastex_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new FixNVEImplicitPastex(lmp, argc, argv);
}

static Compute *stress_atom_lubricate_pastex_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new ComputeStressAtomLubricatePastex(lmp, argc, argv);
}

extern "C" void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  lammpsplugin_t plugin;
  lammpsplugin_regfunc register_plugin = (lammpsplugin_regfunc) regfunc;

  // the running LAMMPS's own version string: the plugin is built per
  // LAMMPS version by pastex.engine.plugin, so they always agree
  plugin.version = ((LAMMPS *) lmp)->version;
  plugin.style = "pair";
  plugin.name = "lubricate/pastex";
  plugin.info = "pastex pairwise lubrication (squeeze, shear, pump), symmetric in the gap";
  plugin.author = "pastex developers";
  plugin.creator.v1 = (lammpsplugin_factory1 *) &lubricate_pastex_creator;
  plugin.handle = handle;
  (*register_plugin)(&plugin, lmp);

  plugin.name = "cohesion/pastex";
  plugin.info = "pastex short-range cohesion: pull-off force in contact, ramped to zero";
  plugin.creator.v1 = (lammpsplugin_factory1 *) &cohesion_pastex_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.name = "contact/clm/pastex";
  plugin.info = "pastex Hookean contacts with critical-load friction (Coulomb above F_CL)";
  plugin.creator.v1 = (lammpsplugin_factory1 *) &contact_clm_pastex_creator;
  (*register_plugin)(&plugin, lmp);

  // computes take their arguments: the second creator signature
  plugin.style = "compute";
  plugin.name = "stress/atom/lubricate/pastex";
  plugin.info = "per-atom stress of pair style lubricate/pastex alone (hydrodynamic part)";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &stress_atom_lubricate_pastex_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = "nve/implicit/pastex";
  plugin.info = "pastex integrator: lubrication squeeze backward in time, the rest forward";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &nve_implicit_pastex_creator;
  (*register_plugin)(&plugin, lmp);
}
