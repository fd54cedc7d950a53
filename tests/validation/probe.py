"""Short rheometer probes behind the contact-share and reversal notes in
docs/validation.md (phi = 0.54, mu_p = 0.2, h_min = 0.002 d_ij, h_max = 0.1
d_ij, kn = 2e7, eta_f = 1, gdot = 0.1, seed 11: the validation set's
settings at a larger St and fewer particles, ~100 s for 200 particles).

    python tests/validation/probe.py OUT [--count N] [--stokes St] [--strain S]
        [--friction MU] [--model full|simple|jeffrey|lammps_poly] [--h-min H] [--h-max H]
        [--velocity surface|centre] [--dump-interval S]
        [--reversal FORWARD REST REVERSE] [--no-reset]

prints the contact share and eta_r (or the reversal figures) of the run in OUT.
"""

import argparse
import json
import time
from pathlib import Path

from test_rheology_seed import shear_case

from pastex.scenes import load_case, rheometer


def probe_case(args) -> dict:
    """The validation set's case (test_rheology_seed.shear_case) with the probe's options."""
    shear = {}
    if args.reversal:
        fw, rest, rv = args.reversal
        shear = dict(protocol="reversal", strain_forward=fw, rest_strain=rest,
                     strain_reverse=rv, reversal_resolution=1e-5,
                     reset_velocities=not args.no_reset)
    strain = args.reversal[0] if args.reversal else args.strain
    data = shear_case(args.phi, args.friction, args.h_min, args.stokes, strain, args.count,
                      h_max=args.h_max, **shear)
    data["lubrication"].update(model=args.model, velocity=args.velocity)
    data["output"] = {"dump_interval": args.dump_interval}
    return data


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--phi", type=float, default=0.54)
    ap.add_argument("--stokes", type=float, default=0.05)
    ap.add_argument("--strain", type=float, default=2.0)
    ap.add_argument("--friction", type=float, default=0.2)
    ap.add_argument("--model", default="full")
    ap.add_argument("--h-min", type=float, default=2e-3)
    ap.add_argument("--h-max", type=float, default=0.1)
    ap.add_argument("--velocity", default="surface")
    ap.add_argument("--dump-interval", type=float, default=0.0)
    ap.add_argument("--reversal", type=float, nargs=3, metavar=("FORWARD", "REST", "REVERSE"))
    ap.add_argument("--no-reset", action="store_true")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    s = rheometer.run(load_case(data=probe_case(args))[1], args.out, quiet=True)
    keep = {k: v for k, v in s.items() if "revers" in k}
    keep.update({k: s[k] for k in ("contact_shear_fraction", "relative_viscosity",
                                   "relative_viscosity_stderr", "hydrodynamic_shear_stress")})
    keep["wall_time_s"] = round(time.perf_counter() - t)
    print(json.dumps(keep))


if __name__ == "__main__":
    main()
