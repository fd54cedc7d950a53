/* -*- c++ -*- ----------------------------------------------------------
   pastex: Hookean contacts with critical-load friction, a LAMMPS plugin.

   pair_style contact/clm/pastex kn kt mu F_CL [lever contact|radius] [turn rotate|project]
   pair_coeff I J [mu [F_CL]]

   Coulomb friction only on contacts whose normal force exceeds F_CL (seed
   eq. 3.12; Seto et al. 2013, Mari et al. 2014). See the .cpp.
------------------------------------------------------------------------- */

#ifndef PASTEX_PAIR_CONTACT_CLM_PASTEX_H
#define PASTEX_PAIR_CONTACT_CLM_PASTEX_H

#include "pair.h"

#include <cstddef>
#include <cstdint>
#include <unordered_map>

namespace LAMMPS_NS {

class PairContactClmPastex : public Pair {
 public:
  explicit PairContactClmPastex(class LAMMPS *);
  ~PairContactClmPastex() override;

  void compute(int, int) override;
  void settings(int, char **) override;
  void coeff(int, char **) override;
  void init_style() override;
  double init_one(int, int) override;
  void *extract(const char *, int &) override;

 protected:
  // a contact is keyed on its two atom tags, the smaller first
  struct PairKey {
    tagint lo, hi;
    bool operator==(const PairKey &o) const { return lo == o.lo && hi == o.hi; }
  };
  struct PairKeyHash {
    std::size_t operator()(const PairKey &k) const;
  };
  // tangential displacement of the lower-tag atom relative to the other [length]
  // and the evaluation that last saw the contact
  struct Slip {
    double u[3];
    bigint seen;
  };

  double kn, kt;            // normal and tangential stiffness [force/length]
  double mu_global;         // friction coefficient of pairs without their own [-]
  double fcl_global;        // critical load of pairs without their own [force]
  int lever;                // LEVER_CONTACT (a - delta/2) or LEVER_RADIUS (a)
  int turn;                 // TURN_ROTATE or TURN_PROJECT: how the spring follows n
  double **mu;              // friction per type pair [-]
  double **fcl;             // critical load per type pair [force]
  double *maxrad;           // largest radius of each type at init [length]
  double nstored;           // contacts in the history after the last evaluation
  double ntouching;         // touching pairs in the last evaluation
  bigint ncall;             // evaluations so far (stamps Slip::seen)
  std::unordered_map<PairKey, Slip, PairKeyHash> history;

  void allocate();
  void share_history();
};

}    // namespace LAMMPS_NS

#endif
