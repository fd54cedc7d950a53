"""Cost of the two ways the pore drag can reach LAMMPS: ``fix external``
pf/array against pf/callback.

The coupler holds the drag for N DEM steps. With ``pf/array`` it writes the
force array once per coupling step and LAMMPS adds it every step; with
``pf/callback`` LAMMPS calls back into Python every step (or every Ncall
steps), and the callback copies the held forces in. Both are run here on the
same granular bed (a jammed-density random packing of spheres, Hookean
contacts, one core), alternately, with a third run without the fix as the
baseline; the number reported is the extra wall time per DEM step of each
mode and its ratio to the bare step. Progress to stderr; the last stdout
line is JSON.

Usage::

    python benchmarks/fix_external_modes.py [--atoms 2000] [--steps 4000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from pastex.engine.lmp import new_lammps


def _bed(n, rng):
    """A LAMMPS instance with n spheres at phi ~ 0.55 in a periodic box, Hookean contacts."""
    lmp = new_lammps()
    side = (n * np.pi / 6 / 0.55) ** (1 / 3)
    lmp.commands_list([
        "atom_style sphere", "boundary p p p", "comm_modify vel yes",
        f"region box block 0 {side} 0 {side} 0 {side}", "create_box 1 box",
        "neighbor 0.3 bin", "neigh_modify delay 0 every 1 check yes",
        "pair_style gran/hooke/history 10000 2857 0 0 0.5 0",
        "pair_coeff * *", "timestep 2e-4", "fix nve all nve/sphere",
    ])
    x = rng.uniform(0, side, (n, 3))
    lmp.create_atoms(n, list(range(1, n + 1)), [1] * n, x.ravel().tolist())
    lmp.commands_list(["set group all diameter 1.0", "set group all density 1.0",
                       "velocity all create 1e-4 1 dist gaussian"])
    lmp.command("run 200")          # relax the random overlaps a little
    return lmp


def _time(lmp, steps):
    t0 = time.perf_counter()
    lmp.command(f"run {steps} pre no post no")
    return (time.perf_counter() - t0) / steps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--atoms", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(1)
    held = 1e-6 * rng.normal(size=(args.atoms, 3))
    lmp = _bed(args.atoms, rng)
    lmp.command("run 0")
    best = {"none": np.inf, "pf/array": np.inf, "pf/callback": np.inf}
    for i in range(args.repeats):
        for mode in best:
            if mode == "pf/array":
                lmp.command("fix drag all external pf/array 1")
                f = lmp.numpy.fix_external_get_force("drag")
                f[:] = held[:len(f)]
            elif mode == "pf/callback":
                def callback(_, step, nlocal, ids, x, fexternal):
                    fexternal[:] = held[ids - 1]
                lmp.command("fix drag all external pf/callback 1 1")
                lmp.set_fix_external_callback("drag", callback)
            lmp.command("run 0")
            best[mode] = min(best[mode], _time(lmp, args.steps))
            if lmp.has_id("fix", "drag"):
                lmp.command("unfix drag")
            print(f"#{i} {mode}: {best[mode] * 1e6:.1f} us per step", file=sys.stderr, flush=True)
    base = best["none"]
    out = {"benchmark": "fix_external_modes", "atoms": args.atoms, "steps": args.steps,
           "step_us": base * 1e6,
           "extra_us_pf_array": (best["pf/array"] - base) * 1e6,
           "extra_us_pf_callback": (best["pf/callback"] - base) * 1e6,
           "ratio_array_vs_none": best["pf/array"] / base,
           "ratio_callback_vs_none": best["pf/callback"] / base}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
