"""Benbow-Bridgwater parameters of the coupled model against the uncoupled baseline.

Reads the two CSVs of ``pastex sweep examples/bb_migration.toml`` (the same
dies and ram velocities run with the pore fluid uncoupled and coupled), fits
each with ``pastex.bb.fit`` (4 and 6 parameters), and writes

* ``bb_migration.png``: P against die-land velocity for each die, both models
  with their 4-parameter fits, and beside it the extrudate's volume fraction
  against velocity (the drainage the fits do not know about);
* ``bb_migration.json``: both fits' parameters, errors and scatter, and the
  per-point extrudate composition and migration number;
* a Markdown table on stdout (the one in docs/phase-migration.md).

    python examples/bb_migration_compare.py runs/bb_migration

Pressures and velocities are in the case's reduced units (d, d/time, stress).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np

from pastex import bb
from pastex.errors import InputError

MODELS = ("uncoupled", "coupled")
PARAMS = ("sigma0", "alpha", "m", "tau0", "beta", "n")


def read_rows(path: Path) -> list[dict]:
    """The data rows of a sweep CSV (``#`` comment lines skipped)."""
    with path.open() as f:
        lines = [ln for ln in f if ln.strip() and not ln.startswith("#")]
    return list(csv.DictReader(lines))


def fit_both(sweep_dir: Path, bootstrap: int = 400) -> dict:
    """Fit each model's CSV with 4 and 6 parameters; the rows alongside."""
    out = {}
    for name in MODELS:
        path = sweep_dir / f"bb_data_{name}.csv"
        if not path.is_file():
            raise SystemExit(f"{path} not found: run pastex sweep examples/bb_migration.toml "
                             f"--out {sweep_dir} first")
        data = bb.read_csv(path, geometry="planar")
        fits = {}
        for model in (4, 6):
            try:
                fits[model] = bb.fit(data, model=model, bootstrap=bootstrap, seed=0)
            except InputError as exc:  # a design too small for 6 parameters
                print(f"{name}: {model}-parameter fit not possible: {exc}")
        out[name] = {"data": data, "fits": fits, "rows": read_rows(path)}
    return out


def summary(results: dict) -> dict:
    """JSON-ready parameters and per-point measures."""
    doc = {}
    for name, r in results.items():
        entry = {"points": [
            {k: row[k] for k in ("point", "die_width [-]", "barrel_width [-]", "die_length [-]",
                                 "ram_velocity [-]", "pressure [-]",
                                 "migration_number [-]", "billet_volume_fraction [-]",
                                 "extrudate_volume_fraction_outlet [-]", "steady")}
            for row in r["rows"]]}
        for model, f in r["fits"].items():
            d = f.to_dict()
            entry[f"fit{model}"] = {
                "parameters": {p: {"value": d["parameters"][p]["value"],
                                   "se": d["parameters"][p]["se"]} for p in PARAMS},
                "relative_noise": d["relative_noise"], "r_squared_log": d["r_squared_log"],
                "warnings": d["warnings"]}
        doc[name] = entry
    return doc


def table(doc: dict) -> str:
    """Markdown: each parameter of each model's fits, value +- standard error."""
    cols = [(n, m) for n in MODELS for m in (4, 6) if f"fit{m}" in doc[n]]
    head = "| parameter | " + " | ".join(f"{n}, {m}-par" for n, m in cols) + " |"
    lines = [head, "|---" * (len(cols) + 1) + "|"]
    for p in PARAMS:
        cells = []
        for n, m in cols:
            q = doc[n][f"fit{m}"]["parameters"][p]
            value, se = q["value"], q["se"]
            if se is None:                  # the fit could not estimate it (bb fit says why)
                cells.append(f"{value:.3g} (no SE)")
                continue
            if se > 0 and abs(value) < 1e-6 * se:
                value = 0.0                 # at its bound (the fit keeps it >= 0)
            cells.append(f"{value:.3g}" if se == 0 else f"{value:.3g} +- {se:.2g}")
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    lines.append("| scatter (rms ln P) | " + " | ".join(
        f"{doc[n][f'fit{m}']['relative_noise']:.3f}" for n, m in cols) + " |")
    return "\n".join(lines)


def point_table(doc: dict) -> str:
    """Markdown: each point's pressure and extrudate composition, both models."""
    def key(row):
        return float(row["die_length [-]"]), float(row["ram_velocity [-]"])

    by = {n: {key(row): row for row in doc[n]["points"]} for n in MODELS}
    keys = sorted(set(by["coupled"]) | set(by["uncoupled"]))
    lines = ["| L [d] | V_ram [d/time] | P uncoupled | P coupled | Pi | "
             "phi_out - phi_0 uncoupled | phi_out - phi_0 coupled |",
             "|---|---|---|---|---|---|---|"]

    def g(n, k, col):
        row = by[n].get(k)
        return math.nan if row is None else float(row[col])

    for k in keys:
        length, vel = k
        dphi = {n: g(n, k, "extrudate_volume_fraction_outlet [-]")
                - g(n, k, "billet_volume_fraction [-]") for n in MODELS}
        lines.append(f"| {length:g} | {vel:g} | {g('uncoupled', k, 'pressure [-]'):.3g} | "
                     f"{g('coupled', k, 'pressure [-]'):.3g} | "
                     f"{g('coupled', k, 'migration_number [-]'):.3g} | "
                     f"{dphi['uncoupled']:+.3f} | {dphi['coupled']:+.3f} |")
    return "\n".join(lines)


def plot(results: dict, doc: dict, path: Path) -> Path:
    """P(V) per die for both models with their 4-parameter fits; phi_out - phi_0 beside."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pastex.bb import model as bbm

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.6))
    ref = results["coupled"]["data"]
    lengths = np.unique(ref.die_length)
    colours = plt.cm.viridis(np.linspace(0, 0.85, lengths.size))
    style = {"uncoupled": dict(marker="o", mfc="none", ls="--"),
             "coupled": dict(marker="s", ls="-")}
    for name in MODELS:
        data = results[name]["data"]
        f4 = results[name]["fits"].get(4)
        v_all = np.geomspace(data.velocity.min() / 1.3, data.velocity.max() * 1.3, 80)
        for length, colour in zip(lengths, colours):
            rows = np.flatnonzero(np.isclose(data.die_length, length))
            if rows.size == 0:
                continue
            order = rows[np.argsort(data.velocity[rows])]
            ax.loglog(data.velocity[order], data.pressure[order], style[name]["marker"],
                      mfc=style[name].get("mfc", colour), color=colour, ls="none",
                      label=f"{name}, L = {length:g} d")
            if f4 is not None:
                i = rows[0]
                p = bbm.pressure(f4.params, v_all, np.full(v_all.size, data.entry[i]),
                                 np.full(v_all.size, data.land[i]))
                ax.loglog(v_all, p, style[name]["ls"], color=colour, lw=1)
        pts = doc[name]["points"]
        for length, colour in zip(lengths, colours):
            mine = [q for q in pts if math.isclose(float(q["die_length [-]"]), length)]
            mine.sort(key=lambda q: float(q["ram_velocity [-]"]))
            v = [float(q["ram_velocity [-]"]) * float(q["barrel_width [-]"])
                 / float(q["die_width [-]"]) for q in mine]     # die-land velocity
            dphi = [float(q["extrudate_volume_fraction_outlet [-]"])
                    - float(q["billet_volume_fraction [-]"]) for q in mine]
            bx.semilogx(v, dphi, marker=style[name]["marker"], ls=style[name]["ls"],
                        mfc=style[name].get("mfc", colour), color=colour,
                        label=f"{name}, L = {length:g} d")
    # plain numbers at the data's velocities (log axes' own labels overlap here)
    from matplotlib.ticker import FixedLocator, FormatStrFormatter, NullFormatter

    velocities = np.unique(np.round(ref.velocity, 6))
    for axis in (ax.xaxis, bx.xaxis, ax.yaxis):
        axis.set_minor_formatter(NullFormatter())
        axis.set_major_formatter(FormatStrFormatter("%g"))
    for axis in (ax.xaxis, bx.xaxis):
        axis.set_major_locator(FixedLocator(velocities))
    ax.yaxis.set_major_locator(FixedLocator([0.5, 1, 2, 3, 4, 6, 8, 10, 15, 20, 30, 40, 60]))
    ax.set_xlabel("die-land velocity V [d/time]")
    ax.set_ylabel("die-entry pressure P [stress]")
    ax.set_title("Benbow-Bridgwater data and 4-parameter fits\n"
                 "(filled/solid: coupled; open/dashed: uncoupled)", fontsize=9)
    ax.legend(fontsize=6, ncol=2)
    bx.axhline(0.0, color="0.5", lw=0.8)
    bx.axhspan(-0.01, 0.01, color="0.9", zorder=0)
    bx.set_xlabel("die-land velocity V [d/time]")
    bx.set_ylabel("extrudate phi_out - billet phi_0 [-]")
    bx.set_title("extrudate composition over the run (grey: within 0.01)", fontsize=9)
    bx.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep_dir", type=Path, help="the sweep's --out directory")
    parser.add_argument("--bootstrap", type=int, default=400, help="bootstrap resamples")
    args = parser.parse_args(argv)
    results = fit_both(args.sweep_dir, args.bootstrap)
    doc = summary(results)
    (args.sweep_dir / "bb_migration.json").write_text(json.dumps(doc, indent=2) + "\n")
    png = plot(results, doc, args.sweep_dir / "bb_migration.png")
    print(table(doc))
    print()
    print(point_table(doc))
    print(f"\nwrote {png} and {args.sweep_dir / 'bb_migration.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
