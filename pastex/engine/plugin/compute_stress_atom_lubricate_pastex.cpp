/* ----------------------------------------------------------------------
   pastex: per-atom stress of pair style lubricate/pastex alone.

   compute ID group-ID stress/atom/lubricate/pastex [nsub]

   Per-atom array, 6 columns xx, yy, zz, xy, xz, yz, units pressure *
   volume: s_i = -sum over the lubricated pairs (i, j) of (1/2) r_ij (x) F_ij,
   r_ij = x_i - x_j, F_ij the lubrication force on i. This is exactly what
   compute stress/atom reports for these forces (its sign: minus the
   per-atom virial), so that within pair_style hybrid/overlay the contact
   part is "compute stress/atom NULL pair" minus this compute. Atoms outside
   the group get zeros.

   Where the numbers come from, and why there. A sub-style of pair_style
   hybrid/overlay receives the hybrid's per-atom virial flag, tallies its
   pairs into its own Pair::vatom (ev_tally_xyz in the pair style), and the
   hybrid then adds that array to its own one, which compute stress/atom
   reads, and leaves the sub-style's array as it is. Reading the
   sub-style's vatom therefore gives the very terms that make up the total,
   with the total's ghost handling. The alternative, a private per-atom
   stress array kept by the pair style, would duplicate the tallies and the
   decision when to fill them; by setting pressatomflag this compute instead
   lets the integrator request the per-atom virial on exactly the steps it
   is invoked (like compute stress/atom does), which also keeps every other
   step free of the per-atom work.

   The data are only valid on a step on which the per-atom virial was
   tallied, and only for the atoms present then: both are checked (the step
   as compute stress/atom checks it, plus the pair style's own stamp of
   step and atom counts, see PairLubricatePastex::extract), so a stale
   array is an error, not silent garbage.
------------------------------------------------------------------------- */

#include "compute_stress_atom_lubricate_pastex.h"

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "pair.h"
#include "update.h"
#include "utils.h"

using namespace LAMMPS_NS;

static const char PAIR_NAME[] = "lubricate/pastex";

/* ---------------------------------------------------------------------- */

ComputeStressAtomLubricatePastex::ComputeStressAtomLubricatePastex(LAMMPS *lmp, int narg,
                                                                   char **arg) :
    Compute(lmp, narg, arg), nsub(0), nmax(0), stress(nullptr)
{
  if (narg > 4)
    error->all(FLERR, "Illegal compute {} command: expected compute ID group-ID {} [nsub]",
               style, style);
  if (narg == 4) {
    nsub = utils::inumeric(FLERR, arg[3], false, lmp);
    if (nsub <= 0) error->all(FLERR, "Compute {}: nsub must be a positive integer", style);
  }

  peratom_flag = 1;
  size_peratom_cols = 6;
  // the integrator sets the per-atom virial flag on the steps this compute
  // is known to be invoked on: pressatomflag marks the need, timeflag makes
  // the invoking fixes or outputs register those steps (addstep)
  pressatomflag = 1;
  timeflag = 1;
  // owned atoms' shares tallied on ghost copies (newton on) come home
  comm_reverse = 6;
}

/* ---------------------------------------------------------------------- */

ComputeStressAtomLubricatePastex::~ComputeStressAtomLubricatePastex()
{
  memory->destroy(stress);
}

/* ----------------------------------------------------------------------
   the lubricate/pastex pair style in use, alone or as a hybrid sub-style;
   an error naming it if there is none (or it is ambiguous)
------------------------------------------------------------------------- */

Pair *ComputeStressAtomLubricatePastex::find_pair()
{
  const char *current = force->pair_style ? force->pair_style : "none";
  if (force->pair == nullptr)
    error->all(FLERR,
               "Compute {} requires pair style {} (alone or in pair_style hybrid/overlay), "
               "but no pair style is defined",
               style, PAIR_NAME);
  // hybrid/scaled multiplies each sub-style's contribution by its factor
  // when it sums them, while the sub-style's own vatom stays unscaled
  if (utils::strmatch(current, "^hybrid/scaled"))
    error->all(FLERR, "Compute {} does not support pair_style hybrid/scaled: use hybrid/overlay",
               style);
  Pair *pair = force->pair_match(PAIR_NAME, 1, nsub);
  if (pair == nullptr) {
    if (nsub == 0 && force->pair_match(PAIR_NAME, 1, 1))
      error->all(FLERR,
                 "Compute {}: pair style {} is used more than once in pair_style {}; give "
                 "the instance as the last argument (compute ID group {} N)",
                 style, PAIR_NAME, current, style);
    error->all(FLERR,
               "Compute {} requires pair style {} (alone or in pair_style hybrid/overlay){}, "
               "but the pair style is '{}'",
               style, PAIR_NAME, nsub ? fmt::format(" with instance {}", nsub) : "", current);
  }
  return pair;
}

/* ---------------------------------------------------------------------- */

void ComputeStressAtomLubricatePastex::init()
{
  Pair *pair = find_pair();
  // pair_modify compute no: the pair style never tallies, vatom is empty
  if (pair->compute_flag == 0)
    error->all(FLERR, "Compute {}: pair style {} is switched off by 'pair_modify compute no'",
               style, PAIR_NAME);
  int dim;
  if (pair->extract("pastex_vatom_step", dim) == nullptr)
    error->all(FLERR,
               "Compute {}: the pair style {} in use comes from an older pastex plugin "
               "without per-atom virial stamps; restart the process so that the current "
               "plugin is loaded",
               style, PAIR_NAME);
}

/* ---------------------------------------------------------------------- */

void ComputeStressAtomLubricatePastex::compute_peratom()
{
  invoked_peratom = update->ntimestep;
  if (update->vflag_atom != invoked_peratom)
    error->all(FLERR, "Compute {}: per-atom virial was not tallied on needed timestep", style);

  // looked up again: the pair style may have been redefined since init()
  Pair *pair = find_pair();
  int dim;
  const bigint *step = (const bigint *) pair->extract("pastex_vatom_step", dim);
  const int *tally_nlocal = (const int *) pair->extract("pastex_vatom_nlocal", dim);
  const int *tally_nghost = (const int *) pair->extract("pastex_vatom_nghost", dim);
  if (!step || !tally_nlocal || !tally_nghost)
    error->all(FLERR, "Compute {}: the pair style {} in use has no per-atom virial stamps", style,
               PAIR_NAME);
  const int nlocal = atom->nlocal;
  const int nghost = atom->nghost;
  if (*step != update->ntimestep || *tally_nlocal != nlocal || *tally_nghost != nghost)
    error->all(FLERR,
               "Compute {}: the per-atom virial of pair style {} is not that of the current "
               "step and atoms (tallied on step {} for {} owned atoms, now step {} with {}); "
               "invoke it during a run, e.g. from fix ave/atom or a dump",
               style, PAIR_NAME, *step, *tally_nlocal, update->ntimestep, nlocal);

  // atom->nmax covers owned and ghost atoms; it grows (never shrinks) when
  // atoms are added or migrate, so the array follows it
  if (atom->nmax > nmax) {
    memory->destroy(stress);
    nmax = atom->nmax;
    memory->create(stress, nmax, 6, "stress/atom/lubricate/pastex:stress");
    array_atom = stress;
  }

  // newton on: a pair with a ghost j put half of its virial on j's ghost
  // row, to be sent to j's owner; newton off: every processor computes such
  // a pair and tallies only its own atom's half, so ghost rows stay unused
  // (the same rows as PairHybrid adds up into the total)
  const int newton_pair = force->newton_pair;
  const int ntotal = nlocal + (newton_pair ? nghost : 0);
  double **vatom = pair->vatom;
  if (ntotal > 0 && vatom == nullptr)
    error->all(FLERR, "Compute {}: pair style {} has no per-atom virial array", style,
               PAIR_NAME);
  for (int i = 0; i < ntotal; i++)
    for (int k = 0; k < 6; k++) stress[i][k] = vatom[i][k];

  if (newton_pair) comm->reverse_comm(this);

  // the sign of compute stress/atom: stress * volume = -virial
  const int *const mask = atom->mask;
  for (int i = 0; i < nlocal; i++) {
    if (mask[i] & groupbit) {
      for (int k = 0; k < 6; k++) stress[i][k] = -stress[i][k];
    } else {
      for (int k = 0; k < 6; k++) stress[i][k] = 0.0;
    }
  }
}

/* ---------------------------------------------------------------------- */

int ComputeStressAtomLubricatePastex::pack_reverse_comm(int n, int first, double *buf)
{
  int m = 0;
  for (int i = first; i < first + n; i++)
    for (int k = 0; k < 6; k++) buf[m++] = stress[i][k];
  return m;
}

/* ---------------------------------------------------------------------- */

void ComputeStressAtomLubricatePastex::unpack_reverse_comm(int n, int *list, double *buf)
{
  int m = 0;
  for (int i = 0; i < n; i++) {
    const int j = list[i];
    for (int k = 0; k < 6; k++) stress[j][k] += buf[m++];
  }
}

/* ---------------------------------------------------------------------- */

double ComputeStressAtomLubricatePastex::memory_usage()
{
  return (double) nmax * 6 * sizeof(double);
}
