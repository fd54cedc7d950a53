"""Cost of the pore-pressure coupling: coupled against uncoupled small die.

The same ram-extrusion case (``examples/coupled_small_die.toml``: W0 = 20 d,
W = 12 d, die land 6 d, depth 2 d, billet phi_0 = 0.58) is run with
``[coupling] enabled = true`` at the default
coupling settings (implicit scheme, interval 20, pressure cells of the
measurement size 1 d unless ``--cell-size`` is given) and with the coupling
off, alternately (A B A B ...), each as a ``pastex run`` child process with
the environment as a user has it (no thread variables are set or cleared:
pastex pins the BLAS threads of the pressure solve itself). Speed = paste
particle-steps per second of the production phase (setup and compaction,
identical in both, are not timed). ``ratio_coupled_vs_uncoupled`` is the
ratio of the best speeds. Progress to stderr; the last stdout line is JSON.

Usage::

    python benchmarks/coupling_overhead.py [--repeats 2] [--stroke 1.5]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from _child import run_case

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "coupled_small_die.toml"


def run_once(enabled: bool, stroke: float, cell_size, workdir: Path, tag: str) -> dict:
    coupling = {"enabled": enabled}
    if cell_size:
        coupling["cell_size"] = cell_size
    s = run_case(EXAMPLE, workdir, tag, drive={"ram_stroke": stroke}, coupling=coupling)
    res = {"speed": s["speed"], "production_wall_time_s": s["production_wall_time_s"],
           "particle_steps": s["paste_particle_steps"]}
    if enabled:
        res["pressure_solver_time_s"] = s["pressure_solver_time_s"]
        res["coupling_steps"] = s["coupling_steps"]
        res["pressure_cells"] = s["pressure_cells"]
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--stroke", type=float, default=1.5, help="ram stroke [d]")
    ap.add_argument("--cell-size", type=float, default=None,
                    help="coupling.cell_size [d] (default: the case default)")
    args = ap.parse_args(argv)
    runs = {"coupled": [], "uncoupled": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            for name in ("uncoupled", "coupled"):
                r = run_once(name == "coupled", args.stroke, args.cell_size, Path(tmp),
                             f"{name}{i}")
                runs[name].append(r)
                print(f"{name} #{i}: {r['speed']:.3e} particle-steps/s", file=sys.stderr,
                      flush=True)
    best = {k: max(r["speed"] for r in v) for k, v in runs.items()}
    c = max(runs["coupled"], key=lambda r: r["speed"])
    out = {"benchmark": "coupling_overhead", "repeats": args.repeats, "stroke": args.stroke,
           "speed_coupled": best["coupled"], "speed_uncoupled": best["uncoupled"],
           "ratio_coupled_vs_uncoupled": best["coupled"] / best["uncoupled"],
           "pressure_solver_share": c["pressure_solver_time_s"] / c["production_wall_time_s"],
           "coupling_steps": c["coupling_steps"], "pressure_cells": c["pressure_cells"],
           "runs": runs}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
