"""PNG plots of a Benbow-Bridgwater fit: Bagley lines, P(V) per die, residuals.

Every curve comes from :func:`pastex.bb.model.pressure` with the fitted parameters;
the plots draw, they do not recompute the physics.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pastex.bb import model as bbm
from pastex.bb.data import bagley_land_coefficient
from pastex.bb.fit import BBFitResult, _bagley_label, _levels


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _dies(data):
    """Index of the distinct die (size, length, entry factor) of each row."""
    key = np.stack([data.entry, data.land], axis=1)
    _, ids = np.unique(np.round(np.log(np.abs(key) + 1e-300), 9), axis=0, return_inverse=True)
    return ids.ravel()


def bagley_plot(result: BBFitResult, path) -> Path:
    """P vs L/D at each velocity level: points, one-stage model (solid), stage-1 line (dashed)."""
    plt = _pyplot()
    data = result.data
    ps, vs = data.scales["pressure"], data.scales["velocity"]
    x = data.bagley_x
    levels = _levels(data.velocity)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    colours = plt.cm.viridis(np.linspace(0, 0.9, levels.max() + 1))
    for level, colour in enumerate(colours):
        rows = np.flatnonzero(levels == level)
        v = float(np.mean(data.velocity[rows]))
        ax.plot(x[rows], data.pressure[rows] / ps, "o", color=colour,
                label=f"V = {v / vs:.3g} {data.units['velocity']}")
        xs = np.linspace(0.0, 1.05 * x[rows].max(), 50)
        for line in result.bagley_lines:
            if abs(line["velocity"] * vs - v) > 1e-6 * v:
                continue
            p = bbm.pressure(result.params, np.full(xs.size, v),
                             np.full(xs.size, line["entry_factor"]),
                             xs * bagley_land_coefficient(data.geometry))
            ax.plot(xs, p / ps, "-", color=colour, lw=1)
            if line["slope"] is not None:
                ax.plot(xs, line["intercept"] + line["slope"] * xs, "--", color=colour, lw=0.8)
    ax.set_xlabel(_bagley_label(data.geometry))
    ax.set_ylabel(f"P [{data.units['pressure']}]")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.set_title("Bagley plot: one-stage fit (solid), per-velocity lines (dashed)", fontsize=9)
    ax.legend(fontsize=7)
    return _save(plt, fig, path)


def _save(plt, fig, path) -> Path:
    """Lay out, write the PNG and release the figure."""
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def pressure_velocity_plot(result: BBFitResult, path) -> Path:
    """P vs V for each die on log axes with the fitted surface."""
    plt = _pyplot()
    data = result.data
    ps, vs, ls = (data.scales[k] for k in ("pressure", "velocity", "length"))
    dies = _dies(data)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    colours = plt.cm.plasma(np.linspace(0, 0.85, dies.max() + 1))
    v_all = np.geomspace(data.velocity.min() / 1.2, data.velocity.max() * 1.2, 100)
    for die, colour in enumerate(colours):
        rows = np.flatnonzero(dies == die)
        i = rows[0]
        if data.geometry == "general":
            label = f"L S/A = {data.land[i]:.3g}, ln(A0/A) = {data.entry[i]:.3g}"
        else:
            size = "D" if data.geometry == "axisymmetric" else "W"
            label = (f"{size} = {data.die_size[i] / ls:.3g}, "
                     f"L = {data.die_length[i] / ls:.3g} {data.units['length']}")
        ax.loglog(data.velocity[rows] / vs, data.pressure[rows] / ps, "o", color=colour,
                  label=label)
        p = bbm.pressure(result.params, v_all, np.full(v_all.size, data.entry[i]),
                         np.full(v_all.size, data.land[i]))
        ax.loglog(v_all / vs, p / ps, "-", color=colour, lw=1)
    ax.set_xlabel(f"die-land velocity V [{data.units['velocity']}]")
    ax.set_ylabel(f"P [{data.units['pressure']}]")
    ax.set_title(f"{result.model}-parameter fit, {data.geometry}", fontsize=9)
    ax.legend(fontsize=7)
    return _save(plt, fig, path)


def residual_plot(result: BBFitResult, path) -> Path:
    """ln-pressure residuals against velocity and against the fitted pressure."""
    plt = _pyplot()
    data = result.data
    ps, vs = data.scales["pressure"], data.scales["velocity"]
    dies = _dies(data)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8), sharey=True)
    for ax, xv, xl in ((a1, data.velocity / vs, f"V [{data.units['velocity']}]"),
                       (a2, result.predicted / ps, f"fitted P [{data.units['pressure']}]")):
        ax.scatter(xv, result.residuals, c=dies, cmap="plasma", s=18)
        ax.axhline(0.0, color="k", lw=0.8)
        for k in (-2, 2):
            ax.axhline(k * result.relative_noise, color="grey", ls=":", lw=0.8)
        ax.set_xscale("log")
        # minor labels of a short log axis collide
        ax.xaxis.set_minor_formatter(plt.NullFormatter())
        ax.set_xlabel(xl)
    a1.set_ylabel("ln P_fit - ln P  (dotted: +-2 s)")
    fig.suptitle(f"residuals, R^2 = {result.r_squared:.4f}, s = {result.relative_noise:.3g}",
                 fontsize=9)
    return _save(plt, fig, path)


def write_plots(result: BBFitResult, directory) -> list[Path]:
    """The three plots into `directory`; returns their paths."""
    directory = Path(directory)
    return [bagley_plot(result, directory / "bagley.png"),
            pressure_velocity_plot(result, directory / "pressure_velocity.png"),
            residual_plot(result, directory / "residuals.png")]
