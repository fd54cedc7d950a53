"""The migration study's runs again at another pressure-cell size (resolution check).

Runs one paste of ``examples/migration_study.py`` coupled at one ram
velocity with ``coupling.cell_size`` changed, into
``OUT/{paste}_v{V}_coupled_cell{size}_s{seed}``, and prints the study's
measures (mean and 3 standard errors over the seeds) beside those of the
study's own runs, if they are in ``--study``. The last line is JSON.

    python examples/migration_cells.py --paste cohesive --velocity 0.5 \\
        --cell-size 1.0 --seeds 1 2 3 [--out runs/cell1_study] \\
        [--study runs/migration_study] [--workers 1]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import migration_study as study  # beside this script (sys.path[0] when run)
from pastex.migration import mean_band, run_metrics
from pastex.output import json_ready
from pastex.study import run_missing

MEASURES = ("first_minus_billet", "last_minus_billet", "startup_minus_billet",
            "billet_change", "force_rise", "ram_pressure", "migration_number",
            "cavitated_share", "wall_time_s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--paste", default="cohesive")
    ap.add_argument("--velocity", type=float, default=0.5)
    ap.add_argument("--cell-size", type=float, default=1.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--out", type=Path, default=Path("runs/cell1_study"))
    ap.add_argument("--study", type=Path, default=Path("runs/migration_study"))
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    if args.paste not in study.PASTES:
        ap.error(f"--paste {args.paste!r}: one of {', '.join(study.PASTES)}")
    runs = {}
    for seed in args.seeds:
        case = study.case_data(args.paste, args.velocity, "coupled", seed)
        case["coupling"]["cell_size"] = args.cell_size
        runs[f"{args.paste}_v{args.velocity:.4g}_coupled_cell{args.cell_size:g}_s{seed}"] = case
    run_missing(runs, args.out, args.workers, f"cells {args.cell_size:g} d")
    fine = [run_metrics(args.out / name) for name in runs if (args.out / name).is_dir()]
    base = [run_metrics(args.study / study.run_name(args.paste, args.velocity, "coupled", s))
            for s in args.seeds
            if (args.study / study.run_name(args.paste, args.velocity, "coupled", s)).is_dir()]
    result = {"cell_size": args.cell_size, "runs": len(fine), "study_runs": len(base)}
    print(f"| measure | cells {args.cell_size:g} d ({len(fine)} runs) | study ({len(base)} runs) |")
    print("|---|---|---|")
    for key in MEASURES:
        a = mean_band([m[key] for m in fine])
        b = mean_band([m[key] for m in base]) if base else (float("nan"), float("nan"))
        result[key] = {"cells": list(a), "study": list(b),
                       "per_seed": [round(m[key], 4) for m in fine]}
        print(f"| {key} | {a[0]:.4g} +- {a[1]:.2g} | {b[0]:.4g} +- {b[1]:.2g} |")
    print(json.dumps(json_ready(result), allow_nan=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
