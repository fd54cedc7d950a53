"""The implicit squeeze against the explicit one: speed and agreement, side by side.

Each scene runs twice from the same seed, ``lubrication.squeeze = "explicit"``
and ``"implicit"`` (docs/time-step.md, "Implicit squeeze"), as ``pastex run``
children; the cost is the child's CPU time (``getrusage``: other jobs on the
shared machine do not enter it), the speed-up explicit over implicit.

* ``rheometer``: 300 bidisperse spheres (d, 1.4 d, 1:1 by volume) at phi =
  0.54, mu_p = 0.2, kn = 1e4, full lubrication with h_min = 0.001 d_ij, St <=
  0.01, strain 0.2 from the packing: the time step is lubrication-limited
  explicit, contact-limited implicit. Agreement: the relative viscosity of
  every sample of the two time series (they start from the same packing and
  part only slowly) and the window means.
* ``die``: the tests' tiny force-driven die (``tests/die_cases.py``, F = 3)
  at h_min = 0.001 d_ij over 4 time units: die velocity and total pressure
  drop (a short, unsteady window: the two trajectories part like two seeds').

Usage::

    python benchmarks/implicit_squeeze.py [--out runs/implicit_squeeze] [--only rheometer die]

The last line is one JSON object: per scene ``cpu_explicit_s``,
``cpu_implicit_s``, ``speedup``, ``steps_explicit``, ``steps_implicit``,
``iterations_per_step`` and the agreement figures.
"""

from __future__ import annotations

import argparse
import csv
import json
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

RHEOMETER = """scene = "rheometer"
seed = 3
[paste]
diameters = [1.0, 1.4]
basis = "volume"
small_share = 0.5
volume_fraction = 0.54
count = 300
[contact]
stiffness = 1.0e4
friction = 0.2
[lubrication]
viscosity = 1.0
h_min = 0.001
h_max = 0.05
squeeze = "{squeeze}"
[shear]
rate = 1.0e-4
strain = 0.2
samples_per_strain = 100
[time]
stokes_max = 0.01
"""


def die_case(squeeze: str) -> str:
    from tests.die_cases import TINY_DIE

    return (TINY_DIE.format(force=3.0).replace("h_min = 0.02", "h_min = 0.001")
            .replace("h_max = 0.1", f'h_max = 0.1\nsqueeze = "{squeeze}"')
            + "[run]\nduration = 4.0\nintervals = 8\nfield_frames = 0\n"
            "compaction_steps = 2000\n")


def run(case_text: str, out: Path) -> tuple[dict, float, Path]:
    """One ``pastex run`` child: its summary and CPU time [s]."""
    out.parent.mkdir(parents=True, exist_ok=True)
    case = out.with_suffix(".toml")
    case.write_text(case_text)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-m", "pastex", "run", str(case), "--out", str(out),
                    "--quiet", "--overwrite"], check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return json.loads((out / "summary.json").read_text()), cpu, out


def _pair(scene: str, texts: dict, out: Path) -> dict:
    runs = {k: run(t, out / f"{scene}_{k}") for k, t in texts.items()}
    (se, ce, _), (si, ci, _) = runs["explicit"], runs["implicit"]
    row = {"cpu_explicit_s": round(ce, 2), "cpu_implicit_s": round(ci, 2),
           "speedup": round(ce / ci, 2), "steps_explicit": se["steps"],
           "steps_implicit": si["steps"],
           "iterations_per_step": round(si["squeeze_iterations_per_step"], 2),
           "solves_at_maxiter": si["squeeze_solves_at_maxiter"]}
    return row, runs


def rheometer(out: Path) -> dict:
    row, runs = _pair("rheometer", {k: RHEOMETER.format(squeeze=k)
                                    for k in ("explicit", "implicit")}, out)
    series = {}
    for k, (_, _, d) in runs.items():
        with open(d / "timeseries.csv") as f:
            series[k] = np.array([float(r["relative_viscosity"]) for r in csv.DictReader(f)])
    e, i = series["explicit"], series["implicit"]
    n = min(len(e), len(i))
    row["samples"] = int(n)
    row["max_sample_difference"] = float(np.max(np.abs(i[:n] - e[:n]) / np.abs(e[:n])))
    row["relative_viscosity_explicit"] = runs["explicit"][0]["relative_viscosity"]
    row["relative_viscosity_implicit"] = runs["implicit"][0]["relative_viscosity"]
    return row


def die(out: Path) -> dict:
    row, runs = _pair("die", {k: die_case(k) for k in ("explicit", "implicit")}, out)
    for key in ("die_velocity", "pressure_drop_total"):
        a, b = runs["explicit"][0][key], runs["implicit"][0][key]
        row[f"{key}_explicit"], row[f"{key}_implicit"] = a, b
        row[f"{key}_difference"] = (b - a) / a
    return row


SCENES = {"rheometer": rheometer, "die": die}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "implicit_squeeze")
    ap.add_argument("--only", nargs="+", choices=list(SCENES), default=list(SCENES))
    args = ap.parse_args(argv)
    result = {}
    for name in args.only:
        result[name] = SCENES[name](args.out)
        print(f"{name}: {result[name]}", file=sys.stderr, flush=True)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
