"""Dimensionless numbers, time step and cost of a case: ``pastex advise CASE.toml``.

Prints what the run would use (density, time step and which limit sets it,
Stokes number, reduced rate) and the estimated number of particle-steps,
without running anything.
"""

from __future__ import annotations

import json


def add_arguments(parser):
    parser.add_argument("case", nargs="?", help="case file (TOML); default: built-in demo")
    parser.add_argument("--json", action="store_true", help="print JSON")


def run(args) -> int:
    from pastex.scenes import load_case

    mod, case = load_case(args.case)
    advice = mod.advise(case)
    if args.json:
        print(json.dumps(advice, indent=2))
    else:
        width = max(len(k) for k in advice)
        for k, v in advice.items():
            print(f"{k:<{width}}  {v:.4g}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    return 0
