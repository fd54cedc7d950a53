/* -*- c++ -*- ----------------------------------------------------------
   pastex: pairwise lubrication between unequal spheres, a LAMMPS plugin.

   pair_style lubricate/pastex eta_f h_min h_max full|simple|jeffrey
              [velocity surface|centre] [squeeze explicit|implicit]
   pair_coeff I J [cutoff]

   h_min and h_max are in units of d_ij = d_i d_j / (d_i + d_j).
   See pair_lubricate_pastex.cpp and docs/lubrication.md for the model.
------------------------------------------------------------------------- */

#ifndef PASTEX_PAIR_LUBRICATE_PASTEX_H
#define PASTEX_PAIR_LUBRICATE_PASTEX_H

#include "pair.h"

namespace LAMMPS_NS {

class PairLubricatePastex : public Pair {
 public:
  explicit PairLubricatePastex(class LAMMPS *);
  ~PairLubricatePastex() override;

  void compute(int, int) override;
  void settings(int, char **) override;
  void coeff(int, char **) override;
  void init_style() override;
  void setup() override;
  double init_one(int, int) override;
  void *extract(const char *, int &) override;

  // Radius-dependent resistance coefficients of one pair (seed eq. 3.9 in
  // the symmetric gap xi, see the .cpp). Public so that it can be unit-tested
  // and so that both the per-type table and the per-pair path use one formula.
  struct Coeffs {
    double sq0;     // squeeze 1/h term: a_sq = sq0 / h_eff + ...  [length^2]
    double sq1;     // squeeze ln(1/xi) coefficient [length]
    double sq2;     // squeeze xi ln(1/xi) coefficient [length]
    double sh1;     // shear ln(1/xi) coefficient [length]
    double sh2;     // shear xi ln(1/xi) coefficient [length]
    double pui1;    // pump of i, ln(1/xi) coefficient [length^3]
    double pui2;    // pump of i, xi ln(1/xi) coefficient [length^3]
    double puj1;    // pump of j, ln(1/xi) coefficient [length^3]
    double puj2;    // pump of j, xi ln(1/xi) coefficient [length^3]
    double radsum;  // a_i + a_j [length]
    double dij;     // reduced diameter d_ij = 2 a_i a_j / (a_i + a_j) [length]
    double inv_radsum2;  // 2 / (a_i + a_j): xi = h_eff * inv_radsum2 [1/length]
    double ri, rj;  // the radii these coefficients are for [length]
    double rout2;   // (a_i + a_j + h_max d_ij)^2, outer cutoff squared [length^2]
    double lev_i;   // lever arm of the tangential force from i's centre [length]
    double lev_j;   // lever arm from j's centre [length]

    // A_sq and A_sh [length] at the gap h [length] (floored), xi = h
    // inv_radsum2 and lnxi = ln(1/xi): the one expression of the forces and of
    // the squeeze resistance fix nve/implicit/pastex integrates
    double squeeze(double h, double xi, double lnxi) const
    {
      return sq0 / h + (sq1 + sq2 * xi) * lnxi;
    }
    double shear(double xi, double lnxi) const { return (sh1 + sh2 * xi) * lnxi; }
  };
  static void pair_coeffs(double radi, double radj, int model, double hmax, Coeffs &c);

  // When this style last tallied its per-atom virial vatom, and for how many
  // owned and ghost atoms: compute stress/atom/lubricate/pastex reads vatom
  // and refuses it unless it belongs to the current step and atoms (it gets
  // these through extract(), see there).
  bigint vatom_step;
  int vatom_nlocal, vatom_nghost;

  // 1 ("squeeze implicit"): compute() leaves the normal squeeze force out of
  // f of the atoms of fix nve/implicit/pastex's group (it still tallies it in
  // the virial; atoms outside, walls or a ram, get it as before), and the fix
  // integrates it backward in time
  int implicit_squeeze;
  int implicit_groupbit;    // the atoms whose squeeze that fix integrates
  double viscosity() const { return eta; }
  // A_sq [length] of a pair at squared centre distance rsq (6 pi eta A_sq is
  // its squeeze resistance); 0 outside the outer cutoff
  double squeeze_coeff(double rsq, double radi, double radj, int itype, int jtype);

 protected:
  enum { FULL = 0, SIMPLE = 1, JEFFREY = 2 };
  enum { SURFACE = 0, CENTRE = 1 };

  double eta;     // fluid viscosity eta_f [force time / length^2]
  double hmin;    // inner cutoff, units of d_ij [-]
  double hmax;    // outer cutoff, units of d_ij [-]
  int model;      // FULL, SIMPLE or JEFFREY
  int velocity;   // SURFACE: dv at the closest points (spins included);
                  // CENTRE: dv = v_i - v_j, as printed in seed eqs. 2.2, 4.1a

  double **cut_user;    // optional user cutoff per type pair [length], 0 = none
  double *maxrad;       // largest radius of each type at init [length]
  Coeffs **table;       // per type pair coefficients for the largest radii
  int *active;          // neighbours of one atom inside the outer cutoff
  int maxactive;        // allocated length of active

  void allocate();
  void type_radii();
};

}    // namespace LAMMPS_NS

#endif
