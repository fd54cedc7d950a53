"""Frictional shear thickening on the rheometer: the flow curve of seed chapter 3.

Steady simple shear of the seed's bidisperse spheres (d and 1.4 d, 1:1 by
volume) with critical-load friction (mu_p = 1 above F_CL, 0 below; seed
eq. 3.12, docs/critical-load.md) at two volume fractions, over the seed's
rate ratio gdot/gdot_0 = gdot (3/2) pi eta_f d^2 / F_CL from 0.01 (the
frictionless branch) to 3 (the frictional one). The rate stays at
gdot = 0.1 and Stokes number 0.1 (the inertia-free limit of seed fig. 3.3);
F_CL sets the ratio. Each point is run with 3 seeds; bands are 3 standard
errors.

What it compares (docs/critical-load.md, "The flow curve"):

* eta_r and the contact share of the shear stress on both branches against
  the constitutive model of chapters 2-3 (:mod:`pastex.rheology`: eq. 2.8
  with phi_c = 0.64 frictionless and phi_m = 0.585 frictional, eqs. 3.5-3.6);
* the share of contacts pressed beyond F_CL against the model's
  f = exp(-P*/P) (eq. 3.4 as the seed reduces it), and the onset pressure
  P* it gives at each volume fraction (the seed: independent of phi);
* the steepest rise of the measured flow curve, d ln eta_r / d ln gdot
  between neighbouring ratios, against the seed's statement that thickening
  is continuous below phi ~ 0.53 and discontinuous between ~0.53 and ~0.58.

Charts (``--out`` directory): ``flow_curve.png`` (eta_r against gdot/gdot_0
with the model's curves; the frictional contact share against P d^2/F_CL
with exp(-P*/P)).

    python examples/flow_curve.py [--out runs/flow_curve] [--workers 2]
        [--phis 0.50 0.56] [--seeds 1 2 3] [--table] [--plot-only]

42 runs of 200 particles to a strain of 2, 2-4 min each on one core (a
400-particle box to a strain of 2.5 took 10 min with three runs sharing the
two cores); its last line is one JSON object with the headline numbers.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from pastex.migration import mean_band
from pastex.output import json_ready, write_json

#: volume fractions: continuous (0.50) and, by the seed's text, discontinuous (0.56)
PHIS = (0.50, 0.56)
#: gdot/gdot_0 at each phi: frictionless (seed section 3.3.2: 0.01) to
#: frictional (1); closer about the onset, which the denser paste reaches at a
#: lower rate (its pressure at one rate is higher)
RATIOS = {0.50: (0.01, 0.03, 0.06, 0.1, 0.2, 0.5, 1.5),
          0.56: (0.003, 0.01, 0.02, 0.04, 0.1, 0.3, 1.0)}
SEEDS = (1, 2, 3)
#: imposed shear rate [1/time] and fluid viscosity [force time/length^2]
RATE = 0.1
VISCOSITY = 1.0
#: small diameter d [length]: gdot_0 = F_CL / ((3/2) pi eta_f d^2)
DIAMETER = 1.0
#: friction of the contacts pressed beyond F_CL (the seed's 1)
FRICTION = 1.0
#: contact shares between these bounds give P* = -P ln f
SHARE_FIT = (0.05, 0.95)


def gdot_0(critical_load: float) -> float:
    """gdot_0 = F_CL / ((3/2) pi eta_f d^2) [1/time] (seed section 3.3.2)."""
    return critical_load / (1.5 * math.pi * VISCOSITY * DIAMETER ** 2)


def critical_load_for(ratio: float) -> float:
    """F_CL [force] that puts the imposed rate at ``ratio`` gdot_0."""
    return RATE / ratio * 1.5 * math.pi * VISCOSITY * DIAMETER ** 2


def case_data(phi: float, ratio: float, seed: int) -> dict:
    """The rheometer case of one point of the flow curve."""
    return {
        "scene": "rheometer",
        "title": f"flow curve: phi = {phi:g}, gdot/gdot_0 = {ratio:g}, seed {seed}",
        "seed": int(seed),
        "paste": {"diameters": [DIAMETER, 1.4 * DIAMETER], "basis": "volume",
                  "small_share": 0.5, "volume_fraction": float(phi), "count": 200},
        # kn 2e6: the step is lubrication-limited up to it (advise's
        # stiffness_free_up_to); F_CL/kn <= 2.4e-5 d (the seed: ~1e-5 at most)
        "contact": {"stiffness": 2.0e6, "friction": FRICTION,
                    "critical_load": critical_load_for(ratio)},
        # h_min 0.005 d_ij: the seed finds the rheology unchanged below it (section 3.3.1)
        "lubrication": {"viscosity": VISCOSITY, "model": "full", "h_min": 0.005,
                        "h_max": 0.05},
        "shear": {"rate": RATE, "protocol": "steady", "strain": 2.0, "samples_per_strain": 40},
        "run": {"average_from": 0.5},
        "time": {"stokes_max": 0.1},
    }


def run_name(phi: float, ratio: float, seed: int) -> str:
    return f"phi{phi:g}_r{ratio:g}_s{seed}"


def plan(phis, seeds) -> list[dict]:
    """Every run, the costly frictional end first."""
    return [dict(phi=p, ratio=r, seed=s) for s in seeds for p in sorted(phis, reverse=True)
            for r in sorted(RATIOS[p], reverse=True)]


def run_all(runs, out: Path, workers: int) -> None:
    """Run what is missing on ``workers`` processes, reporting each as it ends
    (:func:`pastex.study.run_missing`)."""
    from pastex.study import run_missing

    run_missing({run_name(**r): case_data(**r) for r in runs}, out, workers, "flow curve")


# ---------------------------------------------------------------------------
# the constitutive model


def model_plateaus(phi: float) -> dict:
    """eta_r of the model's frictionless (f = 0) and frictional (f = 1) branches
    (viscous, hard: independent of the pressure imposed)."""
    from pastex.rheology import thickening_curve

    branch = {}
    for name, onset in (("frictionless", 1e300), ("frictional", 0.0)):
        c = thickening_curve(1.0, phi, onset, VISCOSITY, diameter=DIAMETER, friction=FRICTION)
        branch[name] = float(c.relative_viscosity)
    return branch


def model_curve(phi: float, onset_over_fcl: float, n: int = 400):
    """The model's flow curve: (gdot/gdot_0, eta_r, f) along P, with P* = onset_over_fcl F_CL."""
    from pastex.rheology import thickening_curve

    p = np.logspace(-3, 4, n)       # P d^2 / F_CL, with F_CL = 1
    c = thickening_curve(p, phi, onset_over_fcl, VISCOSITY, diameter=DIAMETER,
                         friction=FRICTION)
    return c.shear_rate / gdot_0(1.0), c.relative_viscosity, c.frictional_fraction, p


# ---------------------------------------------------------------------------
# aggregation

KEYS = ("relative_viscosity", "contact_shear_fraction", "frictional_contact_share",
        "particle_pressure", "contacts_per_particle", "stress_ratio", "wall_time_s")


def _summary(out: Path, spec: dict) -> dict | None:
    f = out / run_name(**spec) / "summary.json"
    return json.loads(f.read_text()) if f.is_file() else None


def onset_estimates(summaries) -> list[float]:
    """P*/F_CL = -(P/F_CL) ln f of each run whose frictional share is inside SHARE_FIT."""
    est = []
    for s, fcl in summaries:
        f = s.get("frictional_contact_share", math.nan)
        if SHARE_FIT[0] < f < SHARE_FIT[1]:
            est.append(-s["particle_pressure"] / fcl * math.log(f))
    return est


def aggregate(out: Path, phis, seeds) -> dict:
    """Means and 3-standard-error bands over seeds, the model beside them."""
    result = {"rate": RATE, "ratios": {f"{p:g}": list(RATIOS[p]) for p in phis},
              "seeds": list(seeds), "phis": {}}
    pooled = []
    for phi in phis:
        points, runs = {}, []
        ratios = RATIOS[phi]
        for r in ratios:
            found = [s for s in (_summary(out, dict(phi=phi, ratio=r, seed=k)) for k in seeds)
                     if s is not None]
            g = {"runs": len(found), "steady": sum(bool(s["steady"]) for s in found)}
            for key in KEYS:
                g[key] = list(mean_band([s.get(key, math.nan) for s in found]))
            g["pressure_over_fcl"] = [g["particle_pressure"][0] / critical_load_for(r),
                                      g["particle_pressure"][1] / critical_load_for(r)]
            points[f"{r:g}"] = g
            runs += [(s, critical_load_for(r)) for s in found]
        est = onset_estimates(runs)
        pooled += est
        eta = [points[f"{r:g}"]["relative_viscosity"][0] for r in ratios]
        slopes = [math.log(b / a) / math.log(r2 / r1)
                  for (r1, a), (r2, b) in zip(zip(ratios, eta), zip(ratios[1:], eta[1:]))
                  if a > 0 and b > 0]
        result["phis"][f"{phi:g}"] = {
            "points": points, "model": model_plateaus(phi),
            "onset_over_fcl": list(mean_band(est)), "onset_estimates": len(est),
            "steepest_log_slope": max(slopes) if slopes else math.nan,
            "log_slopes": slopes,
        }
    result["onset_over_fcl_pooled"] = list(mean_band(pooled))
    return result


# ---------------------------------------------------------------------------
# output

def _pm(pair, digits=3) -> str:
    m, b = pair
    if not math.isfinite(m):
        return "-"
    return f"{m:.{digits}g} +- {b:.2g}"


def markdown_table(result: dict) -> str:
    lines = []
    for phi, entry in result["phis"].items():
        m = entry["model"]
        lines += [f"**phi = {phi}** (model: eta_r {m['frictionless']:.3g} frictionless, "
                  f"{m['frictional']:.3g} frictional; P*/F_CL from the contact shares "
                  f"{_pm(entry['onset_over_fcl'])}, {entry['onset_estimates']} runs; steepest "
                  f"d ln eta_r / d ln gdot {entry['steepest_log_slope']:.2f})", "",
                  "| gdot/gdot_0 | F_CL | runs (steady) | eta_r | contact share of stress | "
                  "frictional contacts | contacts per particle | P d^2/F_CL | wall [min] |",
                  "|" + "---|" * 9]
        for r, g in entry["points"].items():
            lines.append(
                f"| {r} | {critical_load_for(float(r)):.3g} | {g['runs']} ({g['steady']}) | "
                f"{_pm(g['relative_viscosity'])} | {_pm(g['contact_shear_fraction'], 2)} | "
                f"{_pm(g['frictional_contact_share'], 2)} | "
                f"{_pm(g['contacts_per_particle'], 3)} | {_pm(g['pressure_over_fcl'], 3)} | "
                f"{g['wall_time_s'][0] / 60:.1f} |")
        lines.append("")
    return "\n".join(lines)


def plot(out: Path, result: dict) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p_star = result["onset_over_fcl_pooled"][0]
    seeds = ", ".join(str(k) for k in result["seeds"])
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.4))
    colors = plt.get_cmap("viridis")(np.linspace(0.1, 0.8, len(result["phis"])))
    for color, (phi, entry) in zip(colors, result["phis"].items()):
        r = np.array([float(k) for k in entry["points"]])
        eta = np.array([g["relative_viscosity"] for g in entry["points"].values()])
        ok = np.isfinite(eta[:, 0])
        ax.errorbar(r[ok], eta[ok, 0], yerr=eta[ok, 1], fmt="o", color=color, capsize=3,
                    label=f"phi = {phi} (seeds {seeds}; 3 SE)")
        if math.isfinite(p_star):
            x, y, _, _ = model_curve(float(phi), p_star)
            ax.plot(x, y, "-", color=color, lw=1,
                    label=f"model at phi = {phi}, P* = {p_star:.2g} F_CL/d^2")
        for name, ls in (("frictionless", ":"), ("frictional", "--")):
            ax.axhline(entry["model"][name], color=color, ls=ls, lw=0.8)
        pf = np.array([g["pressure_over_fcl"][0] for g in entry["points"].values()])
        share = np.array([g["frictional_contact_share"] for g in entry["points"].values()])
        bx.errorbar(pf, share[:, 0], yerr=share[:, 1], fmt="o", color=color, capsize=3,
                    label=f"phi = {phi}")
    if math.isfinite(p_star):
        pp = np.logspace(-2, 3, 300)
        bx.plot(pp, np.exp(-p_star / pp), "k-", lw=1, label=f"exp(-P*/P), P* = {p_star:.2g}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("gdot / gdot_0  (gdot_0 = F_CL / (1.5 pi eta_f d^2))")
    ax.set_ylabel("eta_r")
    ax.set_title("flow curve; dotted/dashed: model's frictionless/frictional branch",
                 fontsize=9)
    ax.legend(fontsize=7)
    bx.set_xscale("log")
    bx.set_xlabel("P d^2 / F_CL")
    bx.set_ylabel("share of contacts pressed beyond F_CL")
    bx.set_title("frictional contacts against pressure", fontsize=9)
    bx.legend(fontsize=7)
    fig.tight_layout()
    path = out / "flow_curve.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def headline(result: dict) -> dict:
    line = {"onset_over_fcl": result["onset_over_fcl_pooled"]}
    for phi, entry in result["phis"].items():
        pts = entry["points"]
        ratios = RATIOS[float(phi)]
        line[f"phi{phi}_eta_frictionless"] = pts[f"{ratios[0]:g}"]["relative_viscosity"]
        line[f"phi{phi}_eta_frictional"] = pts[f"{ratios[-1]:g}"]["relative_viscosity"]
        line[f"phi{phi}_model"] = entry["model"]
        line[f"phi{phi}_steepest_log_slope"] = entry["steepest_log_slope"]
        line[f"phi{phi}_onset_over_fcl"] = entry["onset_over_fcl"]
    return line


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("runs/flow_curve"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--phis", type=float, nargs="+", default=list(PHIS), choices=list(RATIOS))
    ap.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    ap.add_argument("--plot-only", action="store_true", help="aggregate and plot what is there")
    ap.add_argument("--table", action="store_true", help="print the markdown tables")
    args = ap.parse_args(argv)
    if not args.plot_only:
        run_all(plan(args.phis, args.seeds), args.out, args.workers)
    result = aggregate(args.out, args.phis, args.seeds)
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "flow_curve.json", result)
    print(f"chart: {plot(args.out, result)}", flush=True)
    if args.table:
        print(markdown_table(result))
    print(json.dumps(json_ready(headline(result)), allow_nan=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
