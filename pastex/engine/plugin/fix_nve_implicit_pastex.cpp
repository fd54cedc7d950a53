/* ----------------------------------------------------------------------
   pastex: time integration with the lubrication squeeze taken implicitly.

   fix ID group nve/implicit/pastex [tol T] [maxiter N]

   An explicit step of the squeeze dashpots c_ij = 6 pi eta A_sq(h) of
   lubricate/pastex is stable only while dt < 2 / lambda_max(M^-1 C): at
   h_min = 0.001 d_ij that is 10-20 times below the contact limit
   (docs/time-step.md). This fix integrates the squeeze backward in time and
   everything else forward (semi-implicit Euler), per step:

     1. spins and velocities from the explicit forces (contacts, the
        tangential lubrication, walls, drag; pair_style lubricate/pastex
        ... squeeze implicit leaves the normal squeeze out of f):
          omega += dt T / (0.4 m a^2),   m v* = m v + dt f
     2. the squeeze at the end of the step, for the velocities of the group:
          m_i v_i + dt sum_j c_ij ((v_i - v_j).n_ij) n_ij = m_i v*_i
        with c_ij and n_ij at the start of the step; atoms outside the group
        (frozen walls, a moved ram) enter with their known velocity. The
        matrix is symmetric positive definite: conjugate gradients with a
        Jacobi preconditioner, from the velocities of the previous step,
        to a relative residual tol (default 1e-10);
     3. x += dt v.

   The backward step is stable at any dt and, unlike an exponential
   integrator, keeps the overdamped limit exact: a pair pushed together by a
   steady force F approaches at F / c whatever dt c / m is. The other forces
   keep their own limits (contact stiffness, the tangential and pump terms,
   which are ~ln(1/xi) instead of 1/xi). The squeeze force of the step is
   -c (v_i - v_j).n n at its end velocities: lubricate/pastex still tallies
   it in its virial (and so in compute stress/atom/lubricate/pastex) from the
   velocities, so the stresses need no change.

   Periodic images across a sheared boundary (fix deform remap v) have the
   shear velocity added, as LAMMPS's own ghost velocities do; in parallel the
   pairs and the matrix-vector products use forward and reverse
   communication like a pair style (newton pair on or off).
------------------------------------------------------------------------- */

#include "fix_nve_implicit_pastex.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "update.h"
#include "utils.h"

#include "pair_lubricate_pastex.h"

#include <cmath>
#include <cstring>
#include <mpi.h>

using namespace LAMMPS_NS;
using namespace FixConst;

static constexpr double INERTIA = 0.4;    // moment of inertia of a sphere / (m a^2)
static constexpr double PI = 3.14159265358979323846;

/* ---------------------------------------------------------------------- */

FixNVEImplicitPastex::FixNVEImplicitPastex(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), list(nullptr), pair(nullptr), npairs(0), serial(0),
    comm_array(nullptr), comm_offsets(0), last_iterations(0), last_residual(0.0), failures(0),
    total_iterations(0), solves(0)
{
  if (!atom->radius_flag || !atom->rmass_flag || !atom->omega_flag || !atom->torque_flag)
    error->all(FLERR, "Fix nve/implicit/pastex requires atom style sphere");
  tol = 1.0e-10;
  maxiter = 500;
  int iarg = 3;
  while (iarg < narg) {
    if (iarg + 1 >= narg)
      error->all(FLERR, "Illegal fix nve/implicit/pastex command: '{}' needs a value", arg[iarg]);
    if (strcmp(arg[iarg], "tol") == 0) {
      tol = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
      if (tol <= 0.0 || tol >= 1.0)
        error->all(FLERR, "Fix nve/implicit/pastex: tol must be in (0, 1)");
    } else if (strcmp(arg[iarg], "maxiter") == 0) {
      maxiter = utils::inumeric(FLERR, arg[iarg + 1], false, lmp);
      if (maxiter < 1) error->all(FLERR, "Fix nve/implicit/pastex: maxiter must be >= 1");
    } else {
      error->all(FLERR, "Illegal fix nve/implicit/pastex keyword '{}': expected tol or maxiter",
                 arg[iarg]);
    }
    iarg += 2;
  }
  time_integrate = 1;
  comm_forward = 3;
  comm_reverse = 3;
  vector_flag = 1;
  size_vector = 4;
  extvector = 0;
}

/* ---------------------------------------------------------------------- */

FixNVEImplicitPastex::~FixNVEImplicitPastex() = default;

/* ---------------------------------------------------------------------- */

int FixNVEImplicitPastex::setmask()
{
  return INITIAL_INTEGRATE;
}

/* ---------------------------------------------------------------------- */

void FixNVEImplicitPastex::init()
{
  pair = dynamic_cast<PairLubricatePastex *>(force->pair_match("lubricate/pastex", 1));
  if (pair == nullptr)
    error->all(FLERR, "Fix nve/implicit/pastex requires pair_style lubricate/pastex (alone or "
                      "in hybrid/overlay, once)");
  if (!pair->implicit_squeeze)
    error->all(FLERR, "Fix nve/implicit/pastex requires pair_style lubricate/pastex ... squeeze "
                      "implicit (else the squeeze would act twice)");
  if (comm->ghost_velocity == 0)
    error->all(FLERR, "Fix nve/implicit/pastex requires ghost velocities: comm_modify vel yes");
  neighbor->add_request(this);    // half list, as the pair style's
}

void FixNVEImplicitPastex::init_list(int /*id*/, NeighList *ptr)
{
  list = ptr;
}

/* ---------------------------------------------------------------------- */

void FixNVEImplicitPastex::grow_atoms()
{
  const size_t n = 3 * static_cast<size_t>(atom->nmax);
  if (n <= work_p.size()) return;
  for (auto *a : {&work_p, &work_q, &known, &rhs, &res, &zvec, &diag}) a->resize(n);
}

/* ----------------------------------------------------------------------
   the lubricated pairs with at least one atom of the group, at the
   positions of the start of the step; k = dt ftm2v 6 pi eta A_sq [mass]
------------------------------------------------------------------------- */

void FixNVEImplicitPastex::build_pairs(double dtk)
{
  const double *const x = atom->x[0];
  const double *const radius = atom->radius;
  const int *const type = atom->type;
  const int *const mask = atom->mask;
  const tagint *const tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int newton = force->newton_pair;
  const int inum = list->inum;
  const int *const ilist = list->ilist;
  const int *const numneigh = list->numneigh;
  int **const firstneigh = list->firstneigh;

  int total = 0;
  for (int ii = 0; ii < inum; ii++) total += numneigh[ilist[ii]];
  if (static_cast<size_t>(total) > pair_k.size()) {
    pair_i.resize(total);
    pair_j.resize(total);
    pair_both.resize(total);
    pair_k.resize(total);
    pair_g.resize(total);
    pair_n.resize(3 * static_cast<size_t>(total));
  }

  npairs = 0;
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    const int gi = mask[i] & groupbit;
    const int *const jlist = firstneigh[i];
    const int jnum = numneigh[i];
    for (int jj = 0; jj < jnum; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      if (!gi && !(mask[j] & groupbit)) continue;
      const double delx = x[3 * i] - x[3 * j];
      const double dely = x[3 * i + 1] - x[3 * j + 1];
      const double delz = x[3 * i + 2] - x[3 * j + 2];
      const double rsq = delx * delx + dely * dely + delz * delz;
      const double c = pair->squeeze_coeff(rsq, radius[i], radius[j], type[i], type[j]);
      if (c <= 0.0) continue;
      const double rinv = 1.0 / sqrt(rsq);
      const double nx = delx * rinv, ny = dely * rinv, nz = delz * rinv;
      const double *const gi = known.data() + 3 * i;
      const double *const gj = known.data() + 3 * j;
      int jj_owner = j;
      if (serial && j >= nlocal) {
        // a periodic image: its owner is here (the map points to owned atoms)
        jj_owner = atom->map(tag[j]);
        if (jj_owner < 0 || jj_owner >= nlocal)
          error->one(FLERR, "Fix nve/implicit/pastex: the owner of image atom {} is missing",
                     tag[j]);
      }
      pair_i[npairs] = i;
      pair_j[npairs] = jj_owner;
      pair_both[npairs] = (newton || j < nlocal) ? 1 : 0;
      pair_k[npairs] = dtk * c;
      pair_n[3 * npairs] = nx;
      pair_n[3 * npairs + 1] = ny;
      pair_n[3 * npairs + 2] = nz;
      pair_g[npairs] = (gi[0] - gj[0]) * nx + (gi[1] - gj[1]) * ny + (gi[2] - gj[2]) * nz;
      npairs++;
    }
  }
}

/* ----------------------------------------------------------------------
   communication of a 3-vector per atom: forward copies owned values to the
   ghosts (with the shear velocity of a sheared image added when offsets is
   set), reverse adds the ghosts' values to their owners (newton pair only:
   without it every pair is seen, and summed, by the owners of both atoms)
------------------------------------------------------------------------- */

void FixNVEImplicitPastex::forward(double *array, int offsets)
{
  if (serial && !offsets) return;    // the pairs point at owned atoms only
  comm_array = array;
  comm_offsets = offsets;
  comm->forward_comm(this, 3);
}

void FixNVEImplicitPastex::reverse(double *array)
{
  if (serial || !force->newton_pair) return;
  comm_array = array;
  comm->reverse_comm(this, 3);
}

int FixNVEImplicitPastex::pack_forward_comm(int n, int *plist, double *buf, int pbc_flag,
                                            int *pbc)
{
  int m = 0;
  double dvx = 0.0, dvy = 0.0, dvz = 0.0;
  const int shifted = comm_offsets && pbc_flag && domain->deform_vremap;
  if (shifted) {
    const double *const h_rate = domain->h_rate;
    dvx = pbc[0] * h_rate[0] + pbc[5] * h_rate[5] + pbc[4] * h_rate[4];
    dvy = pbc[1] * h_rate[1] + pbc[3] * h_rate[3];
    dvz = pbc[2] * h_rate[2];
  }
  const int *const mask = atom->mask;
  for (int i = 0; i < n; i++) {
    const int j = plist[i];
    const double *const a = comm_array + 3 * j;
    const int add = shifted && (mask[j] & domain->deform_groupbit);
    buf[m++] = a[0] + (add ? dvx : 0.0);
    buf[m++] = a[1] + (add ? dvy : 0.0);
    buf[m++] = a[2] + (add ? dvz : 0.0);
  }
  return m;
}

void FixNVEImplicitPastex::unpack_forward_comm(int n, int first, double *buf)
{
  double *a = comm_array + 3 * first;
  for (int m = 0; m < 3 * n; m++) a[m] = buf[m];
}

int FixNVEImplicitPastex::pack_reverse_comm(int n, int first, double *buf)
{
  const double *a = comm_array + 3 * first;
  for (int m = 0; m < 3 * n; m++) buf[m] = a[m];
  return 3 * n;
}

void FixNVEImplicitPastex::unpack_reverse_comm(int n, int *plist, double *buf)
{
  int m = 0;
  for (int i = 0; i < n; i++) {
    double *const a = comm_array + 3 * plist[i];
    a[0] += buf[m++];
    a[1] += buf[m++];
    a[2] += buf[m++];
  }
}

/* ----------------------------------------------------------------------
   q = A p on the owned atoms of the group (q = 0 elsewhere), A = M + the
   squeeze network; p of atoms outside the group is taken as 0
------------------------------------------------------------------------- */

void FixNVEImplicitPastex::apply(const double *p, double *q)
{
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;
  const int *const mask = atom->mask;
  const double *const rmass = atom->rmass;

  for (int i = 0; i < nlocal; i++) {
    const int g = mask[i] & groupbit;
    for (int k = 0; k < 3; k++) work_p[3 * i + k] = g ? p[3 * i + k] : 0.0;
  }
  forward(work_p.data(), 0);
  const int nused = serial ? nlocal : nall;
  for (int m = 0; m < 3 * nused; m++) work_q[m] = 0.0;
  for (int i = 0; i < nlocal; i++)
    if (mask[i] & groupbit)
      for (int k = 0; k < 3; k++) work_q[3 * i + k] = rmass[i] * work_p[3 * i + k];
  for (int e = 0; e < npairs; e++) {
    const int i = pair_i[e], j = pair_j[e];
    const double *const n = pair_n.data() + 3 * e;
    const double *const pi = work_p.data() + 3 * i;
    const double *const pj = work_p.data() + 3 * j;
    const double t = pair_k[e] * ((pi[0] - pj[0]) * n[0] + (pi[1] - pj[1]) * n[1] +
                                  (pi[2] - pj[2]) * n[2]);
    if (mask[i] & groupbit) {
      work_q[3 * i] += t * n[0];
      work_q[3 * i + 1] += t * n[1];
      work_q[3 * i + 2] += t * n[2];
    }
    if ((mask[j] & groupbit) && pair_both[e]) {
      work_q[3 * j] -= t * n[0];
      work_q[3 * j + 1] -= t * n[1];
      work_q[3 * j + 2] -= t * n[2];
    }
  }
  reverse(work_q.data());
  for (int i = 0; i < nlocal; i++) {
    const int g = mask[i] & groupbit;
    for (int k = 0; k < 3; k++) q[3 * i + k] = g ? work_q[3 * i + k] : 0.0;
  }
}

void FixNVEImplicitPastex::reduce(double *values, int n)
{
  if (comm->nprocs == 1) return;
  double all[3];
  MPI_Allreduce(values, all, n, MPI_DOUBLE, MPI_SUM, world);
  for (int k = 0; k < n; k++) values[k] = all[k];
}

/* ---------------------------------------------------------------------- */

void FixNVEImplicitPastex::initial_integrate(int /*vflag*/)
{
  grow_atoms();
  const double dt = update->dt;
  const double dtf = dt * force->ftm2v;
  double **x = atom->x;
  double **v = atom->v;
  double **f = atom->f;
  double **omega = atom->omega;
  double **torque = atom->torque;
  const double *const radius = atom->radius;
  const double *const rmass = atom->rmass;
  const int *const mask = atom->mask;
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;

  // 1. explicit forces and torques; b = m v + dt f, the known velocities
  for (int i = 0; i < nlocal; i++) {
    if (mask[i] & groupbit) {
      const double dtirot = dtf / (INERTIA * radius[i] * radius[i] * rmass[i]);
      for (int k = 0; k < 3; k++) {
        omega[i][k] += dtirot * torque[i][k];
        rhs[3 * i + k] = rmass[i] * v[i][k] + dtf * f[i][k];
        known[3 * i + k] = 0.0;
      }
    } else {
      for (int k = 0; k < 3; k++) {
        rhs[3 * i + k] = 0.0;
        known[3 * i + k] = v[i][k];
      }
    }
  }
  // the ghosts' positions as the owners' now are: fix deform (remap x, at the
  // end of the last step) has moved the owners since the last force compute
  if (domain->deform_flag) comm->forward_comm();
  serial = (comm->nprocs == 1 && atom->map_style != 0) ? 1 : 0;
  forward(known.data(), 1);    // ghosts: the owner's known part, plus a sheared image's offset
  build_pairs(dtf * 6.0 * PI * pair->viscosity());

  // 2a. the known velocities' share of each pair moves to b; the diagonal of A
  for (int m = 0; m < 3 * nall; m++) work_q[m] = 0.0;
  for (int m = 0; m < 3 * nall; m++) work_p[m] = 0.0;
  for (int e = 0; e < npairs; e++) {
    const int i = pair_i[e], j = pair_j[e];
    const double *const n = pair_n.data() + 3 * e;
    const double kk = pair_k[e];
    const double t = kk * pair_g[e];
    if (mask[i] & groupbit)
      for (int k = 0; k < 3; k++) {
        work_q[3 * i + k] -= t * n[k];
        work_p[3 * i + k] += kk * n[k] * n[k];
      }
    if ((mask[j] & groupbit) && pair_both[e])
      for (int k = 0; k < 3; k++) {
        work_q[3 * j + k] += t * n[k];
        work_p[3 * j + k] += kk * n[k] * n[k];
      }
  }
  reverse(work_q.data());
  reverse(work_p.data());
  for (int i = 0; i < nlocal; i++)
    for (int k = 0; k < 3; k++) {
      const int g = mask[i] & groupbit;
      rhs[3 * i + k] = g ? rhs[3 * i + k] + work_q[3 * i + k] : 0.0;
      diag[3 * i + k] = g ? 1.0 / (rmass[i] + work_p[3 * i + k]) : 0.0;    // 1/D
    }

  // 2b. preconditioned conjugate gradients for the group's velocities, from v;
  // diag holds 1/D for the group and 0 elsewhere, so that the residual and
  // the direction of atoms outside the group stay 0 without a test
  double *const vv = v[0];
  double *const dir = zvec.data();
  apply(vv, res.data());
  double sums[3] = {0.0, 0.0, 0.0};    // b.b, r.r, r.z
  for (int m = 0; m < 3 * nlocal; m++) {
    const double r = rhs[m] - res[m];
    res[m] = r;
    dir[m] = r * diag[m];
    sums[0] += rhs[m] * rhs[m];
    sums[1] += r * r;
    sums[2] += r * dir[m];
  }
  reduce(sums, 3);
  const double bb = sums[0];
  double rr = sums[1], rz = sums[2];
  const double tol2 = tol * tol * bb;
  int it = 0;
  if (bb > 0.0 && rr > tol2) {
    double *const aq = rhs.data();    // b is not needed again: A p goes here
    for (it = 1; it <= maxiter; it++) {
      apply(dir, aq);
      double pq = 0.0;
      for (int m = 0; m < 3 * nlocal; m++) pq += dir[m] * aq[m];
      reduce(&pq, 1);
      if (!(pq > 0.0)) break;    // A is positive definite: only round-off
      const double alpha = rz / pq;
      double next[2] = {0.0, 0.0};    // r.r, r.z
      for (int m = 0; m < 3 * nlocal; m++) {
        vv[m] += alpha * dir[m];
        const double r = res[m] - alpha * aq[m];
        res[m] = r;
        next[0] += r * r;
        next[1] += r * r * diag[m];
      }
      reduce(next, 2);
      rr = next[0];
      if (rr <= tol2) break;
      const double beta = next[1] / rz;
      rz = next[1];
      for (int m = 0; m < 3 * nlocal; m++) dir[m] = res[m] * diag[m] + beta * dir[m];
    }
    if (it > maxiter) {
      it = maxiter;
      if (failures++ == 0 && comm->me == 0)
        error->warning(FLERR,
                       "Fix nve/implicit/pastex: the squeeze solve stopped at maxiter = {} "
                       "with relative residual {:.3g} (tol {:.3g}) at step {}",
                       maxiter, sqrt(rr / bb), tol, update->ntimestep);
    }
  }
  const double rnorm = sqrt(rr), bnorm = sqrt(bb);
  last_iterations = it;
  last_residual = bnorm > 0.0 ? rnorm / bnorm : 0.0;
  total_iterations += it;
  solves++;

  // 3. positions with the end-of-step velocities
  for (int i = 0; i < nlocal; i++)
    if (mask[i] & groupbit)
      for (int k = 0; k < 3; k++) x[i][k] += dt * v[i][k];
}

/* ----------------------------------------------------------------------
   0: iterations of the last solve, 1: its relative residual, 2: solves
   that stopped at maxiter so far, 3: iterations per solve since the fix
   was defined
------------------------------------------------------------------------- */

double FixNVEImplicitPastex::compute_vector(int n)
{
  if (n == 0) return last_iterations;
  if (n == 1) return last_residual;
  if (n == 2) return failures;
  return solves > 0 ? static_cast<double>(total_iterations) / solves : 0.0;
}

double FixNVEImplicitPastex::memory_usage()
{
  return 7.0 * work_p.size() * sizeof(double) +
      pair_k.size() * (3.0 * sizeof(int) + 5.0 * sizeof(double));
}
