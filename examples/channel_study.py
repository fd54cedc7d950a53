"""Channel validation study (seed chapter 5): realisations x applied forces.

Runs ``seeds`` realisations of the channel at each applied ram force and
checks the seed's chapter-5 statements with numbers:

* the velocity profiles collapse when scaled by their centreline velocity
  (rms spread of u/u_c between the forces, over the rms of u/u_c);
* the sheared band width does not change with the pressure drop (its
  least-squares slope against Delta P over the run scatter);
* the volume fraction is lower near the walls than at the centre;
* the pressure drop against flow rate relation (the exponent of
  Q ~ Delta P^n: 1 in the viscous regime, seed fig. 5.2a).

Usage::

    python examples/channel_study.py --out runs/channel_study --workers 2  # 3 seeds x 3 forces
    python examples/channel_study.py --out /tmp/cs --quick               # one small run each

The study is long (each run of the default case is minutes on one core):
``tests/validation/test_channel_study.py`` runs it behind ``-m validation``. Finished
runs in ``--out`` are reused: an interrupted study resumes where it stopped.
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path

import numpy as np

#: the study's channel: frictionless paste, lubrication at h_min 0.05 d_ij (as the CI
#: test), the particle mass chosen for St <= 0.1 at a wall shear rate of 0.1 (the
#: largest force's, about): overdamped, ~700k steps of ~1900 spheres per run
BASE = {
    "scene": "channel",
    "channel": {"length": 40.0, "height": 16.0, "depth": 4.0, "wall_thickness": 3.0,
                "clearance": 2.0},
    "contact": {"friction": 0.0},
    "lubrication": {"h_min": 0.05, "h_max": 0.2},
    "run": {"duration": 300.0, "samples": 40, "compaction_steps": 8000,
            "rate_estimate": 0.1},
}
FORCES = (150.0, 300.0, 600.0)
SEEDS = (1, 2, 3)
#: a check of the script only: one short, small run per force
QUICK = {
    "channel": {"length": 20.0, "height": 12.0, "depth": 3.0, "wall_thickness": 2.0,
                "clearance": 1.5},
    "lubrication": {"h_min": 0.05, "h_max": 0.2},
    "run": {"duration": 40.0, "samples": 16, "compaction_steps": 3000,
            "rate_estimate": 0.00125},
}


def merged(base: dict, extra: dict) -> dict:
    """``base`` with the tables of ``extra`` merged in (a new dict)."""
    out = json.loads(json.dumps(base))
    for key, value in extra.items():
        if isinstance(value, dict):
            out.setdefault(key, {}).update(value)
        else:
            out[key] = value
    return out


def run_name(force: float, seed: int) -> str:
    """The directory of one run under the study's."""
    return f"F{force:g}_seed{seed}"


def run_study(out_dir, forces=FORCES, seeds=SEEDS, base=BASE, workers: int = 1) -> list[dict]:
    """Run every (force, seed) case not yet in ``out_dir`` and read them all back.

    Runs already in ``out_dir`` (a finished run directory of the same case)
    are reused, so an interrupted study resumes; the rest run on ``workers``
    local processes (:func:`pastex.study.run_missing`).

    Returns
    -------
    list of dict
        Per run: ``force``, ``seed``, ``summary``, the profile columns
        ``distance``, ``y``, ``velocity``, ``phi`` and ``wall_time_s`` [s] (the
        run's own, from its summary).
    """
    from pastex.study import run_missing

    out_dir = Path(out_dir)
    cases = {run_name(f, s): merged(base, {"seed": s, "drive": {"force": f}})
             for f in forces for s in seeds}
    failed = run_missing(cases, out_dir, workers, "channel study")
    if failed:
        raise RuntimeError("channel study: runs failed: "
                           + "; ".join(f"{k}: {v}" for k, v in failed.items()))
    records = []
    for force in forces:
        for seed in seeds:
            run_dir = out_dir / run_name(force, seed)
            summary = json.loads((run_dir / "summary.json").read_text())
            prof = np.genfromtxt(run_dir / "profiles.csv", delimiter=",", names=True)
            records.append({"force": force, "seed": seed, "summary": summary,
                            "distance": prof["distance_from_wall"], "y": prof["y"],
                            "velocity": prof["velocity_x"], "phi": prof["volume_fraction"],
                            "wall_time_s": float(summary["wall_time_s"])})
    return records


def analyse(records: list[dict]) -> dict:
    """The chapter-5 figures of a study (see the module docstring).

    Returns
    -------
    dict
        ``by_force`` (per force: pressure drop, flow rate, band width, phi at the
        wall and centre, each mean and standard error over the seeds, and the
        wall time), ``profile_collapse_rms`` [-], ``band_width_slope`` [d per
        unit Delta P] with its standard error and ``band_width_change`` (the
        fitted change over the Delta P range, in d, and over its error),
        ``phi_lower_at_walls`` (every run), ``flow_exponent`` n and
        ``flow_prefactor`` of the fit Q = prefactor Delta P^n, and
        ``unsteady_runs`` (each run its summary calls not steady, with why).
    """
    forces = sorted({r["force"] for r in records})

    def stats(values):
        v = np.asarray(values, float)
        v = v[np.isfinite(v)]
        if v.size == 0:
            return math.nan, math.nan
        return float(v.mean()), (float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1
                                 else math.nan)

    by_force, scaled = {}, {}
    for f in forces:
        rs = [r for r in records if r["force"] == f]
        s = [r["summary"] for r in rs]
        entry = {"pressure_drop": s[0]["pressure_drop"], "runs": len(rs)}
        for key in ("solid_flow_rate", "band_width", "wall_volume_fraction",
                    "centre_volume_fraction", "centreline_velocity", "force_balance",
                    "volume_fraction"):
            entry[key], entry[f"{key}_stderr"] = stats([x[key] for x in s])
        entry["wall_time_s"] = float(np.mean([r["wall_time_s"] for r in rs]))
        by_force[f] = entry
        inside = rs[0]["distance"] > 0
        scaled[f] = np.nanmean([r["velocity"][inside] / r["summary"]["centreline_velocity"]
                                for r in rs], axis=0)
    stack = np.array([scaled[f] for f in forces])
    collapse = float(np.sqrt(np.nanmean((stack - np.nanmean(stack, axis=0)) ** 2))
                     / np.sqrt(np.nanmean(stack ** 2)))
    # band width against Delta P, every run a point
    dp = np.array([r["summary"]["pressure_drop"] for r in records])
    bw = np.array([r["summary"]["band_width"] for r in records])
    ok = np.isfinite(bw)
    slope, slope_err, change, change_err = math.nan, math.nan, math.nan, math.nan
    if ok.sum() > 2 and np.ptp(dp[ok]) > 0:
        coef, cov = np.polyfit(dp[ok], bw[ok], 1, cov=True)
        slope, slope_err = float(coef[0]), float(math.sqrt(cov[0, 0]))
        change, change_err = slope * np.ptp(dp[ok]), slope_err * np.ptp(dp[ok])
    q = np.array([by_force[f]["solid_flow_rate"] for f in forces])
    p = np.array([by_force[f]["pressure_drop"] for f in forces])
    good = q > 0
    exponent, log_prefactor = math.nan, math.nan
    if good.sum() > 1:
        exponent, log_prefactor = map(float, np.polyfit(np.log(p[good]), np.log(q[good]), 1))
    return {"by_force": by_force, "profile_collapse_rms": collapse,
            "band_width_slope": slope, "band_width_slope_stderr": slope_err,
            "band_width_change": change, "band_width_change_stderr": change_err,
            "phi_lower_at_walls": bool(all(r["summary"]["wall_volume_fraction"]
                                           < r["summary"]["centre_volume_fraction"]
                                           for r in records)),
            "flow_exponent": exponent, "flow_prefactor": math.exp(log_prefactor),
            "unsteady_runs": [f"F{r['force']:g} seed {r['seed']}: {r['summary']['steady_detail']}"
                              for r in records if not r["summary"]["steady"]]}


def report(result: dict) -> str:
    """A plain-text table of :func:`analyse`'s result."""
    lines = ["F_app  dP      Q            band width [d]   phi wall   phi centre  balance  "
             "wall time [s]"]
    for f, e in result["by_force"].items():
        lines.append(f"{f:<6g} {e['pressure_drop']:<7.3g} {e['solid_flow_rate']:<12.4g} "
                     f"{e['band_width']:.2f} +- {e['band_width_stderr']:.2f}      "
                     f"{e['wall_volume_fraction']:.3f}      {e['centre_volume_fraction']:.3f}"
                     f"       {e['force_balance']:.3f}    {e['wall_time_s']:.0f}")
    lines += [f"profile collapse (rms spread of u/u_c over rms u/u_c): "
              f"{result['profile_collapse_rms']:.3f}",
              f"band width change over the dP range: {result['band_width_change']:.2f} +- "
              f"{result['band_width_change_stderr']:.2f} d",
              f"phi lower at the walls in every run: {result['phi_lower_at_walls']}",
              f"Q ~ dP^n, n = {result['flow_exponent']:.3f}",
              "unsteady runs: " + ("; ".join(result["unsteady_runs"]) or "none")]
    return "\n".join(lines)


def plot_study(records: list[dict], result: dict, path) -> Path:
    """The study in four panels (seed figs. 5.2-5.4): u_x/u_c and phi across the
    channel (mean over the seeds per force, +- one standard error shaded), Q
    against Delta P (log-log, with the fitted exponent and the slope-1 line) and
    the band width against Delta P (every run)."""
    from pastex.plots import _save, _subplots

    forces = sorted({r["force"] for r in records})
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    fig, axes = _subplots(2, 2, figsize=(10.5, 8.0))
    (ax_u, ax_phi), (ax_q, ax_b) = axes
    for f, c in zip(forces, colors * 3):
        rs = [r for r in records if r["force"] == f]
        y = rs[0]["y"]
        dp = result["by_force"][f]["pressure_drop"]
        for ax, curves in ((ax_u, [r["velocity"] / r["summary"]["centreline_velocity"]
                                   for r in rs]),
                           (ax_phi, [r["phi"] for r in rs])):
            a = np.array(curves)
            with warnings.catch_warnings():       # bins inside the walls hold no paste
                warnings.simplefilter("ignore", RuntimeWarning)
                mean = np.nanmean(a, axis=0)
                se = (np.nanstd(a, axis=0, ddof=1) / np.sqrt(len(a)) if len(a) > 1
                      else np.zeros_like(mean))
            ax.plot(y, mean, color=c, marker=".", ms=3,
                    label=f"F_app {f:g} (Delta P {dp:.3g}), {len(rs)} runs")
            ax.fill_between(y, mean - se, mean + se, color=c, alpha=0.25, lw=0)
        ax_b.plot([r["summary"]["pressure_drop"] for r in rs],
                  [r["summary"]["band_width"] for r in rs], "o", color=c, alpha=0.8,
                  label=f"F_app {f:g}, one point a run")
    half = records[0]["summary"]["width"] / 2.0
    for ax in (ax_u, ax_phi):
        for yw in (-half, half):
            ax.axvline(yw, color="0.4", ls="--", lw=0.8)
        ax.set_xlabel("y [d] (wall faces dashed)")
    ax_u.set_ylabel("u_x / u_c [-]")
    ax_u.set_ylim(-0.05, 1.15)
    ax_u.set_title(f"velocity, scaled: collapse {result['profile_collapse_rms']:.3f}")
    ax_u.legend(fontsize=7, loc="lower center")
    ax_phi.set_ylabel("volume fraction [-]")
    ax_phi.set_ylim(0.4, 0.75)
    ax_phi.set_title("volume fraction (lower at the walls: "
                     f"{'every run' if result['phi_lower_at_walls'] else 'not every run'})")
    bf = result["by_force"]
    p = np.array([bf[f]["pressure_drop"] for f in forces])
    q = np.array([bf[f]["solid_flow_rate"] for f in forces])
    qe = np.array([bf[f]["solid_flow_rate_stderr"] for f in forces])
    ax_q.errorbar(p, q, yerr=3.0 * np.nan_to_num(qe), fmt="o", color="k", capsize=3,
                  label="mean +- 3 SE")
    if np.all(q > 0):
        pp = np.geomspace(p.min() / 1.2, p.max() * 1.2, 20)
        ax_q.plot(pp, q[0] * (pp / p[0]), ":", color="0.5", label="Q ~ Delta P")
        n = result["flow_exponent"]
        ax_q.plot(pp, result["flow_prefactor"] * pp ** n, "-", color="tab:red",
                  label=f"fit: n = {n:.3f}")
        ax_q.set_xscale("log")
        ax_q.set_yscale("log")
        from matplotlib.ticker import NullFormatter, ScalarFormatter
        for axis in (ax_q.xaxis, ax_q.yaxis):
            axis.set_major_formatter(ScalarFormatter())
            axis.set_minor_formatter(NullFormatter())
        ax_q.set_xticks(p)
        ax_q.set_yticks(q)
    ax_q.set_xlabel("Delta P = F_app / (W D) [kn/d]")
    ax_q.set_ylabel("solid flow rate Q [d^3/time]")
    ax_q.set_title("pressure drop against flow rate (seed fig. 5.2a)")
    ax_q.legend(fontsize=8)
    ax_b.set_xlabel("Delta P [kn/d]")
    ax_b.set_ylabel("sheared band width [d]")
    ax_b.legend(fontsize=7)
    ax_b.set_title(f"band width: change over the range {result['band_width_change']:.2f} "
                   f"+- {result['band_width_change_stderr']:.2f} d")
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    return _save(fig, path)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="directory for the runs")
    parser.add_argument("--quick", action="store_true",
                        help="one small, short run per force (checks the script only)")
    parser.add_argument("--workers", type=int, default=1,
                        help="local worker processes, one run each (default 1)")
    args = parser.parse_args(argv)
    base = merged(BASE, QUICK) if args.quick else BASE
    seeds = SEEDS[:1] if args.quick else SEEDS
    forces = FORCES[:2] if args.quick else FORCES
    records = run_study(args.out, forces, seeds, base, workers=args.workers)
    result = analyse(records)
    print(report(result))
    print(f"figure: {plot_study(records, result, Path(args.out) / 'channel_study.png')}")
    Path(args.out, "study.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
