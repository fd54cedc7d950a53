"""Run a case file: ``pastex run [CASE.toml] [--out DIR]``.

The case names its scene (``scene = "rheometer"``). Without a case file the
built-in demo runs. Writes ``DIR/case.json``, ``DIR/summary.json``,
``DIR/timeseries.csv`` and the scene's field files; the directory appears
only when the run finished. The same run from Python: ``pastex.run``.
"""

from __future__ import annotations


def add_arguments(parser):
    parser.add_argument("case", nargs="?", help="case file (TOML); default: built-in demo")
    parser.add_argument("--out", default=None,
                        help="output directory (default: runs/<case name>)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing output directory")
    parser.add_argument("--resume", action="store_true",
                        help="continue from the latest checkpoint of --out (die scene; "
                        "starts afresh when there is none)")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def run(args) -> int:
    from pathlib import Path

    from pastex.api import _run
    from pastex.scenes import DEFAULT_CASE

    name = Path(args.case).stem if args.case else "default"
    out = Path(args.out) if args.out else Path("runs") / name
    case = args.case if args.case is not None else DEFAULT_CASE
    # one code path with pastex.run (validation, case.json, the atomic directory)
    summary = _run(case, out, overwrite=args.overwrite, quiet=args.quiet, out_key="--out",
                   resume=args.resume)
    if not args.quiet:
        keys = [k for k in ("relative_viscosity", "contact_shear_fraction", "stress_ratio",
                            "particle_pressure", "die_velocity", "barrel_velocity",
                            "pressure_drop_total", "pressure_drop_entry", "ram_pressure",
                            "solid_flow_rate", "centreline_velocity", "band_width",
                            "force_balance",
                            "stokes_number", "steady", "steps", "wall_time_s") if k in summary]
        print("  ".join(f"{k} = {summary[k]:.4g}" if isinstance(summary[k], float)
                        else f"{k} = {summary[k]}" for k in keys))
        fields = ", profiles.csv, fields/ (pastex plot draws them)"
        profiles = ", profiles.csv, profiles_x.csv (pastex plot draws them)"
        print(f"wrote {out}/summary.json, timeseries.csv"
              + (fields if "die_velocity" in summary else
                 profiles if summary.get("scene") == "channel" else ""))
    return 0
