"""Liquid phase migration in ram extrusion: coupled model against the uncoupled baseline.

One billet (``examples/migration_billet.toml``: W0 = 24 d, barrel 37 d, W = 12 d,
die land 6 d, depth 2 d, a 12 d stroke) and three pastes:

yield
    frictional spheres (mu_p = 1) pre-compacted to phi_0 = 0.61, above the
    jamming fraction of frictional spheres (~0.585): the paste must dilate to
    flow, the liquid it would draw holds it (suction) down to the cavitation
    pressure, so its strength falls much less with the ram speed;
viscous
    frictionless spheres (mu_p = 0) at phi_0 = 0.55, far below their jamming
    fraction (0.64): lubrication stresses, proportional to the rate;
cohesive
    frictional spheres (mu_p = 1) that stick (pull-off force F_a = 2 within
    0.05 d_ij, ``contact.cohesion``) in a loose billet, phi_0 = 0.55: a network
    with a yield stress of its own that consolidates under load, so the ram
    squeezes its liquid out (the soil-mechanics picture of a "normally
    consolidated" paste, where the dense frictional one is "over-consolidated").

Each paste runs at ram velocities spanning 30x (the cohesive paste also at
100x below the fastest, part "slowest"), coupled and uncoupled (the
uncoupled baseline with its fluid tracked, ``coupling.track_fluid``), and
coupled at three permeability scales (100x) at the fastest ram, over seeds
1-3; the cohesive paste's coupled rams also on 1 d pressure cells instead of
2 d (part "cells": how much of the composition is resolution), and there with
a liquid that holds a suction of 10 before it cavitates instead of 1 (part
"tension": the fast ram's dilation is then held undrained). Every run
directory is kept and reused: an interrupted study resumes where it stopped
(``--out`` again). Outputs in ``--out``:

* ``migration_study.json``: per paste, velocity and model, the means and
  3-standard-error bands of the measures of :func:`pastex.migration.run_metrics`;
* ``extrudate_vs_extruded.png``: extrudate volume fraction against extruded
  fraction, one curve per velocity, coupled beside uncoupled;
* ``ram_force.png``: ram force against ram displacement;
* ``billet_maps.png``: the billet's volume fraction at the end of the stroke,
  fastest and slowest ram, coupled and uncoupled;
* ``extrudate_vs_velocity.png``: first-extrudate volume fraction (and its
  difference from the billet) against ram velocity and against the migration
  number Pi, in the form of the experimental plots (liquid content against
  ram speed).

Usage::

    python examples/migration_study.py [--out runs/migration_study] [--workers 2]
        [--seeds 1 2 3] [--pastes yield viscous]
        [--only extremes k_scan middle phi_scan slowest cells tension]
        [--velocities 0.5] [--plot-only] [--table]

The full study is about five hours on two cores (the slowest ram dominates);
its last line is one JSON object with the headline numbers.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from pastex.case import merged_tables, read_toml
from pastex.migration import mean_band, read_run, run_metrics
from pastex.sweep import set_coupling

HERE = Path(__file__).resolve().parent
BASE = HERE / "migration_billet.toml"

#: the pastes: case keys and the permeability scales of their scan
PASTES = {
    "yield": {"contact": {"friction": 1.0}, "paste": {"fill_fraction": 0.61},
              "coupling": {"cavitation_pressure": -1.0, "permeability_scale": 1.0},
              "k_scan": (0.1, 1.0, 10.0)},
    "viscous": {"contact": {"friction": 0.0}, "paste": {"fill_fraction": 0.55},
                "coupling": {"cavitation_pressure": -1.0, "permeability_scale": 10.0},
                "k_scan": (1.0, 10.0, 100.0)},
    "cohesive": {"contact": {"friction": 1.0, "cohesion": 2.0},
                 "paste": {"fill_fraction": 0.55},
                 "coupling": {"cavitation_pressure": -1.0, "permeability_scale": 0.1},
                 "k_scan": (0.01, 0.1, 1.0),
                 "phi_scan": (0.52, 0.55, 0.58),
                 # 100x below the fastest ram: Pi ~ 0.3-0.5 where 1/60 gives 0.07
                 "slowest": 0.005,
                 # finer pressure cells (part "cells"): the 2 d cells' start-up
                 # and first-extrudate offsets are resolution, not drainage
                 "cells": (1.0,),
                 # part "tension": the liquid holds a suction of 10 before it
                 # cavitates (-1's vapour at the fast ram falls 13x), on 1 d
                 # cells, at the fastest and slowest rams
                 "tension": {"cavitation_pressure": -10.0, "cell_size": 1.0}},
}
#: ram velocities [d/time], 30x
VELOCITIES = (0.5, 0.1, 0.5 / 30.0)
MODELS = ("coupled", "uncoupled")
#: ram velocities of the solids-content scan (coupled): the two either side
#: of the cohesive paste's threshold at phi_0 = 0.55
PHI_SCAN_VELOCITIES = VELOCITIES[:2]


def velocities(paste: str) -> tuple[float, ...]:
    """The ram velocities of ``paste``, fastest first: :data:`VELOCITIES` and
    the paste's ``slowest`` if it has one (part "slowest" of the study)."""
    extra = PASTES[paste].get("slowest")
    return VELOCITIES if extra is None else (*VELOCITIES, float(extra))


def case_data(paste: str, velocity: float, model: str, seed: int,
              k_scale: float | None = None, phi_0: float | None = None,
              cell_size: float | None = None, cavitation: float | None = None,
              base=BASE) -> dict:
    """The case of one run as a dict (the base billet with the paste's keys;
    ``k_scale``, ``phi_0``, ``cell_size`` [d] and ``cavitation`` [kn/d]
    replace the paste's permeability scale, billet volume fraction,
    pressure-cell edge and cavitation pressure)."""
    spec = PASTES[paste]
    data = merged_tables(read_toml(base), {t: spec[t] for t in ("contact", "paste", "coupling")})
    data["seed"] = int(seed)
    data["drive"]["ram_velocity"] = float(velocity)
    data["title"] = f"migration study: {paste} paste, V = {velocity:.4g}, {model}, seed {seed}"
    if k_scale is not None:
        data["coupling"]["permeability_scale"] = float(k_scale)
    if phi_0 is not None:
        data["paste"]["fill_fraction"] = float(phi_0)
    if cell_size is not None:
        data["coupling"]["cell_size"] = float(cell_size)
    if cavitation is not None:
        data["coupling"]["cavitation_pressure"] = float(cavitation)
        data["title"] += f", cavitation at {cavitation:g}"
    if model == "uncoupled":
        set_coupling(data, False)
    return data


def run_name(paste, velocity, model, seed, k_scale=None, phi_0=None, cell_size=None,
             cavitation=None) -> str:
    k = "" if k_scale is None else f"_k{k_scale:g}"
    phi = "" if phi_0 is None else f"_phi{phi_0:g}"
    cell = "" if cell_size is None else f"_c{cell_size:g}"
    cav = "" if cavitation is None else f"_cav{cavitation:g}"
    return f"{paste}_v{velocity:.4g}_{model}{k}{phi}{cell}{cav}_s{seed}"


#: parts of the study (``--only``)
PARTS = ("extremes", "k_scan", "middle", "phi_scan", "slowest", "cells", "tension")


def part_of(run: dict) -> str:
    """Which part of the study a run belongs to (a key of :data:`PARTS`)."""
    if run.get("cavitation") is not None:
        return "tension"
    if run.get("cell_size") is not None:
        return "cells"
    if run.get("k_scale") is not None:
        return "k_scan"
    if run.get("phi_0") is not None:
        return "phi_scan"
    if run["velocity"] not in VELOCITIES:
        return "slowest"
    return "extremes" if run["velocity"] in (VELOCITIES[0], VELOCITIES[-1]) else "middle"


def plan(pastes, seeds, parts=PARTS) -> list[dict]:
    """Every run of the study (of ``parts``), in the order they are run."""
    runs = []
    for paste in pastes:
        for seed in seeds:
            for v in velocities(paste):
                for model in MODELS:
                    runs.append(dict(paste=paste, velocity=v, model=model, seed=seed))
            for k in PASTES[paste]["k_scan"]:
                if k != PASTES[paste]["coupling"]["permeability_scale"]:
                    runs.append(dict(paste=paste, velocity=VELOCITIES[0], model="coupled",
                                     seed=seed, k_scale=k))
            for phi in PASTES[paste].get("phi_scan", ()):
                if phi != PASTES[paste]["paste"]["fill_fraction"]:
                    runs += [dict(paste=paste, velocity=v, model="coupled", seed=seed,
                                  phi_0=phi) for v in PHI_SCAN_VELOCITIES]
            runs += [dict(paste=paste, velocity=v, model="coupled", seed=seed, k_scale=k,
                          cell_size=c) for (v, k), c in _cell_runs(paste)]
            runs += [dict(paste=paste, model="coupled", seed=seed, **t)
                     for t in _tension_runs(paste)]
    # the extreme velocities first (slowest first: they dominate the wall
    # time; coupled before uncoupled), then the permeability scan, the middle
    # velocity, the solids scan, the paste's slowest ram, the finer cells,
    # the stronger liquid
    runs.sort(key=lambda r: (PARTS.index(part_of(r)), r["velocity"], r["model"] != "coupled"))
    return [r for r in runs if part_of(r) in parts]


def _cell_runs(paste: str) -> list:
    """The coupled runs of part "cells": ((velocity, k_scale), cell_size) for
    each of the paste's finer cell sizes: every velocity but the middle one at
    the paste's own permeability, and the fastest ram at the scan's smallest
    (the undrained limit, where what is left is the model's resolution)."""
    spec = PASTES[paste]
    k_min = min(spec["k_scan"])
    pairs = [(v, None) for v in velocities(paste) if v != VELOCITIES[1]]
    if k_min != spec["coupling"]["permeability_scale"]:
        pairs.append((VELOCITIES[0], k_min))
    return [(pair, c) for c in spec.get("cells", ()) for pair in pairs]


def _tension_runs(paste: str) -> list[dict]:
    """The keys of part "tension" (beside paste, model and seed): the fastest
    and slowest rams with the paste's ``tension`` cavitation pressure and
    cell size, if it has one."""
    spec = PASTES[paste].get("tension")
    if spec is None:
        return []
    return [dict(velocity=v, cell_size=spec["cell_size"],
                 cavitation=spec["cavitation_pressure"])
            for v in (velocities(paste)[0], velocities(paste)[-1])]


def _tension_key(velocity, cell_size, cavitation) -> str:
    return f"cav{cavitation:g}_c{cell_size:g}_v{velocity:.4g}"


def _comparable(case: dict) -> dict:
    """A run's full case as compared for reuse: :func:`pastex.sweep.comparable_case`
    (read through the current schema, title and [output] aside), and an
    uncoupled run without the [coupling] keys only the pressure solve reads."""
    from pastex.coupling.section import SOLVE_ONLY_KEYS
    from pastex.sweep import comparable_case

    full = comparable_case(case)
    if full is not None and not full["coupling"]["enabled"]:
        for key in SOLVE_ONLY_KEYS:
            full["coupling"].pop(key, None)
    return full


def run_all(runs, out: Path, workers: int) -> None:
    """Run what is missing on ``workers`` processes, reporting each as it ends
    (:func:`pastex.study.run_missing`)."""
    from pastex.study import run_missing

    run_missing({run_name(**r): case_data(**r) for r in runs}, out, workers,
                "migration study", comparable=_comparable)


# ---------------------------------------------------------------------------
# aggregation

def aggregate(out: Path, pastes, seeds) -> dict:
    """Means and 3-standard-error bands over seeds of every measure."""
    result = {"pastes": {}, "velocities": list(VELOCITIES), "seeds": list(seeds)}
    for paste in pastes:
        spec = PASTES[paste]
        entry = {"phi_0": spec["paste"]["fill_fraction"], "mu_p": spec["contact"]["friction"],
                 "cohesion": spec["contact"].get("cohesion", 0.0),
                 "cavitation_pressure": spec["coupling"]["cavitation_pressure"],
                 "permeability_scale": spec["coupling"]["permeability_scale"],
                 "velocities": list(velocities(paste)),
                 "series": {}, "k_scan": {}, "phi_scan": {}, "cells": {}, "tension": {}}
        for model in MODELS:
            for v in velocities(paste):
                entry["series"][f"{model}_v{v:.4g}"] = _group(
                    out, [dict(paste=paste, velocity=v, model=model, seed=s) for s in seeds])
        for k in spec["k_scan"]:
            kk = None if k == spec["coupling"]["permeability_scale"] else k
            entry["k_scan"][f"k{k:g}"] = _group(
                out, [dict(paste=paste, velocity=VELOCITIES[0], model="coupled", seed=s,
                           k_scale=kk) for s in seeds])
        for phi in spec.get("phi_scan", ()):
            pp = None if phi == spec["paste"]["fill_fraction"] else phi
            for v in PHI_SCAN_VELOCITIES:
                entry["phi_scan"][f"phi{phi:g}_v{v:.4g}"] = _group(
                    out, [dict(paste=paste, velocity=v, model="coupled", seed=s, phi_0=pp)
                          for s in seeds])
        for (v, k), c in _cell_runs(paste):
            entry["cells"][_cell_key(v, k, c)] = _group(
                out, [dict(paste=paste, velocity=v, model="coupled", seed=s, k_scale=k,
                           cell_size=c) for s in seeds])
        for t in _tension_runs(paste):
            entry["tension"][_tension_key(**t)] = _group(
                out, [dict(paste=paste, model="coupled", seed=s, **t) for s in seeds])
        result["pastes"][paste] = entry
    return result


def _cell_key(velocity, k_scale, cell_size) -> str:
    k = "" if k_scale is None else f"_k{k_scale:g}"
    return f"c{cell_size:g}_v{velocity:.4g}{k}"


def _group(out: Path, specs) -> dict:
    metrics = []
    for spec in specs:
        d = out / run_name(**spec)
        if (d / "summary.json").is_file():
            metrics.append(run_metrics(d))
    group = {"runs": len(metrics)}
    if metrics:
        for key in metrics[0]:
            group[key] = list(mean_band([m[key] for m in metrics]))
    return group


# ---------------------------------------------------------------------------
# charts

def _colors(n):
    import matplotlib.pyplot as plt

    return [plt.cm.viridis(x) for x in np.linspace(0.0, 0.85, n)]


def _runs_of(out, paste, v, model, seeds):
    return [read_run(out / run_name(paste, v, model, s)) for s in seeds
            if (out / run_name(paste, v, model, s) / "summary.json").is_file()]


def _series(out, paste, seeds):
    """(colour, velocity, model, line style, runs) of each curve with runs."""
    for color, v in zip(_colors(len(velocities(paste))), velocities(paste)):
        for model, style in zip(MODELS, ("-", "--")):
            runs = _runs_of(out, paste, v, model, seeds)
            if runs:
                yield color, v, model, style, runs


def _label(ax, xlabel, ylabel, title):
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)


def _finish(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_extrudate(out: Path, pastes, seeds) -> Path:
    """Cumulative extrudate volume fraction against extruded fraction (seed means)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(pastes), figsize=(5.5 * len(pastes), 4.2), squeeze=False)
    grid = np.linspace(0.02, 1.0, 40)
    for ax, paste in zip(axes[0], pastes):
        billets = []
        for color, v, model, style, runs in _series(out, paste, seeds):
            curves = []
            for r in runs:
                solid, fluid = r["extruded_solid"], r["extruded_fluid"]
                share = solid / solid[-1]
                s = np.interp(grid, share, solid)
                f = np.interp(grid, share, fluid)
                curves.append(s / (s + f))
                billets.append(r.summary["billet_volume_fraction_mapped"])
            ax.plot(grid * np.mean([r["extruded_fraction"][-1] for r in runs]),
                    np.mean(curves, axis=0), style, color=color,
                    label=f"V = {v:.3g} d/t, {model}")
        if billets:
            ax.axhline(np.mean(billets), color="0.4", lw=0.8)
            ax.axhspan(np.mean(billets) - 0.01, np.mean(billets) + 0.01, color="0.85", zorder=0,
                       label="billet phi_0 +- 0.01")
        _label(ax, "extruded fraction of the billet's solid",
               "extrudate phi (accumulated solid / (solid + liquid))",
               f"{paste} paste (mean of {len(seeds)} seeds)")
    return _finish(fig, out / "extrudate_vs_extruded.png")


def plot_force(out: Path, pastes, seeds) -> Path:
    """Ram force against ram displacement, normalised by the second-quarter mean."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(pastes), figsize=(5.5 * len(pastes), 4.2), squeeze=False)
    for ax, paste in zip(axes[0], pastes):
        for color, v, model, style, runs in _series(out, paste, seeds):
            x = runs[0]["ram_displacement"]
            n = min(len(r["ram_force"]) for r in runs)
            f = np.mean([r["ram_force"][:n] for r in runs], axis=0)
            sel = (x[:n] >= 0.25 * x[n - 1]) & (x[:n] <= 0.5 * x[n - 1])
            ref = f[sel].mean() if sel.any() and f[sel].mean() > 0 else np.nan
            ax.plot(x[:n], f / ref, style, color=color, label=f"V = {v:.3g}, {model}")
        ax.axhline(1.0, color="0.5", lw=0.6)
        _label(ax, "ram displacement x [d]", "F(x) / F(x_0) (x_0: second quarter of the stroke)",
               f"{paste} paste: ram force")
    return _finish(fig, out / "ram_force.png")


def plot_maps(out: Path, pastes, seed) -> Path:
    """The billet's volume fraction at the end, fastest and slowest ram, both models."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    from pastex.plots import read_cell_fields

    cases = [(p, v, m) for p in pastes for v in (VELOCITIES[0], velocities(p)[-1])
             for m in MODELS]
    fig, axes = plt.subplots(len(cases) // 2, 2, figsize=(11, 2.2 * len(cases) // 2 + 0.6),
                             squeeze=False)
    mappable = None
    for ax, (paste, v, model) in zip(axes.ravel(), cases):
        d = out / run_name(paste, v, model, seed) / "fields"
        frames = sorted(d.glob("fields_*.vtu")) if d.is_dir() else []
        ax.set_axis_off()
        if not frames:
            ax.set_title(f"{paste}, V = {v:.3g}, {model}: not run", fontsize=8)
            continue
        f = read_cell_fields(frames[-1])
        phi = f.scalar("volume_fraction")
        empty = ~np.isfinite(phi) | (phi <= 0)
        coll = PolyCollection(f.polygons(), array=np.where(empty, np.nan, phi), cmap="magma",
                              edgecolors="none")
        coll.set_clim(0.45, 0.65)
        coll.cmap.set_bad("0.8")
        ax.add_collection(coll)
        xmin, xmax, ymin, ymax = f.bounds()
        ax.set_xlim(xmin, xmax)
        ax.set_ylim(ymin, ymax)
        ax.set_aspect("equal")
        ax.set_title(f"{paste}, V = {v:.3g}, {model} (seed {seed}, end of stroke)", fontsize=8)
        mappable = coll
    if mappable is not None:
        fig.colorbar(mappable, ax=axes.ravel().tolist(), shrink=0.8,
                     label="volume fraction phi (grey: empty)")
    path = out / "billet_maps.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_trends(out: Path, result: dict) -> Path:
    """First-extrudate phi minus billet against ram velocity and against Pi."""
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    markers = {"yield": "o", "viscous": "s", "cohesive": "^"}
    # one colour per paste; coupled solid and filled, uncoupled dashed and hollow
    colours = {"yield": "tab:blue", "viscous": "tab:orange", "cohesive": "tab:green"}
    for paste, entry in result["pastes"].items():
        for model, fill, line in zip(MODELS, ("full", "none"), ("-", "--")):
            vs, ys, es, pis = [], [], [], []
            for v in velocities(paste):
                g = entry["series"].get(f"{model}_v{v:.4g}", {})
                if not g.get("runs"):
                    continue
                vs.append(v)
                ys.append(g["first_minus_billet"][0])
                es.append(g["first_minus_billet"][1])
                pis.append(g["migration_number"][0])
            if not vs:
                continue
            kw = dict(marker=markers[paste], fillstyle=fill, capsize=3, ls=line,
                      color=colours[paste], label=f"{paste}, {model}")
            a1.errorbar(vs, ys, yerr=es, **kw)
            if model == "coupled":
                a2.errorbar(pis, ys, yerr=es, **kw)
        ks = [(g["migration_number"][0], g["first_minus_billet"]) for g in entry["k_scan"].values()
              if g.get("runs")]
        if ks:
            a2.errorbar([k[0] for k in ks], [k[1][0] for k in ks], yerr=[k[1][1] for k in ks],
                        marker=markers[paste], ls=":", fillstyle="left", capsize=3,
                        color=colours[paste], alpha=0.7,
                        label=f"{paste}, coupled, k scan at V = {VELOCITIES[0]:g}")
        extra = [(f"{paste}, coupled, {c:g} d pressure cells", "*", "-.",
                  [(v, entry["cells"][_cell_key(v, k, size)])
                   for (v, k), size in _cell_runs(paste) if size == c and k is None])
                 for c in PASTES[paste].get("cells", ())]
        runs = _tension_runs(paste)
        if runs:
            extra.append((f"{paste}, coupled, {runs[0]['cell_size']:g} d cells, cavitation at "
                          f"{runs[0]['cavitation']:g}", "P", ":",
                          [(t["velocity"], entry["tension"][_tension_key(**t)]) for t in runs]))
        for label, marker, line, pts in extra:
            pts = [(v, g) for v, g in pts if g.get("runs")]
            if not pts:
                continue
            ys = [g["first_minus_billet"][0] for _, g in pts]
            es = [g["first_minus_billet"][1] for _, g in pts]
            kw = dict(marker=marker, ms=9, ls=line, capsize=3, color=colours[paste],
                      label=label)
            a1.errorbar([v for v, _ in pts], ys, yerr=es, **kw)
            a2.errorbar([g["migration_number"][0] for _, g in pts], ys, yerr=es, **kw)
    from matplotlib.ticker import NullFormatter

    for ax in (a1, a2):
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.axhspan(-0.01, 0.01, color="0.88", zorder=0)
        ax.axhline(-0.02, color="0.6", lw=0.6, ls="--")
        ax.set_ylabel("first third of extrudate: phi_out - phi_billet")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    ticks = sorted({v for paste in result["pastes"] for v in velocities(paste)})
    a1.set_xticks(ticks, [f"{v:.3g}" for v in ticks])
    a1.set_xlabel("ram velocity V [d/time]")
    a1.set_title("composition against ram speed (3-SE bars; grey: within 0.01)")
    a2.set_xlabel("migration number Pi = k P / (mu V L)")
    a2.set_title("composition against Pi")
    return _finish(fig, out / "extrudate_vs_velocity.png")


def plot_solids(out: Path, result: dict) -> Path | None:
    """First-extrudate phi minus billet against the billet's solids content
    (one curve per ram velocity) and against Pi: the form of Mascia et al.'s
    threshold plots (a threshold speed rising with solids content)."""
    import matplotlib.pyplot as plt

    scans = {p: e["phi_scan"] for p, e in result["pastes"].items() if e.get("phi_scan")}
    if not any(g.get("runs") for scan in scans.values() for g in scan.values()):
        return None
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for paste, scan in scans.items():
        for color, v in zip(_colors(len(PHI_SCAN_VELOCITIES)), PHI_SCAN_VELOCITIES):
            pts = [(g["billet"][0], g["first_minus_billet"], g["migration_number"][0])
                   for key, g in scan.items() if key.endswith(f"_v{v:.4g}") and g.get("runs")]
            if not pts:
                continue
            pts.sort()
            kw = dict(marker="^", color=color, capsize=3, label=f"{paste}, V = {v:.3g} d/t")
            a1.errorbar([p[0] for p in pts], [p[1][0] for p in pts],
                        yerr=[p[1][1] for p in pts], **kw)
            a2.errorbar([p[2] for p in pts], [p[1][0] for p in pts],
                        yerr=[p[1][1] for p in pts], ls="none", **kw)
    for ax in (a1, a2):
        ax.axhspan(-0.01, 0.01, color="0.88", zorder=0)
        ax.axhline(-0.02, color="0.6", lw=0.6, ls="--")
        ax.set_ylabel("first third of extrudate: phi_out - phi_billet")
        ax.legend(fontsize=7)
    a1.set_xlabel("billet volume fraction phi_0 (mapped)")
    a1.set_title("composition against solids content (coupled, 3-SE bars)")
    a2.set_xscale("log")
    a2.set_xlabel("migration number Pi = k P / (mu V L)")
    a2.set_title("the same runs against Pi")
    return _finish(fig, out / "extrudate_vs_solids.png")


def _pm(pair, digits=3) -> str:
    mean, band = pair
    if mean is None or not math.isfinite(mean):
        return "-"
    return f"{mean:+.{digits}f} +- {band:.{digits}f}" if band else f"{mean:+.{digits}f}"


def markdown_tables(result: dict) -> str:
    """The study's results as Markdown tables (docs/phase-migration.md)."""
    lines = []
    coarse_size = read_toml(BASE)["coupling"]["cell_size"]     # the study's own cells
    head = ("| V [d/time] | model | runs | first - phi_0 | last - phi_0 | start-up - phi_0 | "
            "F(x)/F(x_0) | ram pressure | Pi | gas made / liquid out | wall [min] |")
    for paste, entry in result["pastes"].items():
        lines += [f"**{paste}** paste: phi_0 {entry['phi_0']}, mu_p {entry['mu_p']}, "
                  f"cohesion F_a {entry.get('cohesion', 0.0)}, "
                  f"cavitation pressure {entry['cavitation_pressure']}, permeability scale "
                  f"{entry['permeability_scale']} (mapped billet phi "
                  f"{_first(entry, 'billet'):.4f})", "", head, "|" + "---|" * 11]
        rows = [(v, m, entry["series"].get(f"{m}_v{v:.4g}", {})) for v in velocities(paste)
                for m in MODELS]
        rows += [(VELOCITIES[0], f"coupled, k x {k[1:]}", g) for k, g in entry["k_scan"].items()
                 if float(k[1:]) != entry["permeability_scale"]]
        for v, m, g in rows:
            if not g.get("runs"):
                lines.append(f"| {v:.4g} | {m} | 0 | | | | | | | | |")
                continue
            lines.append(
                f"| {v:.4g} | {m} | {g['runs']} | {_pm(g['first_minus_billet'])} | "
                f"{_pm(g['last_minus_billet'])} | {_pm(g['startup_minus_billet'])} | "
                f"{_pm(g['force_rise'], 2)} | {_pm(g['ram_pressure'], 2)} | "
                f"{_pm(g['migration_number'], 4)} | {_pm(g['cavitated_share'], 2)} | "
                f"{g['wall_time_s'][0] / 60:.1f} |")
        lines.append("")
        scan = {k: g for k, g in entry.get("phi_scan", {}).items() if g.get("runs")}
        if scan:
            lines += [f"**{paste}** paste, solids-content scan (coupled):", "",
                      "| phi_0 (mapped) | V [d/time] | runs | first - phi_0 | last - phi_0 | "
                      "billet end - phi_0 | F(x)/F(x_0) | ram pressure | Pi | wall [min] |",
                      "|" + "---|" * 10]
            for key, g in sorted(scan.items(), key=lambda kv: (kv[1]["billet"][0], kv[0])):
                v = float(key.split("_v")[1])
                lines.append(
                    f"| {g['billet'][0]:.4f} | {v:.4g} | {g['runs']} | "
                    f"{_pm(g['first_minus_billet'])} | {_pm(g['last_minus_billet'])} | "
                    f"{_pm(g['billet_change'])} | {_pm(g['force_rise'], 2)} | "
                    f"{_pm(g['ram_pressure'], 2)} | {_pm(g['migration_number'], 4)} | "
                    f"{g['wall_time_s'][0] / 60:.1f} |")
            lines.append("")
        cells = {k: g for k, g in entry.get("cells", {}).items() if g.get("runs")}
        if cells:
            lines += [f"**{paste}** paste, pressure-cell size (coupled; the 2 d rows are the "
                      "tables' above):", "",
                      "| cells [d] | V [d/time] | k scale | runs | first - phi_0 | "
                      "last - phi_0 | start-up - phi_0 | whole extrudate - phi_0 | "
                      "billet end - phi_0 | F(x)/F(x_0) | ram pressure | Pi | wall [min] |",
                      "|" + "---|" * 13]
            own_k = PASTES[paste]["coupling"]["permeability_scale"]
            for (v, k), c in _cell_runs(paste):
                coarse = (entry["series"].get(f"coupled_v{v:.4g}", {}) if k is None
                          else entry["k_scan"].get(f"k{k:g}", {}))
                for size, g in ((coarse_size, coarse),
                                (c, cells.get(_cell_key(v, k, c), {}))):
                    if not g.get("runs"):
                        continue
                    lines.append(f"| {size:g} | {v:.4g} | {own_k if k is None else k:g}"
                                 + _detail_cells(g))
            lines.append("")
        tension = {k: g for k, g in entry.get("tension", {}).items() if g.get("runs")}
        if tension:
            lines += [f"**{paste}** paste, cavitation pressure (coupled; the "
                      f"{entry['cavitation_pressure']:g} rows are the pressure-cell table's):",
                      "", "| cavitation | cells [d] | V [d/time] | runs | first - phi_0 | "
                      "last - phi_0 | start-up - phi_0 | whole extrudate - phi_0 | "
                      "billet end - phi_0 | F(x)/F(x_0) | ram pressure | Pi | "
                      "gas made / liquid out | wall [min] |", "|" + "---|" * 14]
            for t in _tension_runs(paste):
                v, c = t["velocity"], t["cell_size"]
                own = cells.get(_cell_key(v, None, c), {})
                for cav, g in ((entry["cavitation_pressure"], own),
                               (t["cavitation"], tension.get(_tension_key(**t), {}))):
                    if g.get("runs"):
                        lines.append(f"| {cav:g} | {c:g} | {v:.4g}"
                                     + _detail_cells(g, gas=True))
            lines.append("")
    return "\n".join(lines)


def _detail_cells(g: dict, gas: bool = False) -> str:
    """The measure cells of one row of the pressure-cell and cavitation tables,
    from the run count on."""
    cav = f"{_pm(g['cavitated_share'], 2)} | " if gas else ""
    return (f" | {g['runs']} | {_pm(g['first_minus_billet'])} | "
            f"{_pm(g['last_minus_billet'])} | {_pm(g['startup_minus_billet'])} | "
            f"{_pm(g['extrudate_minus_billet'])} | {_pm(g['billet_change'])} | "
            f"{_pm(g['force_rise'], 2)} | {_pm(g['ram_pressure'], 2)} | "
            f"{_pm(g['migration_number'], 4)} | {cav}{g['wall_time_s'][0] / 60:.1f} |")


def _first(entry, key):
    for g in entry["series"].values():
        if g.get("runs"):
            return g[key][0]
    return math.nan


def headline(result: dict) -> dict:
    """The numbers docs/phase-migration.md quotes."""
    line = {}
    for paste, entry in result["pastes"].items():
        for model in MODELS:
            tags = [("fast", VELOCITIES[0]), ("slow", VELOCITIES[-1])]
            if velocities(paste)[-1] not in VELOCITIES:
                tags.append(("slowest", velocities(paste)[-1]))
            for tag, v in tags:
                g = entry["series"].get(f"{model}_v{v:.4g}", {})
                if g.get("runs"):
                    line[f"{paste}_{model}_{tag}_first_minus_billet"] = g["first_minus_billet"]
                    line[f"{paste}_{model}_{tag}_force_rise"] = g["force_rise"]
                    line[f"{paste}_{model}_{tag}_ram_pressure"] = g["ram_pressure"]
        extra = {**entry.get("cells", {}), **entry.get("tension", {})}
        for key, g in extra.items():
            if g.get("runs"):
                line[f"{paste}_coupled_{key}_first_minus_billet"] = g["first_minus_billet"]
                line[f"{paste}_coupled_{key}_force_rise"] = g["force_rise"]
    return line


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="runs/migration_study")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--pastes", nargs="+", default=list(PASTES), choices=list(PASTES))
    ap.add_argument("--only", nargs="+", default=list(PARTS), choices=PARTS,
                    help="run only these parts (the extreme velocities, the permeability "
                         "scan, the middle velocity, the solids scan, the paste's slowest ram, "
                         "the finer pressure cells, the liquid holding more suction); the "
                         "rest is aggregated if it exists")
    ap.add_argument("--velocities", type=float, nargs="+", default=None,
                    help="run only these ram velocities [d/time] (to 0.1%%; e.g. more seeds "
                         "of one ram); the rest is aggregated if it exists")
    ap.add_argument("--plot-only", action="store_true", help="aggregate and plot what exists")
    ap.add_argument("--table", action="store_true",
                    help="also print the results as Markdown tables")
    args = ap.parse_args(argv)
    runs = plan(args.pastes, args.seeds, args.only)
    if args.velocities is not None:
        planned = sorted({r["velocity"] for r in runs})
        unknown = [v for v in args.velocities
                   if not any(math.isclose(p, v, rel_tol=1e-3) for p in planned)]
        if unknown:
            ap.error(f"--velocities: {unknown} [d/time] is not a ram velocity of the "
                     f"parts asked for ({', '.join(f'{p:.4g}' for p in planned)})")
        runs = [r for r in runs if any(math.isclose(r["velocity"], v, rel_tol=1e-3)
                                       for v in args.velocities)]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if not args.plot_only:
        run_all(runs, out, args.workers)
    result = aggregate(out, args.pastes, args.seeds)
    tmp = out / "migration_study.json.tmp"
    tmp.write_text(json.dumps(result, indent=1, default=float) + "\n")
    tmp.replace(out / "migration_study.json")
    for plot in (plot_extrudate, plot_force):
        print(plot(out, args.pastes, args.seeds))
    print(plot_maps(out, args.pastes, args.seeds[0]))
    print(plot_trends(out, result))
    solids = plot_solids(out, result)
    if solids is not None:
        print(solids)
    if args.table:
        print(markdown_tables(result))
    print(json.dumps({k: [round(x, 5) if math.isfinite(x) else None for x in v]
                      for k, v in headline(result).items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
