"""Speed against accuracy of the coupled model: scheme, coupling interval, cell size.

Two problems, each a set of ``pastex run`` child processes:

terzaghi
    the DEM consolidation column (W 8 d x D 4 d x H ~9 d, 565 spheres, drag
    time 0.07, 360 samples; the CI test's): one drained run gives E_oed, then coupled runs
    to T_v ~ 2; error = max(|T50 error|, |T90 error|, largest settlement
    error, largest mid-height pressure deviation / load) against the series.
die
    the coupled ram extrusion of ``benchmarks/coupling_overhead.py`` (W 12 d,
    stroke 1.5 d); error = relative difference of the mean ram force and of
    the pore part of the total pressure drop against the most resolved run
    (implicit, N = 5, 1 d cells).

Wall time is the production wall time of each run. Writes
``docs/figures/speed_accuracy.png`` and ``benchmarks/speed_accuracy.json``;
the last stdout line is the JSON summary.

Usage::

    python benchmarks/speed_accuracy.py [--only terzaghi|die] [--workers 1]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

COLUMN = """scene = "column"
seed = 1
[column]
width = 8.0
depth = 4.0
height = 12.0
preload = 2.0
load = 2.0
damping_time = 0.07
{modulus}
[run]
duration = {duration}
samples = 360
jam_steps = 60000
settle_steps = 5000
[coupling]
enabled = {enabled}
scheme = "{scheme}"
interval = {interval}
cell_size = {cell}
"""

DIE = ROOT / "examples" / "coupled_small_die.toml"

TERZAGHI_POINTS = [("lagged", 1, 2.0), ("lagged", 2, 2.0), ("lagged", 4, 2.0),
                   ("implicit", 2, 2.0), ("implicit", 5, 2.0), ("implicit", 10, 2.0),
                   ("implicit", 20, 2.0), ("implicit", 40, 2.0),
                   ("lagged", 2, 3.0)]
DIE_POINTS = [("implicit", 5, 1.0), ("implicit", 10, 2.0), ("implicit", 20, 2.0),
              ("implicit", 40, 2.0), ("implicit", 20, 4.0), ("implicit", 20, 1.0),
              ("lagged", 10, 2.0), ("lagged", 20, 2.0)]
DEFAULT = ("implicit", 20, 2.0)


def _run(text: str, tag: str) -> dict | None:
    with tempfile.TemporaryDirectory() as tmp:
        case = Path(tmp) / f"{tag}.toml"
        case.write_text(text)
        out = Path(tmp) / "out"
        proc = subprocess.run([sys.executable, "-m", "pastex", "run", str(case), "--out",
                               str(out), "--quiet"], capture_output=True, text=True)
        if proc.returncode != 0:
            return {"failed": proc.stderr.strip().splitlines()[-1][:200]}
        return json.loads((out / "summary.json").read_text())


def terzaghi_point(args):
    scheme, interval, cell, modulus = args
    s = _run(COLUMN.format(modulus=f"oedometric_modulus = {modulus!r}", duration=36.0,
                           enabled="true", scheme=scheme, interval=interval, cell=cell),
             "terzaghi")
    p = {"problem": "terzaghi", "scheme": scheme, "interval": interval, "cell_size": cell}
    if "failed" in s:
        return {**p, "error": None, "reason": s["failed"]}
    err = max(abs(s["T50_error"]), abs(s["T90_error"]), s["settlement_error_max"],
              s["pore_pressure_deviation_max"])
    return {**p, "error": err, "wall_time_s": s["production_wall_time_s"],
            "T50_error": s["T50_error"], "T90_error": s["T90_error"],
            "settlement_error_max": s["settlement_error_max"],
            "pore_pressure_deviation_max": s["pore_pressure_deviation_max"]}


def die_point(args):
    scheme, interval, cell = args
    from pastex.case import derived_case

    coupling = {"scheme": scheme, "interval": interval, "cell_size": cell}
    s = _run(derived_case(DIE, coupling=coupling), "die")
    p = {"problem": "die", "scheme": scheme, "interval": interval, "cell_size": cell}
    if "failed" in s:
        return {**p, "reason": s["failed"]}
    return {**p, "wall_time_s": s["production_wall_time_s"], "ram_force": s["ram_force"],
            "pore_drop": s["pore_pressure_drop_total"], "die_velocity": s["die_velocity"]}


def plot(points, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401 - matplotlib.ticker below

    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.2))
    for ax, problem, label in ((axes[0], "terzaghi", "error against Terzaghi's series"),
                               (axes[1], "die", "error against the most resolved run")):
        sel = [p for p in points if p["problem"] == problem and p.get("error") is not None
               and p.get("wall_time_s")]
        for p in sel:
            key = (p["scheme"], p["interval"], p["cell_size"])
            ax.loglog(p["wall_time_s"], max(p["error"], 1e-4),
                      "s" if p["scheme"] == "implicit" else "o",
                      color="C3" if key == DEFAULT else ("C0" if p["scheme"] == "implicit"
                                                         else "C1"), ms=7)
            tag = f"{p['scheme'][0]} N{p['interval']} h{p['cell_size']:g}"
            if p["error"] == 0:
                tag += " = ref. (0)"
            ax.annotate(tag, (p["wall_time_s"], max(p["error"], 1e-4)), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")
        front = sorted(sel, key=lambda p: p["wall_time_s"])
        best, line = float("inf"), []
        for p in front:
            if p["error"] < best:
                best = p["error"]
                line.append(p)
        if line:
            ax.loglog([p["wall_time_s"] for p in line], [max(p["error"], 1e-4) for p in line],
                      "k--", lw=0.8, label="Pareto front")
        # wall times span about a decade: label 1, 2, 5 x 10^n, no minor labels
        ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("production wall time [s]")
        ax.set_ylabel(label)
        ax.set_title(problem + " (square: implicit, circle: lagged; red: default)", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("terzaghi", "die"), default=None)
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    points = []
    with ProcessPoolExecutor(args.workers) as pool:
        if args.only in (None, "terzaghi"):
            drained = _run(COLUMN.format(modulus="", duration=5.0, enabled="false",
                                         scheme="lagged", interval=2, cell=2.0), "drained")
            modulus = drained["oedometric_modulus_apparent"]
            for p in pool.map(terzaghi_point, [(*t, modulus) for t in TERZAGHI_POINTS]):
                points.append(p)
                print(json.dumps(p), file=sys.stderr, flush=True)
        if args.only in (None, "die"):
            die = list(pool.map(die_point, DIE_POINTS))
            ref = die[0]
            for p in die:
                if "ram_force" in p and "ram_force" in ref:
                    p["error"] = max(abs(p["ram_force"] / ref["ram_force"] - 1),
                                     abs(p["pore_drop"] / ref["pore_drop"] - 1))
                else:
                    p["error"] = None
                points.append(p)
                print(json.dumps(p), file=sys.stderr, flush=True)
    fig = ROOT / "docs" / "figures" / "speed_accuracy.png"
    plot(points, fig)
    (ROOT / "benchmarks" / "speed_accuracy.json").write_text(json.dumps(points, indent=1) + "\n")
    summary = {"benchmark": "speed_accuracy", "points": len(points),
               "figure": str(fig.relative_to(ROOT)),
               "default": {p["problem"]: p.get("error") for p in points
                           if (p["scheme"], p["interval"], p["cell_size"]) == DEFAULT}}
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
