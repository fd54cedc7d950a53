"""Run a case file: ``pastex run [CASE.toml] [--out DIR]``.

The case names its scene (``scene = "rheometer"``). Without a case file the
built-in demo runs. Writes ``DIR/summary.json``, ``DIR/timeseries.csv`` and the
scene's field files; the directory appears only when the run finished.
"""

from __future__ import annotations

import json


def add_arguments(parser):
    parser.add_argument("case", nargs="?", help="case file (TOML); default: built-in demo")
    parser.add_argument("--out", default=None,
                        help="output directory (default: runs/<case name>)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing output directory")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def run(args) -> int:
    from pathlib import Path

    from pastex.output import RunDirectory
    from pastex.scenes import load_case

    mod, case = load_case(args.case)
    name = Path(args.case).stem if args.case else "default"
    out = Path(args.out) if args.out else Path("runs") / name
    with RunDirectory(out, overwrite=args.overwrite) as tmp:
        # the case as run, every default filled in, for reproducibility
        from pastex.case import to_dict

        (tmp / "case.json").write_text(json.dumps(to_dict(case), indent=2) + "\n")
        summary = mod.run(case, tmp, quiet=args.quiet)
    if not args.quiet:
        keys = [k for k in ("relative_viscosity", "contact_shear_fraction", "stress_ratio",
                            "particle_pressure", "die_velocity", "barrel_velocity",
                            "pressure_drop_total", "pressure_drop_entry", "ram_pressure",
                            "stokes_number", "steady", "steps", "wall_time_s") if k in summary]
        print("  ".join(f"{k} = {summary[k]:.4g}" if isinstance(summary[k], float)
                        else f"{k} = {summary[k]}" for k in keys))
        print(f"wrote {out}/summary.json, timeseries.csv" +
              (", profiles.csv, fields/ (pastex plot draws them)" if "die_velocity" in summary else ""))
    return 0
