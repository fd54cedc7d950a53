"""Stability map of the two coupling schemes on the DEM consolidation column.

For each scheme (``lagged``, ``implicit``), coupling interval N (DEM steps per
pressure solve), permeability k/d^2 (constant-k model) and pressure cell size,
a small jammed column (``scene = "column"``, W 6 d x D 3 d x H 16 d, ~500
spheres, kn = 1e4, the step load 2 on a preload 2) is loaded and run for
max(4000, 12 N) DEM steps. A point is **stable** when the run finishes (no
lost or non-finite particle) and the pore pressure stays bounded: max |p|
below 20 x the load over the run and, over its last third, the step-to-step
change of the largest cell pressure below the load (no growing oscillation of
the pressure, hence of the drag). Otherwise it is unstable.

The map is drawn against the lagged scheme's predicted limit, the particles'
drainage relaxation time: N dt < 2 rho_p phi k / mu (docs/coupling.md).

Usage::

    python benchmarks/stability_map.py [--quick] [--workers 2]

Writes ``docs/figures/stability_map.png`` and ``benchmarks/stability_map.json``;
the last stdout line is the JSON summary.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOAD = 2.0

CASE = """scene = "column"
seed = 1
[column]
width = 8.0
depth = 3.0
height = 16.0
preload = 2.0
load = {load}
damping_time = 0.02
[run]
duration = {duration}
samples = 8
jam_steps = 40000
settle_steps = 3000
[coupling]
enabled = true
scheme = "{scheme}"
interval = {interval}
cell_size = {cell}
permeability = "constant"
permeability_value = {k}
"""


def run_point(args):
    scheme, interval, k, cell, dt = args
    steps = max(4000, 12 * interval)
    with tempfile.TemporaryDirectory() as tmp:
        case = Path(tmp) / "case.toml"
        case.write_text(CASE.format(load=LOAD, duration=steps * dt, scheme=scheme,
                                    interval=interval, cell=cell, k=k))
        out = Path(tmp) / "out"
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "pastex", "run", str(case), "--out",
                               str(out), "--quiet"], capture_output=True, text=True)
        wall = time.perf_counter() - t0
        point = {"scheme": scheme, "interval": interval, "permeability": k, "cell_size": cell,
                 "steps": steps, "wall_time_s": wall}
        if proc.returncode != 0:
            point.update(stable=False, reason=proc.stderr.strip().splitlines()[-1][:160])
            return point
        rows = list(csv.DictReader(open(out / "coupling.csv")))
        pmax = [float(r["pore_pressure_max"]) for r in rows]
        pmin = [float(r["pore_pressure_min"]) for r in rows]
        big = max(max(abs(a), abs(b)) for a, b in zip(pmax, pmin))
        tail = pmax[-max(2, len(pmax) // 3):]
        jump = max(abs(a - b) for a, b in zip(tail[1:], tail[:-1])) if len(tail) > 1 else 0.0
        stable = math.isfinite(big) and big < 20 * LOAD and jump < LOAD
        point.update(stable=bool(stable), max_pressure=big, late_jump=jump,
                     coupling_steps=len(rows),
                     reason="" if stable else ("pressure unbounded" if big >= 20 * LOAD
                                               else "growing oscillation"))
        return point


def time_step():
    from pastex.scenes import load_case
    from pastex.scenes.column import ColumnSimulation

    with tempfile.TemporaryDirectory() as tmp:
        case = Path(tmp) / "c.toml"
        case.write_text(CASE.format(load=LOAD, duration=1.0, scheme="lagged", interval=1,
                                    cell=2.0, k=1e-3))
        _, c = load_case(case)
        sim = ColumnSimulation(c, Path(tmp), quiet=True)
        return sim.dt, c.paste.density


def plot(points, dt, rho, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    schemes = sorted({p["scheme"] for p in points})
    cells = sorted({p["cell_size"] for p in points})
    fig, axes = plt.subplots(len(schemes), len(cells),
                             figsize=(3.6 * len(cells), 3.2 * len(schemes)),
                             squeeze=False, sharex=True, sharey=True)
    ks = np.logspace(-5.5, -0.5, 50)
    limit = 2 * rho * 0.62 * ks / 1.0 / dt       # N at the lagged drainage limit (mu = 1)
    for i, s in enumerate(schemes):
        for j, h in enumerate(cells):
            ax = axes[i][j]
            sel = [p for p in points if p["scheme"] == s and p["cell_size"] == h]
            for p in sel:
                ax.plot(p["permeability"], p["interval"], "o" if p["stable"] else "x",
                        color="C2" if p["stable"] else "C3", ms=6)
            ax.plot(ks, limit, "k--", lw=1, label="lagged limit N dt = 2 rho phi k/mu")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_ylim(0.7, 1500)
            ax.set_title(f"{s}, cell {h:g} d", fontsize=9)
            if i == len(schemes) - 1:
                ax.set_xlabel("permeability k / d^2 [-]")
            if j == 0:
                ax.set_ylabel("coupling interval N [DEM steps]")
    # one legend for the figure, beside the title (inside a panel it hid a point)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="upper right", frameon=False)
    fig.suptitle("coupling stability on the DEM column (o stable, x unstable)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer points (a smoke run)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    dt, rho = time_step()
    intervals = [1, 10, 100] if args.quick else [1, 3, 10, 30, 100, 300, 1000]
    perms = [1e-4, 1e-2] if args.quick else [1e-5, 1e-4, 1e-3, 1e-2, 1e-1]
    cells = [2.0] if args.quick else [1.0, 2.0, 4.0]
    jobs = [(s, n, k, h, dt) for s in ("lagged", "implicit") for h in cells for k in perms
            for n in intervals]
    points = []
    with ProcessPoolExecutor(args.workers) as pool:
        for i, p in enumerate(pool.map(run_point, jobs)):
            points.append(p)
            print(f"[{i + 1}/{len(jobs)}] {p['scheme']:8s} N {p['interval']:5d} "
                  f"k {p['permeability']:.0e} "
                  f"h {p['cell_size']:g}: {'stable' if p['stable'] else 'UNSTABLE ' + p['reason']}",
                  file=sys.stderr, flush=True)
    fig = ROOT / "docs" / "figures" / "stability_map.png"
    plot(points, dt, rho, fig)
    summary = {"benchmark": "stability_map", "time_step": dt, "density": rho,
               "points": len(points),
               "stable_lagged": sum(p["stable"] for p in points if p["scheme"] == "lagged"),
               "stable_implicit": sum(p["stable"] for p in points if p["scheme"] == "implicit"),
               "figure": str(fig.relative_to(ROOT))}
    (ROOT / "benchmarks" / "stability_map.json").write_text(
        json.dumps({"summary": summary, "points": points}, indent=1) + "\n")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
