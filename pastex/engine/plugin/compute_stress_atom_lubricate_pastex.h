/* -*- c++ -*- ----------------------------------------------------------
   pastex: per-atom stress of pair style lubricate/pastex alone.

   compute ID group-ID stress/atom/lubricate/pastex [nsub]

   A per-atom array of 6 columns (xx, yy, zz, xy, xz, yz), in the sign and
   units of compute stress/atom (minus the per-atom virial, pressure *
   volume), holding only the lubricate/pastex contribution. Within
   pair_style hybrid/overlay granular lubricate/pastex, the contact part is
   then "compute stress/atom NULL pair" minus this one. nsub selects the
   instance when lubricate/pastex appears more than once in a hybrid style.
   See compute_stress_atom_lubricate_pastex.cpp and docs/lubrication.md.
------------------------------------------------------------------------- */

#ifndef PASTEX_COMPUTE_STRESS_ATOM_LUBRICATE_PASTEX_H
#define PASTEX_COMPUTE_STRESS_ATOM_LUBRICATE_PASTEX_H

#include "compute.h"

namespace LAMMPS_NS {

class ComputeStressAtomLubricatePastex : public Compute {
 public:
  ComputeStressAtomLubricatePastex(class LAMMPS *, int, char **);
  ~ComputeStressAtomLubricatePastex() override;

  void init() override;
  void compute_peratom() override;
  int pack_reverse_comm(int, int, double *) override;
  void unpack_reverse_comm(int, int *, double *) override;
  double memory_usage() override;

 private:
  int nsub;          // instance of lubricate/pastex in a hybrid style, 0 = the only one
  int nmax;          // rows allocated in stress
  double **stress;   // per-atom stress, owned and (newton on) ghost rows

  class Pair *find_pair();
};

}    // namespace LAMMPS_NS

#endif
