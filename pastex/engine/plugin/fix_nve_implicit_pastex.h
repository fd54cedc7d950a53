/* -*- c++ -*- ----------------------------------------------------------
   pastex: time integration with the lubrication squeeze taken implicitly.

   fix ID group nve/implicit/pastex [tol T] [maxiter N]

   Needs pair_style lubricate/pastex ... squeeze implicit, which leaves the
   normal squeeze force of every lubricated pair to this fix. See
   fix_nve_implicit_pastex.cpp and docs/time-step.md.
------------------------------------------------------------------------- */

#ifndef PASTEX_FIX_NVE_IMPLICIT_PASTEX_H
#define PASTEX_FIX_NVE_IMPLICIT_PASTEX_H

#include "fix.h"

#include <vector>

namespace LAMMPS_NS {

class FixNVEImplicitPastex : public Fix {
 public:
  FixNVEImplicitPastex(class LAMMPS *, int, char **);
  ~FixNVEImplicitPastex() override;

  int setmask() override;
  void init() override;
  void init_list(int, class NeighList *) override;
  void initial_integrate(int) override;

  int pack_forward_comm(int, int *, double *, int, int *) override;
  void unpack_forward_comm(int, int, double *) override;
  int pack_reverse_comm(int, int, double *) override;
  void unpack_reverse_comm(int, int *, double *) override;

  double compute_vector(int) override;
  double memory_usage() override;

 private:
  double tol;      // relative residual of the solve [-]
  int maxiter;     // conjugate-gradient iterations at most [-]

  class NeighList *list;
  class PairLubricatePastex *pair;

  // the lubricated pairs of this step: atoms (local or ghost), dt ftm2v
  // 6 pi eta A_sq [mass], unit normal from j to i
  int npairs;
  std::vector<int> pair_i, pair_j;
  std::vector<int> pair_both;    // 1: the pair's force also goes to j here (newton pair, or j owned)
  std::vector<double> pair_k, pair_n;
  std::vector<double> pair_g;    // (known_i - known_j).n: the known velocities' share [velocity]
  int serial;          // one processor with an atom map: pairs with periodic images are
                       // written with the image's owner, and the solve needs no exchange

  // per-atom work arrays (owned + ghost), 3 values each
  std::vector<double> work_p, work_q, known;
  // owned atoms only (sized as the others), 3 values each
  std::vector<double> rhs, res, zvec, diag;

  double *comm_array;    // the array forward_comm/reverse_comm work on
  int comm_offsets;      // forward: write the sheared images' velocity offsets

  int last_iterations;    // of the last solve
  double last_residual;   // relative, of the last solve
  int failures;           // solves that stopped at maxiter
  bigint total_iterations;    // over all solves
  bigint solves;              // solves so far

  void grow_atoms();
  void build_pairs(double dtk);
  void apply(const double *p, double *q);    // q = A p on owned group atoms
  void reduce(double *values, int n);    // sum over the processors, n <= 3
  void forward(double *array, int offsets);
  void reverse(double *array);
};

}    // namespace LAMMPS_NS

#endif
