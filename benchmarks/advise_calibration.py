"""``pastex advise``'s wall-time estimate against the measured wall time.

Each case is first advised (``pastex advise --json`` as a child: the timed
probe of its force field runs when the calibration file has no figure for
it), then run (``pastex run`` as a child, as a user runs it); the estimate
and the run are made back to back, so both see the machine's load of that
moment. ``error`` = estimate / measured - 1 of the whole wall time, with the
preparation (what the run does before its production phase) and the
production compared too.

The default cases are the shipped examples a machine like this one can run
(``examples/seed_die.toml`` is estimated but not run: months); ``--fit``
runs the training cases instead (not shipped examples: the die, rheometer
and channel factors of ``pastex/scenes/`` are fitted on them) and prints,
for each, the ratio of its estimate to its measurement, production and
preparation apart (a factor times that ratio makes the estimate exact).

Usage::

    python benchmarks/advise_calibration.py [--cases small_die coupled_die ...] [--fit]

Progress to stderr; the last stdout line is JSON (``max_abs_error`` over the
cases run, goal <= 0.30).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pastex.case import derived_case

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
SHIPPED = ("small_die", "coupled_small_die", "coupled_die", "migration_billet", "rheometer",
           "channel")

#: training dies: examples with other geometry, drive and coupling (not shipped as such)
TRAINING = {
    "train_force_die": ("small_die", {"die": {"barrel_length": 28.0, "die_width": 6.0,
                                              "die_length": 6.0}, "seed": 7}),
    "train_ram_die": ("migration_billet", {"coupling": {"enabled": False},
                                           "drive": {"ram_stroke": 6.0}, "seed": 7}),
    "train_coupled_die": ("coupled_small_die", {"die": {"barrel_width": 24.0,
                                                        "barrel_length": 28.0}, "seed": 7}),
    "train_rheometer": ("rheometer", {"paste": {"volume_fraction": 0.50, "count": 400},
                                      "shear": {"strain": 0.6}, "seed": 3}),
    "train_channel": ("channel", {"channel": {"length": 30.0, "height": 12.0, "depth": 3.0},
                                  "run": {"duration": 160.0, "samples": 16}, "seed": 3}),
}


def advise(case: Path) -> dict:
    proc = subprocess.run([sys.executable, "-m", "pastex", "advise", str(case), "--json"],
                          check=True, capture_output=True, text=True)
    return json.loads(proc.stdout)


def run(case: Path, out: Path) -> tuple[dict, float]:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pastex", "run", str(case), "--out", str(out),
                    "--quiet"], check=True)
    return json.loads((out / "summary.json").read_text()), time.perf_counter() - t0


def measure(name: str, case: Path, workdir: Path) -> dict:
    a = advise(case)
    s, elapsed = run(case, workdir / name)
    # (the rheometer reports no production time: all of it is counted as production)
    production = s.get("production_wall_time_s", s["wall_time_s"])
    prep_measured = s["wall_time_s"] - production
    res = {"case": name, "estimated_s": a["estimated_wall_time_s"], "measured_s": elapsed,
           "error": a["estimated_wall_time_s"] / elapsed - 1.0,
           "estimated_preparation_s": a.get("estimated_preparation_s"),
           "measured_preparation_s": prep_measured,
           "measured_production_s": production,
           "speed_source": a.get("speed_source"), "probe_speed": a.get("measured_speed")}
    if "paste_particle_steps" in s:
        res["production_speed"] = s["paste_particle_steps"] / s["production_wall_time_s"]
    print(f"{name}: estimated {res['estimated_s']:.1f} s, measured {elapsed:.1f} s "
          f"({res['error']:+.1%})", file=sys.stderr, flush=True)
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", choices=SHIPPED + tuple(TRAINING),
                    help="shipped examples to run (default: all); with --fit, training "
                         "cases (default: all)")
    ap.add_argument("--fit", action="store_true", help="run the training cases instead")
    args = ap.parse_args(argv)
    pool = tuple(TRAINING) if args.fit else SHIPPED
    names = args.cases or list(pool)
    wrong = [n for n in names if n not in pool]
    if wrong:
        ap.error(f"--cases {' '.join(wrong)}: not {'a training case' if args.fit else 'shipped'}"
                 f" (choose from {', '.join(pool)})")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if args.fit:
            for name in names:
                base, tables = TRAINING[name]
                seed = tables.get("seed")
                case = work / f"{name}.toml"
                text = derived_case(EXAMPLES / f"{base}.toml",
                                    **{k: v for k, v in tables.items() if k != "seed"})
                if seed is not None:
                    text = f"seed = {seed}\n" + "\n".join(
                        ln for ln in text.splitlines() if not ln.startswith("seed ="))
                case.write_text(text)
                results.append(measure(name, case, work))
        else:
            for name in names:
                results.append(measure(name, EXAMPLES / f"{name}.toml", work))
    seed_die = advise(EXAMPLES / "seed_die.toml")["estimated_wall_time_s"]
    line = {"cases": results, "max_abs_error": max(abs(r["error"]) for r in results),
            "seed_die_estimate_s": seed_die}
    if args.fit:
        # factor that would make each estimate exact, production and preparation
        from pastex.cost import STARTUP_SECONDS

        line["production_factor_ratio"] = [
            (r["estimated_s"] - STARTUP_SECONDS - (r["estimated_preparation_s"]
                                                   if r["measured_preparation_s"] > 0 else 0.0))
            / r["measured_production_s"] for r in results]
        line["preparation_factor_ratio"] = [
            r["estimated_preparation_s"] / r["measured_preparation_s"]
            if r["measured_preparation_s"] > 0 else None for r in results]
    print(json.dumps(line))


if __name__ == "__main__":
    main()
