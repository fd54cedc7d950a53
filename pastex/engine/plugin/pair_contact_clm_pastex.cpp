/* ----------------------------------------------------------------------
   pastex: Hookean contacts with critical-load friction, a LAMMPS plugin.

   pair_style contact/clm/pastex kn kt mu F_CL [lever contact|radius] [turn rotate|project]
   pair_coeff I J [mu [F_CL]]

   For a pair (i, j) with n = (x_i - x_j)/r and overlap delta = a_i + a_j - r
   > 0 (no force otherwise):

     F_n = kn delta                               normal force on i, along n
     v_tr = (v_i - v_j)_t - (a_i w_i + a_j w_j) x n   slip velocity
     F_t = -kt u, |F_t| <= mu F_n                  only while F_n > F_CL
     F_t = 0, u = 0                                while F_n <= F_CL
     T_i = -l_i (n x F_t),  T_j = -l_j (n x F_t),  F_j = -F_i

   the critical-load model of seed eq. 3.12 (Seto et al., PRL 2013; Mari et
   al., J. Rheol. 2014): a contact is frictionless unless it is pressed
   harder than F_CL. With F_CL = 0 it is the contact model of pastex's
   LAMMPS styles, no damping: the defaults, lever contact turn rotate, are
   pair_style granular (hooke kn 0 tangential linear_history kt 0 mu);
   lever radius turn project is pair_style gran/hooke/history kn kt 0 0 mu 0.

   lever contact (default): l = a - delta/2, the contact point.
   lever radius: l = a (seed eq. 4.3c).
   turn rotate (default): on an update step the stored u is first turned
     into the current tangent plane when its normal part matters,
     |u.n| kt > 1e-10 mu F_n, by removing the normal part and rescaling to
     the old length; then u += v_tr dt.
   turn project: on an update step u += v_tr dt, then the normal part of u
     is removed (no rescaling).

   In both, F_t = -kt u and, if |F_t| > mu F_n, F_t is scaled to mu F_n and
   u = -F_t / kt (a spring that slips keeps the length of the cap); the
   setup evaluation of a run (update->setupflag) does not add to u nor turn
   it. (The keyword values are no pair style names: hybrid/overlay splits
   its arguments at those.) Whenever an evaluation finds F_n <= F_CL the contact is frictionless
   and its u is dropped, so that friction that switches on again starts from
   an unstretched spring.

   The history u is kept here, in a hash map keyed on the ordered pair of
   atom tags (LAMMPS's own history machinery, fix neigh/history, is not in
   the headers a plugin can use); it holds the displacement of the atom of
   the lower tag. A contact that separates, leaves the neighbour list or is
   frictionless is dropped. With newton pair on (required) every pair is
   seen once per evaluation, on one rank. On several ranks the rank that
   computes a pair can change only where the neighbour lists are rebuilt
   (atoms migrate, the half list's owner of a pair across a boundary is
   chosen anew): there, before the forces, every rank's map is gathered on
   every rank (MPI_Allgatherv of tag pairs and displacements) and the
   evaluation's sweep then keeps on each rank the contacts it computes. The
   map is not written to restart files.
------------------------------------------------------------------------- */

#include "pair_contact_clm_pastex.h"

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "update.h"
#include "utils.h"

#include "pastex_radii.h"

#include <cmath>
#include <cstring>
#include <vector>
#include <mpi.h>

using namespace LAMMPS_NS;

namespace {
enum { LEVER_CONTACT = 0, LEVER_RADIUS = 1 };
enum { TURN_ROTATE = 0, TURN_PROJECT = 1 };
// threshold of the frame update of pair granular's linear_history
constexpr double FRAME_EPS = 1e-10;
}    // namespace

/* ---------------------------------------------------------------------- */

std::size_t PairContactClmPastex::PairKeyHash::operator()(const PairKey &k) const
{
  // a 64-bit mix of the two tags (splitmix64 finaliser)
  uint64_t z = (uint64_t) k.lo * 0x9E3779B97F4A7C15ULL ^ ((uint64_t) k.hi + 0x632BE59BD9B4E019ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return (std::size_t) (z ^ (z >> 31));
}

/* ---------------------------------------------------------------------- */

PairContactClmPastex::PairContactClmPastex(LAMMPS *lmp) : Pair(lmp)
{
  single_enable = 0;
  restartinfo = 0;
  writedata = 0;
  one_coeff = 0;
  kn = kt = mu_global = fcl_global = 0.0;
  lever = LEVER_CONTACT;
  turn = TURN_ROTATE;
  mu = fcl = nullptr;
  maxrad = nullptr;
  nstored = 0.0;
  ntouching = 0.0;
  ncall = 0;
}

/* ---------------------------------------------------------------------- */

PairContactClmPastex::~PairContactClmPastex()
{
  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(cutsq);
    memory->destroy(mu);
    memory->destroy(fcl);
    memory->destroy(maxrad);
  }
}

/* ---------------------------------------------------------------------- */

void PairContactClmPastex::allocate()
{
  allocated = 1;
  const int n = atom->ntypes + 1;
  memory->create(setflag, n, n, "pair:setflag");
  memory->create(cutsq, n, n, "pair:cutsq");
  memory->create(mu, n, n, "pair:mu");
  memory->create(fcl, n, n, "pair:fcl");
  memory->create(maxrad, n, "pair:maxrad");
  for (int i = 0; i < n; i++)
    for (int j = 0; j < n; j++) {
      setflag[i][j] = 0;
      mu[i][j] = fcl[i][j] = 0.0;
    }
}

/* ----------------------------------------------------------------------
   pair_style contact/clm/pastex kn kt mu F_CL [lever contact|radius] [turn rotate|project]
------------------------------------------------------------------------- */

void PairContactClmPastex::settings(int narg, char **arg)
{
  if (narg < 4 || narg % 2 != 0)
    error->all(FLERR, "Illegal pair_style contact/clm/pastex command: "
                      "kn kt mu F_CL [lever contact|radius] [turn rotate|project]");
  kn = utils::numeric(FLERR, arg[0], false, lmp);
  kt = utils::numeric(FLERR, arg[1], false, lmp);
  mu_global = utils::numeric(FLERR, arg[2], false, lmp);
  fcl_global = utils::numeric(FLERR, arg[3], false, lmp);
  if (kn <= 0.0 || kt <= 0.0)
    error->all(FLERR, "Pair contact/clm/pastex: kn and kt must be > 0");
  if (mu_global < 0.0) error->all(FLERR, "Pair contact/clm/pastex: mu must be >= 0");
  if (fcl_global < 0.0) error->all(FLERR, "Pair contact/clm/pastex: F_CL must be >= 0");
  lever = LEVER_CONTACT;
  turn = TURN_ROTATE;
  for (int k = 4; k < narg; k += 2) {
    const char *value = arg[k + 1];
    if (strcmp(arg[k], "lever") == 0) {
      if (strcmp(value, "contact") == 0)
        lever = LEVER_CONTACT;
      else if (strcmp(value, "radius") == 0)
        lever = LEVER_RADIUS;
      else
        error->all(FLERR, "Pair contact/clm/pastex: lever must be 'contact' or 'radius', not {}",
                   value);
    } else if (strcmp(arg[k], "turn") == 0) {
      if (strcmp(value, "rotate") == 0)
        turn = TURN_ROTATE;
      else if (strcmp(value, "project") == 0)
        turn = TURN_PROJECT;
      else
        error->all(FLERR, "Pair contact/clm/pastex: turn must be 'rotate' or 'project', not {}",
                   value);
    } else {
      error->all(FLERR, "Illegal pair_style contact/clm/pastex keyword {}: expected lever or turn",
                 arg[k]);
    }
  }
}

/* ----------------------------------------------------------------------
   pair_coeff I J [mu [F_CL]]
------------------------------------------------------------------------- */

void PairContactClmPastex::coeff(int narg, char **arg)
{
  if (narg < 2 || narg > 4)
    error->all(FLERR, "Incorrect args for pair coefficients: pair_coeff I J [mu [F_CL]]");
  if (!allocated) allocate();
  int ilo, ihi, jlo, jhi;
  utils::bounds(FLERR, arg[0], 1, atom->ntypes, ilo, ihi, error);
  utils::bounds(FLERR, arg[1], 1, atom->ntypes, jlo, jhi, error);
  const double mu_one = (narg >= 3) ? utils::numeric(FLERR, arg[2], false, lmp) : mu_global;
  const double fcl_one = (narg == 4) ? utils::numeric(FLERR, arg[3], false, lmp) : fcl_global;
  if (mu_one < 0.0) error->all(FLERR, "Pair contact/clm/pastex: mu must be >= 0");
  if (fcl_one < 0.0) error->all(FLERR, "Pair contact/clm/pastex: F_CL must be >= 0");
  int count = 0;
  for (int i = ilo; i <= ihi; i++)
    for (int j = MAX(jlo, i); j <= jhi; j++) {
      mu[i][j] = mu_one;
      fcl[i][j] = fcl_one;
      setflag[i][j] = 1;
      count++;
    }
  if (count == 0) error->all(FLERR, "Incorrect args for pair coefficients");
}

/* ----------------------------------------------------------------------
   the history is kept per pair of tags, each pair seen once, on one rank
------------------------------------------------------------------------- */

void PairContactClmPastex::init_style()
{
  if (!force->newton_pair)
    error->all(FLERR, "Pair contact/clm/pastex requires newton pair on (each contact must be "
                      "seen once per step for its history)");
  if (!atom->radius_flag || !atom->omega_flag || !atom->torque_flag)
    error->all(FLERR, "Pair contact/clm/pastex requires atom_style sphere (radius, omega, torque)");
  if (!atom->tag_enable)
    error->all(FLERR, "Pair contact/clm/pastex requires atom IDs (atom_modify id yes)");
  if (comm->ghost_velocity == 0)
    error->all(FLERR, "Pair contact/clm/pastex requires ghost velocities: use comm_modify vel yes");

  neighbor->add_request(this);    // half list

  const int ntypes = atom->ntypes;
  pastex::largest_radius_per_type(atom, world, maxrad);
  // a type without atoms yet gets the largest radius of all: a safe cutoff
  double rmax = 0.0;
  for (int t = 1; t <= ntypes; t++) rmax = MAX(rmax, maxrad[t]);
  for (int t = 1; t <= ntypes; t++)
    if (maxrad[t] <= 0.0) maxrad[t] = rmax;
}

/* ----------------------------------------------------------------------
   cutoff: sum of the largest radii of the two types (contacts only)
------------------------------------------------------------------------- */

double PairContactClmPastex::init_one(int i, int j)
{
  if (setflag[i][j] == 0) error->all(FLERR, "All pair contact/clm/pastex coeffs are not set");
  mu[j][i] = mu[i][j];
  fcl[j][i] = fcl[i][j];
  return maxrad[i] + maxrad[j];
}

/* ----------------------------------------------------------------------
   "nhistory": contacts held in the history after the last evaluation (the
   frictional ones); "ncontact": touching pairs in the last evaluation
------------------------------------------------------------------------- */

void *PairContactClmPastex::extract(const char *str, int &dim)
{
  dim = 0;
  if (strcmp(str, "nhistory") == 0) return (void *) &nstored;
  if (strcmp(str, "ncontact") == 0) return (void *) &ntouching;
  return nullptr;
}

/* ---------------------------------------------------------------------- */

void PairContactClmPastex::share_history()
{
  // each entry as 5 doubles: the two tags (exact in a double below 2^53) and u
  constexpr int WIDTH = 5;
  const int nprocs = comm->nprocs;
  std::vector<double> mine;
  mine.reserve(WIDTH * history.size());
  for (const auto &entry : history) {
    mine.push_back((double) entry.first.lo);
    mine.push_back((double) entry.first.hi);
    mine.insert(mine.end(), entry.second.u, entry.second.u + 3);
  }
  const int nmine = (int) mine.size();
  std::vector<int> counts(nprocs), offsets(nprocs, 0);
  MPI_Allgather(&nmine, 1, MPI_INT, counts.data(), 1, MPI_INT, world);
  bigint total = 0;
  for (int p = 0; p < nprocs; p++) {
    offsets[p] = (int) total;
    total += counts[p];
  }
  if (total > MAXSMALLINT)
    error->all(FLERR, "Pair contact/clm/pastex: {} contact histories are too many to share "
                      "between ranks", total / WIDTH);
  std::vector<double> all(total);
  MPI_Allgatherv(mine.data(), nmine, MPI_DOUBLE, all.data(), counts.data(), offsets.data(),
                 MPI_DOUBLE, world);
  history.clear();
  history.reserve(total / WIDTH);
  for (bigint k = 0; k < total; k += WIDTH) {
    const PairKey key{(tagint) all[k], (tagint) all[k + 1]};
    history[key] = Slip{{all[k + 2], all[k + 3], all[k + 4]}, 0};
  }
}

/* ---------------------------------------------------------------------- */

void PairContactClmPastex::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);
  ncall++;
  // the lists were rebuilt: a pair's contact may now be another rank's
  if (comm->nprocs > 1 && neighbor->ago == 0) share_history();

  double **x = atom->x;
  double **v = atom->v;
  double **f = atom->f;
  double **omega = atom->omega;
  double **torque = atom->torque;
  const double *const radius = atom->radius;
  const int *const type = atom->type;
  const tagint *const tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int newton_pair = force->newton_pair;
  const int update_history = update->setupflag ? 0 : 1;
  const double dt = update->dt;

  long touching = 0;
  const int inum = list->inum;
  const int *const ilist = list->ilist;
  const int *const numneigh = list->numneigh;
  int **const firstneigh = list->firstneigh;

  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    const double radi = radius[i];
    const int itype = type[i];
    const int *const jlist = firstneigh[i];
    const int jnum = numneigh[i];

    for (int jj = 0; jj < jnum; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      const int jtype = type[j];
      const double delx = x[i][0] - x[j][0];
      const double dely = x[i][1] - x[j][1];
      const double delz = x[i][2] - x[j][2];
      const double rsq = delx * delx + dely * dely + delz * delz;
      const double radj = radius[j];
      const double radsum = radi + radj;
      const bool swapped = tag[i] > tag[j];
      const PairKey key = swapped ? PairKey{tag[j], tag[i]} : PairKey{tag[i], tag[j]};

      if (rsq >= radsum * radsum) {
        // apart: no force, no history
        if (!history.empty()) history.erase(key);
        continue;
      }

      ++touching;
      const double r = sqrt(rsq);
      const double rinv = 1.0 / r;
      const double nx = delx * rinv, ny = dely * rinv, nz = delz * rinv;
      const double delta = radsum - r;
      const double fn = kn * delta;

      // slip velocity of i's surface past j's: translation minus the spin part
      const double vr0 = v[i][0] - v[j][0];
      const double vr1 = v[i][1] - v[j][1];
      const double vr2 = v[i][2] - v[j][2];
      const double vnn = vr0 * nx + vr1 * ny + vr2 * nz;
      const double wr0 = radi * omega[i][0] + radj * omega[j][0];
      const double wr1 = radi * omega[i][1] + radj * omega[j][1];
      const double wr2 = radi * omega[i][2] + radj * omega[j][2];
      const double vtr0 = vr0 - vnn * nx - (wr1 * nz - wr2 * ny);
      const double vtr1 = vr1 - vnn * ny - (wr2 * nx - wr0 * nz);
      const double vtr2 = vr2 - vnn * nz - (wr0 * ny - wr1 * nx);

      double fs0 = 0.0, fs1 = 0.0, fs2 = 0.0;
      const double fcrit = mu[itype][jtype] * fn;
      if (fn <= fcl[itype][jtype]) {
        // below the critical load: frictionless, the spring is released
        if (!history.empty()) history.erase(key);
      } else {
        auto ins = history.try_emplace(key, Slip{{0.0, 0.0, 0.0}, 0});
        Slip &slip = ins.first->second;
        if (slip.seen == ncall)
          error->one(FLERR, "Pair contact/clm/pastex: atoms {} and {} touch through two "
                            "periodic images; the box is too small for the contact history",
                     key.lo, key.hi);
        slip.seen = ncall;
        // the displacement of i relative to j
        const double sgn = swapped ? -1.0 : 1.0;
        double u0 = sgn * slip.u[0], u1 = sgn * slip.u[1], u2 = sgn * slip.u[2];
        double ulen_new = 0.0;    // |u| after the increment (hooke's test of a zero spring)
        if (turn == TURN_ROTATE) {
          if (update_history) {
            const double un = u0 * nx + u1 * ny + u2 * nz;
            if (fabs(un) * kt > FRAME_EPS * fcrit) {
              // turn into the tangent plane, keeping the length
              const double len0 = sqrt(u0 * u0 + u1 * u1 + u2 * u2);
              u0 -= un * nx;
              u1 -= un * ny;
              u2 -= un * nz;
              const double len1 = sqrt(u0 * u0 + u1 * u1 + u2 * u2);
              const double s = len1 > 0.0 ? len0 / len1 : 0.0;
              u0 *= s;
              u1 *= s;
              u2 *= s;
            }
            u0 += vtr0 * dt;
            u1 += vtr1 * dt;
            u2 += vtr2 * dt;
          }
          ulen_new = sqrt(u0 * u0 + u1 * u1 + u2 * u2);
        } else {
          if (update_history) {
            u0 += vtr0 * dt;
            u1 += vtr1 * dt;
            u2 += vtr2 * dt;
          }
          ulen_new = sqrt(u0 * u0 + u1 * u1 + u2 * u2);
          if (update_history) {
            // project onto the tangent plane
            const double un = u0 * nx + u1 * ny + u2 * nz;
            u0 -= un * nx;
            u1 -= un * ny;
            u2 -= un * nz;
          }
        }
        fs0 = -kt * u0;
        fs1 = -kt * u1;
        fs2 = -kt * u2;
        const double fsmag = sqrt(fs0 * fs0 + fs1 * fs1 + fs2 * fs2);
        if (fsmag > fcrit) {
          if (ulen_new != 0.0) {
            // Coulomb: the spring slips to the length of the cap
            const double s = fcrit / fsmag;
            fs0 *= s;
            fs1 *= s;
            fs2 *= s;
            u0 = -fs0 / kt;
            u1 = -fs1 / kt;
            u2 = -fs2 / kt;
          } else {
            fs0 = fs1 = fs2 = 0.0;
          }
        }
        slip.u[0] = sgn * u0;
        slip.u[1] = sgn * u1;
        slip.u[2] = sgn * u2;
      }

      const double fx = fn * nx + fs0;
      const double fy = fn * ny + fs1;
      const double fz = fn * nz + fs2;
      // n x F_t, the torque per unit lever on each sphere (with a minus)
      const double tx = ny * fs2 - nz * fs1;
      const double ty = nz * fs0 - nx * fs2;
      const double tz = nx * fs1 - ny * fs0;
      const double shift = (lever == LEVER_CONTACT) ? 0.5 * delta : 0.0;
      const double li = radi - shift, lj = radj - shift;

      f[i][0] += fx;
      f[i][1] += fy;
      f[i][2] += fz;
      torque[i][0] -= li * tx;
      torque[i][1] -= li * ty;
      torque[i][2] -= li * tz;
      if (newton_pair || j < nlocal) {
        f[j][0] -= fx;
        f[j][1] -= fy;
        f[j][2] -= fz;
        torque[j][0] -= lj * tx;
        torque[j][1] -= lj * ty;
        torque[j][2] -= lj * tz;
      }
      if (evflag) ev_tally_xyz(i, j, nlocal, newton_pair, 0.0, 0.0, fx, fy, fz, delx, dely, delz);
    }
  }

  // contacts the neighbour list no longer holds (or that were not touching)
  for (auto it = history.begin(); it != history.end();) {
    if (it->second.seen != ncall)
      it = history.erase(it);
    else
      ++it;
  }
  nstored = (double) history.size();
  ntouching = (double) touching;

  if (vflag_fdotr) virial_fdotr_compute();
}
