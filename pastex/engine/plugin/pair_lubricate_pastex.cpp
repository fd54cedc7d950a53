/* ----------------------------------------------------------------------
   pastex: pairwise lubrication between unequal spheres, a LAMMPS plugin.

   pair_style lubricate/pastex eta_f h_min h_max full|simple|jeffrey
   pair_coeff I J [cutoff]

   For each pair (i, j) with n = (x_i - x_j)/r, gap h = r - a_i - a_j,
   d_ij = 2 a_i a_j/(a_i + a_j) and h < h_max d_ij:
     h_eff = max(h, h_min d_ij)               (seed eq. 3.10)
     xi    = 2 h_eff / (a_i + a_j)            symmetric gap (Jeffrey & Onishi 1984)
     dv    = v_i - v_j - (a_i w_i + a_j w_j) x n   surface velocity difference
     F_i   = -6 pi eta [A_sq (dv.n) n + A_sh (dv - (dv.n) n)],   F_j = -F_i
     T_i   = (-a_i n) x F_i - 8 pi eta A_pu,i (w_i - w_j)_t
     T_j   = ( a_j n) x F_j - 8 pi eta A_pu,j (w_j - w_i)_t
   full   (seed eq. 3.8-3.9, written in xi; beta = a_j/a_i):
     A_sq = a_i [2 b^2/(1+b)^3 / xi + b(1+7b+b^2)/(5(1+b)^3) ln(1/xi)
                 + (1+18b-29b^2+18b^3+b^4)/(42(1+b)^3) xi ln(1/xi)]
     A_sh = a_i [4b(2+b+2b^2)/(15(1+b)^3) ln(1/xi)
                 + 2(16-45b+58b^2-45b^3+16b^4)/(375(1+b)^3) xi ln(1/xi)]
     A_pu,i = a_i^3 [b(4+b)/(10(1+b)^2) ln(1/xi)
                 + (32-33b+83b^2+43b^3)/(500(1+b)^2) xi ln(1/xi)]
     A_sq and A_sh are symmetric in (a_i, a_j): one force serves both
     particles (this is what LAMMPS's lubricate/poly misses, lammps #1933,
     because it expands in h/a_i). A_pu,j is A_pu,i with i and j swapped.
   simple (seed eq. 2.2):
     A_sq = d_ij^2 / (4 h_eff)
     A_sh = (2 d_ij / 15)(1 + d_ij/(d_i+d_j) + ((d_i-d_j)/(d_i+d_j))^2) ln(1/xi)
     no pump term.
   jeffrey: A_sq and A_sh of full; the tangential terms use lever arms
     alpha_i = a_i (4 + b)(1 + b) / (2 (2 + b + 2 b^2)) instead of a_i
     (in dv and in the torques), and a symmetric pump
     A_pu = (3/4) a_i^3 b^3 / ((1 + b)(2 + b + 2 b^2)) ln(1/xi):
     this reproduces Jeffrey & Onishi's ln(1/xi) terms of Y^A, Y^B and Y^C
     exactly and gives a symmetric (reciprocal) resistance matrix; for
     equal spheres only the pump differs from full (3/40 a^3 vs 1/8 a^3).

   The derivation, units and the differences from the seed's printed
   formulas are in docs/lubrication.md of pastex.
------------------------------------------------------------------------- */

#include "pair_lubricate_pastex.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "update.h"
#include "utils.h"

#include "pastex_radii.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <mpi.h>

using namespace LAMMPS_NS;

static constexpr double PASTEX_PI = 3.14159265358979323846;

/* ---------------------------------------------------------------------- */

PairLubricatePastex::PairLubricatePastex(LAMMPS *lmp) : Pair(lmp)
{
  single_enable = 0;
  restartinfo = 0;
  writedata = 0;
  one_coeff = 0;
  eta = hmin = hmax = 0.0;
  model = FULL;
  velocity = SURFACE;
  cut_user = nullptr;
  maxrad = nullptr;
  table = nullptr;
  active = nullptr;
  maxactive = 0;
  vatom_step = -1;
  implicit_squeeze = 0;
  implicit_groupbit = 0;
  vatom_nlocal = vatom_nghost = -1;
}

/* ---------------------------------------------------------------------- */

PairLubricatePastex::~PairLubricatePastex()
{
  memory->destroy(active);
  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(cutsq);
    memory->destroy(cut_user);
    memory->destroy(maxrad);
    int n = atom->ntypes + 1;
    for (int i = 0; i < n; i++) delete[] table[i];
    delete[] table;
  }
}

/* ---------------------------------------------------------------------- */

void PairLubricatePastex::allocate()
{
  allocated = 1;
  const int n = atom->ntypes + 1;
  memory->create(setflag, n, n, "pair:setflag");
  memory->create(cutsq, n, n, "pair:cutsq");
  memory->create(cut_user, n, n, "pair:cut_user");
  memory->create(maxrad, n, "pair:maxrad");
  table = new Coeffs *[n];
  for (int i = 0; i < n; i++) table[i] = new Coeffs[n];
  for (int i = 0; i < n; i++)
    for (int j = 0; j < n; j++) {
      setflag[i][j] = 0;
      cut_user[i][j] = 0.0;
    }
}

/* ----------------------------------------------------------------------
   pair_style lubricate/pastex eta_f h_min h_max full|simple|jeffrey
              [velocity surface|centre]
------------------------------------------------------------------------- */

void PairLubricatePastex::settings(int narg, char **arg)
{
  if (narg < 4 || narg % 2 != 0)
    error->all(FLERR,
               "Illegal pair_style lubricate/pastex command: expected eta_f h_min h_max "
               "full|simple|jeffrey [velocity surface|centre] [squeeze explicit|implicit]");
  eta = utils::numeric(FLERR, arg[0], false, lmp);
  hmin = utils::numeric(FLERR, arg[1], false, lmp);
  hmax = utils::numeric(FLERR, arg[2], false, lmp);
  if (strcmp(arg[3], "full") == 0)
    model = FULL;
  else if (strcmp(arg[3], "simple") == 0)
    model = SIMPLE;
  else if (strcmp(arg[3], "jeffrey") == 0)
    model = JEFFREY;
  else
    error->all(FLERR, "Pair lubricate/pastex model must be 'full', 'simple' or 'jeffrey', not '{}'",
               arg[3]);
  velocity = SURFACE;
  implicit_squeeze = 0;
  for (int iarg = 4; iarg < narg; iarg += 2) {
    if (strcmp(arg[iarg], "velocity") == 0) {
      if (strcmp(arg[iarg + 1], "surface") == 0)
        velocity = SURFACE;
      else if (strcmp(arg[iarg + 1], "centre") == 0)
        velocity = CENTRE;
      else
        error->all(FLERR, "Pair lubricate/pastex velocity must be 'surface' or 'centre', not '{}'",
                   arg[iarg + 1]);
    } else if (strcmp(arg[iarg], "squeeze") == 0) {
      if (strcmp(arg[iarg + 1], "explicit") == 0)
        implicit_squeeze = 0;
      else if (strcmp(arg[iarg + 1], "implicit") == 0)
        implicit_squeeze = 1;
      else
        error->all(FLERR,
                   "Pair lubricate/pastex squeeze must be 'explicit' or 'implicit', not '{}'",
                   arg[iarg + 1]);
    } else {
      error->all(FLERR,
                 "Illegal pair_style lubricate/pastex keyword '{}': expected velocity or squeeze",
                 arg[iarg]);
    }
  }
  if (eta <= 0.0) error->all(FLERR, "Pair lubricate/pastex: eta_f must be > 0");
  if (hmin <= 0.0) error->all(FLERR, "Pair lubricate/pastex: h_min must be > 0");
  if (hmax <= hmin) error->all(FLERR, "Pair lubricate/pastex: h_max must be > h_min");
  // xi = 2 h/(a_i+a_j) <= h/d_ij * d_ij*2/(a_i+a_j) <= h_max: keep ln(1/xi) > 0
  if (hmax >= 1.0) error->all(FLERR, "Pair lubricate/pastex: h_max must be < 1 (units of d_ij)");
}

/* ----------------------------------------------------------------------
   pair_coeff I J [cutoff]; cutoff (absolute centre distance) only widens
   the automatic cutoff, e.g. for types that have no atoms yet at init
------------------------------------------------------------------------- */

void PairLubricatePastex::coeff(int narg, char **arg)
{
  if (narg != 2 && narg != 3)
    error->all(FLERR, "Incorrect args for pair coefficients: pair_coeff I J [cutoff]");
  if (!allocated) allocate();

  int ilo, ihi, jlo, jhi;
  utils::bounds(FLERR, arg[0], 1, atom->ntypes, ilo, ihi, error);
  utils::bounds(FLERR, arg[1], 1, atom->ntypes, jlo, jhi, error);
  double cut_one = 0.0;
  if (narg == 3) cut_one = utils::numeric(FLERR, arg[2], false, lmp);

  int count = 0;
  for (int i = ilo; i <= ihi; i++) {
    for (int j = MAX(jlo, i); j <= jhi; j++) {
      cut_user[i][j] = cut_one;
      setflag[i][j] = 1;
      count++;
    }
  }
  if (count == 0) error->all(FLERR, "Incorrect args for pair coefficients");
}

/* ---------------------------------------------------------------------- */

void PairLubricatePastex::init_style()
{
  if (!atom->radius_flag || !atom->omega_flag || !atom->torque_flag)
    error->all(FLERR, "Pair lubricate/pastex requires atom_style sphere (radius, omega, torque)");
  if (comm->ghost_velocity == 0)
    error->all(FLERR, "Pair lubricate/pastex requires ghost velocities: use comm_modify vel yes");

  neighbor->add_request(this);    // half list, newton on or off
  type_radii();
  implicit_groupbit = 0;
  if (implicit_squeeze) {
    const auto fixes = modify->get_fix_by_style("^nve/implicit/pastex$");
    if (fixes.empty())
      error->all(FLERR, "Pair lubricate/pastex squeeze implicit needs fix nve/implicit/pastex "
                        "to integrate the squeeze (without it the squeeze force is lost)");
    if (fixes.size() > 1)
      error->all(FLERR, "Pair lubricate/pastex squeeze implicit: one fix nve/implicit/pastex");
    implicit_groupbit = fixes[0]->groupbit;
  }
}

/* ---------------------------------------------------------------------- */

double PairLubricatePastex::squeeze_coeff(double rsq, double radi, double radj, int itype,
                                          int jtype)
{
  Coeffs cpair;
  const Coeffs *c = &table[itype][jtype];
  if (radi != c->ri || radj != c->rj) {
    pair_coeffs(radi, radj, model, hmax, cpair);
    c = &cpair;
  }
  if (rsq >= c->rout2) return 0.0;
  double h = sqrt(rsq) - c->radsum;
  const double hfloor = hmin * c->dij;
  if (h < hfloor) h = hfloor;
  const double xi = h * c->inv_radsum2;
  return c->squeeze(h, xi, -log(xi));
}

/* ----------------------------------------------------------------------
   Lees-Edwards needs the shear velocity on the periodic images: a fix deform
   without "remap v" leaves ghost velocities unshifted (Domain::init has set
   the flags by the time setup() runs, unlike init_style())
------------------------------------------------------------------------- */

void PairLubricatePastex::setup()
{
  if (domain->deform_flag && !domain->deform_vremap && comm->me == 0)
    error->warning(FLERR,
                   "Pair lubricate/pastex with fix deform without 'remap v': the relative "
                   "velocities of pairs across a sheared boundary miss the shear rate");
}

/* ----------------------------------------------------------------------
   largest radius of every type over all processors; the
   coefficients for the largest radii are tabulated: in the usual case of
   one radius per type the inner loop then does no rational algebra, and a
   pair whose radii differ from the table's is computed on the fly
------------------------------------------------------------------------- */

void PairLubricatePastex::type_radii()
{
  const int ntypes = atom->ntypes;
  pastex::largest_radius_per_type(atom, world, maxrad);

  for (int i = 1; i <= ntypes; i++)
    for (int j = 1; j <= ntypes; j++) {
      if (maxrad[i] > 0.0 && maxrad[j] > 0.0) {
        pair_coeffs(maxrad[i], maxrad[j], model, hmax, table[i][j]);
      } else {
        // never matches: computed per pair; no early reject
        table[i][j].ri = table[i][j].rj = -1.0;
        table[i][j].rout2 = std::numeric_limits<double>::max();
      }
    }
}

/* ----------------------------------------------------------------------
   cutoff: largest radii of both types plus h_max d_ij of those radii
   (d_ij grows with either radius, so this bounds every pair of the types)
------------------------------------------------------------------------- */

double PairLubricatePastex::init_one(int i, int j)
{
  if (setflag[i][j] == 0) error->all(FLERR, "All pair lubricate/pastex coeffs are not set");
  const double ri = maxrad[i], rj = maxrad[j];
  double cut = 0.0;
  if (ri > 0.0 && rj > 0.0) cut = ri + rj + hmax * 2.0 * ri * rj / (ri + rj);
  cut = MAX(cut, cut_user[i][j]);
  cut_user[j][i] = cut_user[i][j];
  return cut;
}

/* ----------------------------------------------------------------------
   resistance coefficients of one pair in terms of s = a_i + a_j and
   p = a_i a_j, which makes the symmetry of A_sq and A_sh explicit:
     2 a_i b^2/(1+b)^3 / xi             = p^2 / (s^2 h)
     a_i b(1+7b+b^2)/(5(1+b)^3)         = p (s^2 + 5p) / (5 s^3)
     a_i (1+18b-29b^2+18b^3+b^4)/(1+b)^3 = (s^4 + 14 s^2 p - 63 p^2) / s^3
     a_i 4b(2+b+2b^2)/(15(1+b)^3)        = 4 p (2 s^2 - 3 p) / (15 s^3)
     a_i (16-45b+58b^2-45b^3+16b^4)/(1+b)^3 = (16 s^4 - 109 s^2 p + 180 p^2)/s^3
------------------------------------------------------------------------- */

void PairLubricatePastex::pair_coeffs(double ri, double rj, int model, double hmax, Coeffs &c)
{
  c.ri = ri;
  c.rj = rj;
  const double s = ri + rj;
  const double p = ri * rj;
  const double s2 = s * s;
  const double is3 = 1.0 / (s2 * s);
  c.radsum = s;
  c.dij = 2.0 * p / s;
  c.rout2 = (s + hmax * c.dij) * (s + hmax * c.dij);
  c.inv_radsum2 = 2.0 / s;
  // the force acts where the surfaces are closest: lever arms a_i, a_j
  c.lev_i = ri;
  c.lev_j = rj;
  if (model == FULL || model == JEFFREY) {
    // seed eq. 3.9a, Jeffrey & Onishi (1984) X^A_11 near-field form
    c.sq0 = p * p / s2;
    c.sq1 = p * (s2 + 5.0 * p) * is3 / 5.0;
    c.sq2 = (s2 * s2 + 14.0 * s2 * p - 63.0 * p * p) * is3 / 42.0;
    // seed eq. 3.9b, Jeffrey & Onishi (1984) Y^A_11
    c.sh1 = 4.0 * p * (2.0 * s2 - 3.0 * p) * is3 / 15.0;
    c.sh2 = 2.0 * (16.0 * s2 * s2 - 109.0 * s2 * p + 180.0 * p * p) * is3 / 375.0;
    // seed eq. 3.9c, from each particle's own side (not symmetric); the
    // seed's (h/a_i) ln term is (1+b)/2 xi ln(1/xi):
    //   a_i^3 b(4+b)/(10(1+b)^2)              = a_i^3 a_j (4 a_i + a_j) / (10 s^2)
    //   a_i^3 (32-33b+83b^2+43b^3)/(500(1+b)^2) = a_i^2 (32 a_i^3 - ...)/(500 s^2)
    const double ri3 = ri * ri * ri, rj3 = rj * rj * rj;
    c.pui1 = ri3 * rj * (4.0 * ri + rj) / (10.0 * s2);
    c.pui2 = ri * ri * (32.0 * ri3 - 33.0 * ri * ri * rj + 83.0 * ri * rj * rj + 43.0 * rj3) / (500.0 * s2);
    c.puj1 = rj3 * ri * (4.0 * rj + ri) / (10.0 * s2);
    c.puj2 = rj * rj * (32.0 * rj3 - 33.0 * rj * rj * ri + 83.0 * rj * ri * ri + 43.0 * ri3) / (500.0 * s2);
  }
  if (model == JEFFREY) {
    // Jeffrey & Onishi (1984) log singularities of Y^B_11, Y^C_11, Y^C_12
    // reproduced exactly (docs/lubrication.md): the tangential force acts
    // at lever arms alpha_i = a_i (4 a_i + a_j) s / (2 (2 s^2 - 3 p)) from
    // each centre (alpha_i + alpha_j = s, so rigid rotation of the pair stays
    // force free; alpha = a for equal spheres), and the pump is symmetric,
    // A_pu = (3/4) p^3 / (s (2 s^2 - 3 p)) ln(1/xi), which keeps the
    // resistance matrix symmetric (Lorentz reciprocity)
    const double q = 2.0 * s2 - 3.0 * p;
    c.lev_i = ri * (4.0 * ri + rj) * s / (2.0 * q);
    c.lev_j = rj * (4.0 * rj + ri) * s / (2.0 * q);
    c.pui1 = c.puj1 = 0.75 * p * p * p / (s * q);
    c.pui2 = c.puj2 = 0.0;
  } else if (model == SIMPLE) {
    // seed eq. 2.2 with d = 2a: (3 pi eta d_ij^2/2)/h = 6 pi eta (d_ij^2/4)/h
    const double di = 2.0 * ri, dj = 2.0 * rj;
    const double q = (di - dj) / (di + dj);
    c.sq0 = 0.25 * c.dij * c.dij;
    c.sq1 = c.sq2 = 0.0;
    // (4 pi eta d_ij/5)(...) = 6 pi eta (2 d_ij/15)(...)
    c.sh1 = (2.0 / 15.0) * c.dij * (1.0 + c.dij / (di + dj) + q * q);
    c.sh2 = 0.0;
    c.pui1 = c.pui2 = c.puj1 = c.puj2 = 0.0;
  }
}

/* ---------------------------------------------------------------------- */

void PairLubricatePastex::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);
  if (vflag_atom) {
    // stamp of the per-atom virial for compute stress/atom/lubricate/pastex
    vatom_step = update->ntimestep;
    vatom_nlocal = atom->nlocal;
    vatom_nghost = atom->nghost;
  }

  // per-atom arrays are contiguous (memory->create): index them flat, which
  // saves the row-pointer load of double** in the inner loop
  const double *const x = atom->x[0];
  const double *const v = atom->v[0];
  const double *const omega = atom->omega[0];
  double *const f = atom->f[0];
  double *const torque = atom->torque[0];
  const double *const radius = atom->radius;
  const int *const type = atom->type;
  const int *const mask = atom->mask;
  const int nlocal = atom->nlocal;
  const int newton_pair = force->newton_pair;

  const int inum = list->inum;
  const int *const ilist = list->ilist;
  const int *const numneigh = list->numneigh;
  int **const firstneigh = list->firstneigh;

  const double six_pi_eta = 6.0 * PASTEX_PI * eta;
  const double eight_pi_eta = 8.0 * PASTEX_PI * eta;
  const bool pump = (model != SIMPLE);
  // 1: the spins move the surfaces (frame invariant); 0: centre velocities only
  const double spin = (velocity == SURFACE) ? 1.0 : 0.0;
  Coeffs cpair;

  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    const double xi0 = x[3 * i], xi1 = x[3 * i + 1], xi2 = x[3 * i + 2];
    const double radi = radius[i];
    const int itype = type[i];
    const int *const jlist = firstneigh[i];
    const int jnum = numneigh[i];
    const Coeffs *const tablei = table[itype];
    const double vi0 = v[3 * i], vi1 = v[3 * i + 1], vi2 = v[3 * i + 2];
    const double wi0 = omega[3 * i], wi1 = omega[3 * i + 1], wi2 = omega[3 * i + 2];
    // force and torque on i accumulate in registers, written once per i
    double fi0 = 0.0, fi1 = 0.0, fi2 = 0.0, ti0 = 0.0, ti1 = 0.0, ti2 = 0.0;

    // pass 1, branch free: the neighbours inside the outer cutoff (a_i + a_j
    // + h_max d_ij)^2 of the table's radii, the largest of the two types; a
    // data-dependent branch here would be mispredicted about every third time
    if (jnum > maxactive) {
      maxactive = jnum;
      memory->destroy(active);
      memory->create(active, maxactive, "pair:active");
    }
    int nactive = 0;
    for (int jj = 0; jj < jnum; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      const double delx = xi0 - x[3 * j];
      const double dely = xi1 - x[3 * j + 1];
      const double delz = xi2 - x[3 * j + 2];
      const double rsq = delx * delx + dely * dely + delz * delz;
      active[nactive] = j;
      nactive += (rsq < tablei[type[j]].rout2) ? 1 : 0;
    }

    // pass 2: the lubricated pairs
    for (int k = 0; k < nactive; k++) {
      const int j = active[k];
      const double delx = xi0 - x[3 * j];
      const double dely = xi1 - x[3 * j + 1];
      const double delz = xi2 - x[3 * j + 2];
      const double rsq = delx * delx + dely * dely + delz * delz;
      const Coeffs *c = &tablei[type[j]];
      const double radj = radius[j];

      // tabulated coefficients when the radii are those of the table (the
      // usual case), else computed for this pair with its own outer cutoff
      if (radi != c->ri || radj != c->rj) {
        pair_coeffs(radi, radj, model, hmax, cpair);
        c = &cpair;
        if (rsq >= c->rout2) continue;
      }

      const double r = sqrt(rsq);
      const double rinv = 1.0 / r;
      const double nx = delx * rinv, ny = dely * rinv, nz = delz * rinv;
      double h = r - c->radsum;
      const double hfloor = hmin * c->dij;
      if (h < hfloor) h = hfloor;    // seed eq. 3.10
      const double xi = h * c->inv_radsum2;
      const double lnxi = -log(xi);    // ln(1/xi) > 0 since xi < h_max < 1

      const double asq = c->squeeze(h, xi, lnxi);
      const double ash = c->shear(xi, lnxi);

      // surface velocity difference at the point of closest approach:
      // v_i + w_i x (-a_i n) - v_j - w_j x (a_j n) = v_i - v_j - (a_i w_i + a_j w_j) x n
      // (velocity centre: spin = 0, dv = v_i - v_j)
      const double *const vj = v + 3 * j;
      const double *const wj = omega + 3 * j;
      const double levi = c->lev_i, levj = c->lev_j;
      const double wsx = spin * (levi * wi0 + levj * wj[0]);
      const double wsy = spin * (levi * wi1 + levj * wj[1]);
      const double wsz = spin * (levi * wi2 + levj * wj[2]);
      const double dvx = vi0 - vj[0] - (wsy * nz - wsz * ny);
      const double dvy = vi1 - vj[1] - (wsz * nx - wsx * nz);
      const double dvz = vi2 - vj[2] - (wsx * ny - wsy * nx);
      const double dvn = dvx * nx + dvy * ny + dvz * nz;

      // F_i = -6 pi eta [A_sq dv_n n + A_sh (dv - dv_n n)]  (seed eq. 3.8a)
      const double cn = -six_pi_eta * (asq - ash) * dvn;
      const double ct = -six_pi_eta * ash;
      const double fx = cn * nx + ct * dvx;
      const double fy = cn * ny + ct * dvy;
      const double fz = cn * nz + ct * dvz;

      // both forces act at the surfaces: T_i = -a_i n x F_i, T_j = -a_j n x F_i
      const double tx = ny * fz - nz * fy;
      const double ty = nz * fx - nx * fz;
      const double tz = nx * fy - ny * fx;

      ti0 -= levi * tx;
      ti1 -= levi * ty;
      ti2 -= levi * tz;

      double pwx = 0.0, pwy = 0.0, pwz = 0.0, pi_c = 0.0, pj_c = 0.0;
      if (pump) {
        // pump: resists relative rotation about axes normal to n (seed eq. 3.8b)
        const double dwx = wi0 - wj[0], dwy = wi1 - wj[1], dwz = wi2 - wj[2];
        const double dwn = dwx * nx + dwy * ny + dwz * nz;
        pwx = dwx - dwn * nx;
        pwy = dwy - dwn * ny;
        pwz = dwz - dwn * nz;
        pi_c = eight_pi_eta * (c->pui1 + c->pui2 * xi) * lnxi;
        pj_c = eight_pi_eta * (c->puj1 + c->puj2 * xi) * lnxi;
        ti0 -= pi_c * pwx;
        ti1 -= pi_c * pwy;
        ti2 -= pi_c * pwz;
      }

      // squeeze implicit: the normal squeeze, -6 pi eta A_sq dv_n n, of an atom
      // of fix nve/implicit/pastex's group is left to it (the virial below
      // still has it); an atom outside the group gets it here
      const double sqn = implicit_squeeze ? six_pi_eta * asq * dvn : 0.0;
      const double si = (mask[i] & implicit_groupbit) ? sqn : 0.0;
      const double sj = (mask[j] & implicit_groupbit) ? sqn : 0.0;
      fi0 += fx + si * nx;
      fi1 += fy + si * ny;
      fi2 += fz + si * nz;

      if (newton_pair || j < nlocal) {
        double *const fj = f + 3 * j;
        double *const tj = torque + 3 * j;
        fj[0] -= fx + sj * nx;
        fj[1] -= fy + sj * ny;
        fj[2] -= fz + sj * nz;
        tj[0] += pj_c * pwx - levj * tx;
        tj[1] += pj_c * pwy - levj * ty;
        tj[2] += pj_c * pwz - levj * tz;
      }

      if (evflag) ev_tally_xyz(i, j, nlocal, newton_pair, 0.0, 0.0, fx, fy, fz, delx, dely, delz);
    }
    f[3 * i] += fi0;
    f[3 * i + 1] += fi1;
    f[3 * i + 2] += fi2;
    torque[3 * i] += ti0;
    torque[3 * i + 1] += ti1;
    torque[3 * i + 2] += ti2;
  }

  if (vflag_fdotr) virial_fdotr_compute();
}

/* ----------------------------------------------------------------------
   the stamp of vatom, for compute stress/atom/lubricate/pastex. Through
   this virtual call rather than a cast of the Pair pointer: the compute
   then reads the members of the object LAMMPS actually created, and a pair
   style from a plugin built before the stamp existed answers nullptr,
   which the compute reports, instead of being read with the wrong layout.
------------------------------------------------------------------------- */

void *PairLubricatePastex::extract(const char *name, int &dim)
{
  dim = 0;
  if (strcmp(name, "pastex_vatom_step") == 0) return (void *) &vatom_step;
  if (strcmp(name, "pastex_vatom_nlocal") == 0) return (void *) &vatom_nlocal;
  if (strcmp(name, "pastex_vatom_nghost") == 0) return (void *) &vatom_nghost;
  return nullptr;
}
