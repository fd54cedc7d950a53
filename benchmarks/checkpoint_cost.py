"""Cost of checkpoints: the coupled small die with a checkpoint after every output interval.

The same ram-extrusion case (``examples/coupled_small_die.toml``) is run
with ``output.checkpoint_every = 1`` (a LAMMPS restart plus the run's state
after every one of its ``run.intervals`` output intervals: the most a user
can ask for) and with checkpoints off (``checkpoint_minutes = 0``),
alternately (A B A B ...), each a ``pastex run`` child. Speed = paste
particle-steps per second of the production phase; ``ratio_with_vs_without``
is the ratio of the best speeds, and ``ms_per_checkpoint`` the run's own
timing of its checkpoints (summary ``checkpoints.wall_time_s`` over
``checkpoints.written``), which does not depend on the other run's load.
Progress to stderr; the last stdout line is JSON.

Usage::

    python benchmarks/checkpoint_cost.py [--repeats 2] [--stroke 1.5]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from _child import run_case

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "coupled_small_die.toml"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--stroke", type=float, default=1.5, help="ram stroke [d]")
    args = ap.parse_args(argv)
    settings = {"with": {"checkpoint_every": 1, "checkpoint_minutes": 0.0},
                "without": {"checkpoint_every": 0, "checkpoint_minutes": 0.0}}
    runs = {name: [] for name in settings}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            for name, output in settings.items():
                s = run_case(EXAMPLE, Path(tmp), f"{name}{i}", drive={"ram_stroke": args.stroke},
                             output=output)
                c = s["checkpoints"]
                runs[name].append({"speed": s["speed"],
                                   "production_wall_time_s": s["production_wall_time_s"],
                                   "checkpoints": c["written"],
                                   "checkpoint_wall_time_s": c["wall_time_s"],
                                   "n_particles": s.get("n_particles")})
                print(f"{name} #{i}: {s['speed']:.3e} particle-steps/s, {c['written']} "
                      f"checkpoints in {c['wall_time_s']:.3f} s", file=sys.stderr, flush=True)
    best = {k: max(r["speed"] for r in v) for k, v in runs.items()}
    written = sum(r["checkpoints"] for r in runs["with"])
    spent = sum(r["checkpoint_wall_time_s"] for r in runs["with"])
    share = [r["checkpoint_wall_time_s"] / r["production_wall_time_s"] for r in runs["with"]]
    out = {"benchmark": "checkpoint_cost", "repeats": args.repeats, "stroke": args.stroke,
           "speed_with": best["with"], "speed_without": best["without"],
           "ratio_with_vs_without": best["with"] / best["without"],
           "checkpoints_per_run": runs["with"][0]["checkpoints"],
           "ms_per_checkpoint": 1e3 * spent / written if written else None,
           "checkpoint_share_of_production": max(share), "runs": runs}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
