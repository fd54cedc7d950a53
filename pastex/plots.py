"""PNG plots of a run directory (``pastex plot DIR``).

One entry point, :func:`plot_run`, reads ``DIR/summary.json``, picks the
scene's plots and returns the files it wrote:

rheometer
    ``stress.png``: shear-stress parts (contact, hydrodynamic, total) and the
    particle-pressure parts against strain; ``reversal.png`` (reversal
    protocol): |hydrodynamic| and |contact| shear stress after reversal over
    their steady values, log-log (seed fig. 4.1 inset).
channel
    ``profiles.png`` (u_x over the centreline value, phi, P, sigma_xy across
    the channel, sheared bands shaded; seed figs. 5.3, 5.4) and
    ``timeseries.png`` (ram velocity; wall force and ram force against F_app).
extrusion
    ``velocity.png`` (speed with streamlines, seed fig. 6.2), ``stress.png``
    (mean normal stress P and axial stress -sigma_xx, seed fig. 6.9a),
    ``volume_fraction.png``, ``profiles.png`` (centreline profiles, seed
    fig. 6.11), ``timeseries.png`` and, for the ram drive, ``ram.png``.

The maps draw the mesh cells themselves (one polygon per cell, grey where no
particle was seen); their colour scale leaves out the force drive's insertion
box; streamlines come from the cell velocities interpolated linearly to a
regular grid inside the die outline. The time series shade the averaging
window, the profiles the windows the pressure drops are taken over. The plots
only draw what the run wrote: pressure drops, their windows, barrel and die
velocities and steady averages come from ``summary.json``, never recomputed
here. Each extrusion plot function has a ``*_figure`` twin
(:func:`profile_figure`, :func:`timeseries_figure`, :func:`velocity_figure`,
...) that returns the matplotlib Figure without writing it.

Quantities are in the simulation units: length d (small particle diameter),
time tau (LAMMPS ``units lj``, fixed by d, eta_f, kn and the density the case
chose), stress kn/d, force kn d.
"""

from __future__ import annotations

import csv
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pastex.errors import InputError

__all__ = ["plot_run", "plot_rheometer", "plot_extrusion", "plot_channel", "CellFields",
           "read_cell_fields", "read_columns", "PlotSkipped"]

#: footer of every figure
UNITS_NOTE = ("simulation units: length d, time \u03c4, stress kn/d, force kn\u00b7d "
              "(d, \u03b7_f, kn based)")

_RHEOMETER_COLUMNS = ("phase", "strain", "phase_strain", "time", "contact_shear_stress",
                      "hydrodynamic_shear_stress", "shear_stress", "contact_pressure",
                      "hydrodynamic_pressure", "pressure")
_CELL_TYPES = ("quad", "triangle")
#: colour of the map cells where no particle was seen
EMPTY_GREY = "0.82"
_DPI = 130


class PlotSkipped(UserWarning):
    """A plot was left out because an optional input is missing."""


# ---------------------------------------------------------------------------
# reading

def _subplots(nrows=1, ncols=1, **kwargs):
    """A figure and its axes without pyplot: no global backend switch, no
    display needed, nothing to close (the Agg canvas draws the PNG)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=kwargs.pop("figsize", None))
    gridspec_kw = kwargs.pop("gridspec_kw", None)
    return fig, fig.subplots(nrows, ncols, gridspec_kw=gridspec_kw, **kwargs)


def read_summary(run_dir) -> dict:
    """``summary.json`` of a run directory.

    Raises
    ------
    InputError
        If the directory or its summary.json is missing or not a JSON object.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError(f"run directory {str(run_dir)!r} does not exist")
    path = run_dir / "summary.json"
    if not path.is_file():
        raise InputError(f"{path} not found: is {str(run_dir)!r} a pastex run directory?")
    try:
        summary = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path} is not valid JSON: {exc}") from None
    if not isinstance(summary, dict):
        raise InputError(f"{path} must hold a JSON object")
    return summary


def read_columns(path, required=()) -> dict[str, np.ndarray]:
    """Columns of a CSV file: floats where every entry parses, else strings.

    Parameters
    ----------
    path : path
        CSV file with a header line.
    required : sequence of str
        Columns that must be present.

    Returns
    -------
    dict
        Column name -> 1D array (float, or str for e.g. ``phase``).

    Raises
    ------
    InputError
        If the file is missing, has no rows, or lacks a required column.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path} not found")
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
        names = reader.fieldnames or []
    missing = [c for c in required if c not in names]
    if missing:
        raise InputError(f"{path} has no column {', '.join(map(repr, missing))} "
                         f"(columns: {', '.join(names) or 'none'})")
    if not rows:
        raise InputError(f"{path} has no data rows")
    out = {}
    for name in names:
        raw = [r[name] if r[name] is not None else "" for r in rows]
        try:
            out[name] = np.array([float(v) if v.strip() else math.nan for v in raw])
        except ValueError:
            out[name] = np.array(raw)
    for name in required:
        if name != "phase" and out[name].dtype.kind != "f":
            raise InputError(f"{path}: column {name!r} is not numeric")
    return out


@dataclass(frozen=True)
class CellFields:
    """Cell data of a 2D fluid mesh, ready to draw.

    Attributes
    ----------
    points : (n_points, 2) ndarray
        Node coordinates x, y [d].
    cells : list of (n, k) int ndarray
        Vertex ids of each 2D cell block (quads, triangles), counter-clockwise.
    data : dict
        Name -> per-cell array (cells of all blocks in order; vectors (n, 3)).
    time : float
        Time of the frame [tau] if the file says, else NaN.
    """

    points: np.ndarray
    cells: list
    data: dict
    time: float = math.nan

    @property
    def n_cells(self) -> int:
        return sum(len(c) for c in self.cells)

    def polygons(self) -> np.ndarray:
        """Vertex coordinates of every cell, (n, k, 2) [d].

        With mixed blocks, cells with fewer vertices repeat their last one
        (a triangle becomes a degenerate quad, drawn the same).
        """
        k = max(block.shape[1] for block in self.cells)
        padded = [np.concatenate([b, np.repeat(b[:, -1:], k - b.shape[1], axis=1)], axis=1)
                  for b in self.cells]
        return self.points[np.concatenate(padded)]

    def triangles(self) -> np.ndarray:
        """Triangles splitting every cell (quad -> 2, fan from vertex 0), (m, 3) ints."""
        tris = [block[:, [0, i, i + 1]] for block in self.cells
                for i in range(1, block.shape[1] - 1)]
        return np.concatenate(tris)

    def triangle_cell(self) -> np.ndarray:
        """Index of the cell each row of :meth:`triangles` belongs to."""
        out, start = [], 0
        for block in self.cells:
            ids = np.arange(start, start + len(block))
            out.extend([ids] * (block.shape[1] - 2))
            start += len(block)
        return np.concatenate(out)

    def outline(self) -> np.ndarray:
        """Boundary segments of the domain, (m, 2, 2) [d]."""
        edges = np.concatenate([np.stack([b, np.roll(b, -1, axis=1)], axis=2).reshape(-1, 2)
                                for b in self.cells])
        key = np.sort(edges, axis=1)
        _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        return self.points[edges[counts[inverse.ravel()] == 1]]

    def centres(self) -> np.ndarray:
        """Centre (vertex mean) of every cell, (n_cells, 2) [d]."""
        return np.concatenate([self.points[b].mean(axis=1) for b in self.cells])

    def empty_cells(self) -> np.ndarray:
        """Cells where no particle was seen, (n_cells,) bool.

        The run writes NaN for the velocity and stresses of such a cell but a
        volume fraction of 0, so both are read: a volume fraction that is 0 or
        NaN, or a velocity that is not finite.
        """
        empty = np.zeros(self.n_cells, bool)
        phi = self.scalar("volume_fraction")
        if phi is not None:
            empty |= ~(phi > 0)
        if "velocity" in self.data:
            vel = np.asarray(self.data["velocity"], float).reshape(self.n_cells, -1)
            empty |= ~np.all(np.isfinite(vel), axis=1)
        return empty

    def bounds(self):
        """(xmin, xmax, ymin, ymax) of the used nodes [d]."""
        used = self.points[np.unique(np.concatenate([b.ravel() for b in self.cells]))]
        return used[:, 0].min(), used[:, 0].max(), used[:, 1].min(), used[:, 1].max()

    def scalar(self, name):
        """A per-cell scalar, or None. ``speed`` falls back to |velocity|."""
        if name in self.data:
            return np.asarray(self.data[name], float).reshape(self.n_cells, -1)[:, 0]
        if name == "speed" and "velocity" in self.data:
            return np.linalg.norm(self.data["velocity"], axis=1)
        return None


def read_cell_fields(path) -> CellFields:
    """Read a field file (VTU or anything meshio reads) into :class:`CellFields`.

    Only the 2D blocks (quads, triangles) are kept; line blocks of boundary
    edges are ignored.

    Raises
    ------
    InputError
        If the file is missing, unreadable, or has no 2D cells.
    """
    import meshio

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path} not found")
    try:
        mesh = meshio.read(path)
    except Exception as exc:  # meshio raises many kinds on a damaged file
        raise InputError(f"{path} could not be read by meshio: {exc}") from None
    keep = [i for i, block in enumerate(mesh.cells) if block.type in _CELL_TYPES]
    if not keep:
        raise InputError(f"{path} has no quad or triangle cells")
    data = {}
    for name, blocks in mesh.cell_data.items():
        arrays = [np.asarray(blocks[i], float) for i in keep]
        data[name] = np.concatenate([a.reshape(len(a), -1) if a.ndim > 1 else a
                                     for a in arrays])
    n_cells = sum(len(mesh.cells[i].data) for i in keep)
    for name, values in data.items():
        if len(values) != n_cells:
            raise InputError(f"{path}: cell field {name!r} has {len(values)} values "
                             f"for {n_cells} cells")
    time = math.nan
    for key in ("time", "TimeValue"):
        if key in mesh.field_data:
            time = float(np.ravel(mesh.field_data[key])[0])
    return CellFields(points=np.asarray(mesh.points, float)[:, :2],
                      cells=[np.asarray(mesh.cells[i].data) for i in keep],
                      data=data, time=time)


# ---------------------------------------------------------------------------
# entry point

def plot_run(run_dir, out_dir=None, frame: int | None = None) -> list[Path]:
    """Plot a run directory written by ``pastex run``.

    Parameters
    ----------
    run_dir : path
        The run directory (holds ``summary.json``).
    out_dir : path, optional
        Where the PNGs go; default ``run_dir/plots``. Created if needed.
    frame : int, optional
        Extrusion only: draw the maps of ``fields/fields_NNNN.vtu`` instead
        of the time average ``fields/mean.vtu`` (file names get ``_NNNN``).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    InputError
        On a missing or malformed input file, column or key (named).

    Warns
    -----
    PlotSkipped
        For each plot left out because an optional file or column is missing.
    """
    run_dir = Path(run_dir)
    summary = read_summary(run_dir)
    scene = summary.get("scene")
    out_dir = Path(out_dir) if out_dir is not None else run_dir / "plots"
    if scene == "rheometer":
        if frame is not None:
            raise InputError("--frame applies to extrusion runs; this is a rheometer run")
        return plot_rheometer(run_dir, out_dir, summary)
    if scene == "extrusion":
        return plot_extrusion(run_dir, out_dir, summary, frame=frame)
    if scene == "column":
        if frame is not None:
            raise InputError("--frame applies to extrusion runs; this is a column run")
        out_dir.mkdir(parents=True, exist_ok=True)
        ts = read_columns(run_dir / "timeseries.csv", ("time", "settlement"))
        return [consolidation_plot(ts, summary, out_dir / "consolidation.png")]
    if scene == "channel":
        if frame is not None:
            raise InputError("--frame applies to extrusion runs; this is a channel run")
        return plot_channel(run_dir, out_dir, summary)
    raise InputError(f"{run_dir / 'summary.json'}: key 'scene' is {scene!r}; "
                     "pastex plot knows 'rheometer', 'extrusion', 'column' and 'channel'")


def plot_channel(run_dir, out_dir, summary: dict | None = None) -> list[Path]:
    """``profiles.png`` (u_x/u_c, phi, P and sigma_xy across the channel) and
    ``timeseries.png`` (ram velocity, wall and ram forces against F_app) of a channel run.

    Parameters
    ----------
    run_dir, out_dir : path
        Run directory and output directory.
    summary : dict, optional
        The run's summary (read if not given).

    Returns
    -------
    list of Path
    """
    run_dir, out_dir = Path(run_dir), Path(out_dir)
    summary = summary if summary is not None else read_summary(run_dir)
    prof = read_columns(run_dir / "profiles.csv", ("y", "velocity_x", "volume_fraction",
                                                   "pressure", "shear_stress"))
    ts = read_columns(run_dir / "timeseries.csv", ("time", "ram_velocity", "wall_force",
                                                   "ram_contact_force", "applied_force"))
    out_dir.mkdir(parents=True, exist_ok=True)
    return [channel_profile_plot(prof, summary, out_dir / "profiles.png"),
            channel_timeseries_plot(ts, summary, out_dir / "timeseries.png")]


def channel_profile_plot(prof: dict, summary: dict, path) -> Path:
    """Profiles across a channel: u_x over the centreline value, phi, P, sigma_xy.

    The wall faces (y = +-W/2) are dashed, the sheared bands (``band_width``
    of the summary from each face) shaded.
    """
    fig, axes = _subplots(1, 4, figsize=(13.0, 4.0), sharey=True)
    y = prof["y"]
    u_c = summary.get("centreline_velocity") or math.nan
    half = 0.5 * summary.get("width", math.nan)
    inside = np.abs(y) <= half + 0.5
    panels = ((prof["velocity_x"] / u_c, "u_x / u_centre [-]"),
              (prof["volume_fraction"], "volume fraction \u03c6 [-]"),
              (prof["pressure"], "particle pressure P [kn/d]"),
              (prof["shear_stress"], "shear stress \u03c3_xy [kn/d]"))
    for ax, (values, label) in zip(axes, panels):
        ax.plot(values[inside], y[inside], "o-", ms=3)
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
        for sign in (-1, 1):
            ax.axhline(sign * half, color="k", ls="--", lw=0.8)
            band = summary.get("band_width_lower" if sign < 0 else "band_width_upper")
            if band is not None and math.isfinite(band):
                lo, hi = sorted((sign * half, sign * (half - band)))
                ax.axhspan(lo, hi, color="C1", alpha=0.15)
    axes[0].axvline(summary.get("band_fraction", 0.9), color="C1", lw=0.8)
    axes[0].set_ylabel("y [d]")
    fig.suptitle(f"channel: F_app {summary.get('applied_force', math.nan):.4g}, "
                 f"u_centre {u_c:.3g} d/\u03c4, band width "
                 f"{summary.get('band_width', math.nan):.3g} d, \u03c6 "
                 f"{summary.get('volume_fraction', math.nan):.3f}", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def channel_timeseries_plot(ts: dict, summary: dict, path) -> Path:
    """Ram velocity, and wall force and ram contact force against F_app, over time;
    the averaging window shaded."""
    fig, (a1, a2) = _subplots(1, 2, figsize=(10.0, 4.0))
    t = ts["time"]
    a1.plot(t, ts["ram_velocity"], "-", color="C0")
    a1.set_ylabel("ram velocity [d/\u03c4]")
    a2.plot(t, ts["wall_force"], "-", color="C2", label="force on the walls")
    a2.plot(t, -ts["ram_contact_force"], "-", color="C3", label="-(contact force on the ram)")
    a2.plot(t, ts["applied_force"], "k--", lw=1, label="F_app")
    a2.set_ylabel("force [kn d]")
    a2.legend(fontsize=8)
    window = summary.get("averaged_time")
    for ax in (a1, a2):
        ax.set_xlabel("time [\u03c4]")
        ax.grid(alpha=0.3)
        if window:
            ax.axvspan(window[0], window[1], color="0.9", zorder=0)
    fig.suptitle(f"channel: force balance {summary.get('force_balance', math.nan):.3f}, "
                 f"steady {summary.get('steady')}", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def consolidation_plot(ts: dict, summary: dict, path) -> Path:
    """Settlement and mid-height pore pressure of a column run, with Terzaghi's series.

    Parameters
    ----------
    ts : dict
        Columns of ``timeseries.csv`` (``time``, ``settlement``, ``mid_pore_pressure``).
    summary : dict
        The run's summary; with ``c_v`` (a coupled run given the drained
        E_oed) the axes are T_v and the degree of consolidation, and the
        series is drawn.
    path : path
        PNG to write.

    Returns
    -------
    Path
    """
    from pastex.solvers.terzaghi import terzaghi_degree, terzaghi_pressure

    fig, (a1, a2) = _subplots(1, 2, figsize=(10.0, 4.0))
    t, settle = ts["time"], ts["settlement"]
    load, height = summary.get("load", 1.0), summary.get("layer_height", 1.0)
    if "c_v" in summary:
        tv = summary["c_v"] * t / height ** 2
        grid = np.logspace(-3, np.log10(max(tv.max(), 1e-2)), 200)
        u = settle / summary["settlement_final"]
        a1.semilogx(grid, [terzaghi_degree(x) for x in grid], "k-", lw=1, label="Terzaghi series")
        a1.semilogx(tv, u, "o", ms=3, color="C0", label="DEM + Darcy")
        a1.set_ylabel("degree of consolidation U = settlement / final [-]")
        a1.invert_yaxis()
        text = (f"T50 {summary['T50_error']:+.1%}, T90 {summary['T90_error']:+.1%}, "
                f"max |dU| {summary['settlement_error_max']:.3f}")
        a1.set_title(text, fontsize=9)
        if "mid_pore_pressure" in ts:
            a2.semilogx(grid, [float(terzaghi_pressure(0.5, x, 1.0)) for x in grid], "k-",
                        lw=1, label="Terzaghi series")
            a2.semilogx(tv, ts["mid_pore_pressure"] / load, "o", ms=3, color="C3",
                        label="DEM + Darcy")
        a2.set_title(f"max |dp|/q after T_v 0.01: {summary['pore_pressure_deviation_max']:.2f}",
                     fontsize=9)
        for ax in (a1, a2):
            ax.set_xlabel("time factor T_v = c_v t / H^2 [-]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    else:
        a1.plot(t, settle, "-", color="C0")
        a1.set_xlabel("time after the load step")
        a1.set_ylabel("settlement [d]")
        if "mid_pore_pressure" in ts:
            a2.plot(t, ts["mid_pore_pressure"] / load, "-", color="C3")
        a2.set_xlabel("time after the load step")
    a2.set_ylabel("mid-height pore pressure p / q [-]")
    fig.suptitle(f"column consolidation, H = {height:.3g} d, load step q = {load:g}",
                 fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def _save(fig, path) -> Path:
    fig.text(0.005, 0.005, UNITS_NOTE, fontsize=6.5, color="0.35", ha="left", va="bottom")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=_DPI)
    return path


def _skip(what: str, why: str) -> None:
    warnings.warn(f"skipped {what}: {why}", PlotSkipped, stacklevel=3)


# ---------------------------------------------------------------------------
# rheometer

def plot_rheometer(run_dir, out_dir, summary: dict | None = None) -> list[Path]:
    """``stress.png`` and, for the reversal protocol, ``reversal.png``.

    Parameters
    ----------
    run_dir, out_dir : path
        Run directory and output directory.
    summary : dict, optional
        The run's summary (read if not given).

    Returns
    -------
    list of Path
    """
    run_dir, out_dir = Path(run_dir), Path(out_dir)
    summary = summary if summary is not None else read_summary(run_dir)
    ts = read_columns(run_dir / "timeseries.csv", _RHEOMETER_COLUMNS)
    written = [rheometer_stress_plot(ts, summary, out_dir / "stress.png")]
    if summary.get("protocol") == "reversal":
        written.append(reversal_plot(ts, summary, out_dir / "reversal.png"))
    return written


def _shear_axis(ts, summary):
    """x values and label of the stress history.

    Steady runs: the strain. Reversal runs: the seed's gdot t (forward rate
    times time) with 0 at the reversal, since the strain itself folds back.
    """
    phase = ts["phase"]
    if summary.get("protocol") != "reversal" or not np.any(phase == "reverse"):
        return ts["strain"], "strain \u03b3 [-]", []
    rate = summary.get("shear_rate")
    if rate is None:
        rate = float(np.nanmax(np.abs(ts.get("shear_rate", np.array([math.nan])))))
    if not (rate and np.isfinite(rate)):
        raise InputError("summary.json: key 'shear_rate' (the forward rate) is needed to "
                         "plot a reversal run")
    t = ts["time"]
    # the reversal happens where the last pre-reverse sample ends
    first_rev = int(np.flatnonzero(phase == "reverse")[0])
    t_rev = t[first_rev - 1] if first_rev > 0 else t[0]
    x = rate * (t - t_rev)
    starts = []
    for name in ("rest", "reverse"):
        rows = np.flatnonzero(phase == name)
        if rows.size:
            starts.append((name, x[rows[0] - 1] if rows[0] > 0 else x[0]))
    return x, "\u03b3\u0307t [-] (forward rate \u00d7 time, 0 at reversal)", starts


def rheometer_stress_plot(ts: dict, summary: dict, path) -> Path:
    """Shear stress and pressure parts against strain.

    Parameters
    ----------
    ts : dict
        Columns of the rheometer ``timeseries.csv``.
    summary : dict
        The run's summary (protocol, steady averages).
    path : path
        PNG to write.

    Returns
    -------
    Path
    """
    x, xlabel, starts = _shear_axis(ts, summary)
    fig, (ax1, ax2) = _subplots(2, 1, figsize=(7.0, 6.4), sharex=True)
    parts = (("contact", "C0", "contact"), ("hydrodynamic", "C1", "hydrodynamic"),
             ("kinetic", "C2", "kinetic"))
    for key, colour, label in parts:
        if f"{key}_shear_stress" in ts and ts[f"{key}_shear_stress"].dtype.kind == "f":
            ax1.plot(x, ts[f"{key}_shear_stress"], color=colour, lw=1, label=label)
        if f"{key}_pressure" in ts and ts[f"{key}_pressure"].dtype.kind == "f":
            ax2.plot(x, ts[f"{key}_pressure"], color=colour, lw=1, label=label)
    ax1.plot(x, ts["shear_stress"], color="k", lw=1.5, label="total")
    ax2.plot(x, ts["pressure"], color="k", lw=1.5, label="total")
    steady_range = summary.get("averaged_strain")
    if summary.get("protocol") == "steady" and steady_range and len(steady_range) == 2:
        for ax in (ax1, ax2):
            ax.axvspan(*steady_range, color="0.92", zorder=0, label="steady average")
    for name, x0 in starts:
        for ax in (ax1, ax2):
            ax.axvline(x0, color="0.5", ls=":", lw=1)
        ax1.annotate(name, (x0, 1.0), xycoords=("data", "axes fraction"), fontsize=8,
                     ha="left", va="top", color="0.35", xytext=(3, -3),
                     textcoords="offset points")
    for ax in (ax1, ax2):
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.legend(fontsize=8, loc="best")
    ax1.set_ylabel("shear stress \u03c3_xy [kn/d]")
    ax2.set_ylabel("particle pressure P [kn/d]")
    ax2.set_xlabel(xlabel)
    title = f"rheometer, {summary.get('protocol', '?')}"
    for key, name in (("volume_fraction", "\u03c6"), ("relative_viscosity", "\u03b7_r")):
        text = _fmt(summary, key)
        if text:
            title += f", {name} = {text}"
    ax1.set_title(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    return _save(fig, path)


def reversal_plot(ts: dict, summary: dict, path) -> Path:
    """|hydrodynamic| and |contact| shear stress after reversal, log-log.

    Each part is divided by its steady (forward) value from ``summary.json``
    (``hydrodynamic_shear_stress``, ``contact_shear_stress``), as the scene's
    ``reversal_hydrodynamic_peak_ratio`` is; dotted lines mark the strains
    1e-4 and 1e-3 the seed discusses (section 4.3.2).

    Parameters
    ----------
    ts : dict
        Columns of the rheometer ``timeseries.csv``.
    summary : dict
        The run's summary.
    path : path
        PNG to write.

    Returns
    -------
    Path
    """
    rev = ts["phase"] == "reverse"
    if not np.any(rev):
        raise InputError("timeseries.csv has no 'reverse' rows for the reversal plot")
    g = ts["phase_strain"][rev]
    fig, ax = _subplots(figsize=(6.4, 4.8))
    for key, colour, label in (("hydrodynamic", "C1", "hydrodynamic |\u03c3_h|"),
                               ("contact", "C0", "contact |\u03c3_c|")):
        steady = summary.get(f"{key}_shear_stress")
        if not isinstance(steady, (int, float)) or not math.isfinite(steady) or steady == 0:
            raise InputError(f"summary.json: key '{key}_shear_stress' (the steady value) "
                             "is needed for the reversal plot")
        ratio = np.abs(ts[f"{key}_shear_stress"][rev]) / abs(steady)
        ok = (g > 0) & (ratio > 0)
        ax.loglog(g[ok], ratio[ok], "o-", ms=3.5, lw=1, color=colour,
                  label=f"{label} / steady ({steady:.3g} kn/d)")
    ax.axhline(1.0, color="0.4", lw=0.8, ls="--")
    for strain in (1e-4, 1e-3):
        ax.axvline(strain, color="0.5", ls=":", lw=1)
        ax.annotate(f"\u03b3 = {strain:.0e}", (strain, 0.98), xycoords=("data", "axes fraction"),
                    rotation=90, fontsize=8, ha="right", va="top", color="0.35")
    peak = summary.get("reversal_hydrodynamic_peak_strain")
    ratio_peak = summary.get("reversal_hydrodynamic_peak_ratio")
    if all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0
           for v in (peak, ratio_peak)):
        ax.plot([peak], [ratio_peak], "*", ms=12, color="C3", zorder=5,
                label=f"hydrodynamic peak {ratio_peak:.3g} at \u03b3 = {peak:.2g}")
    ax.set_xlabel("strain after reversal \u03b3 [-]")
    ax.set_ylabel("|\u03c3_part| / steady value [-]")
    ax.set_title("shear reversal: stress parts over their steady values (seed fig. 4.1)",
                 fontsize=9)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    return _save(fig, path)


# ---------------------------------------------------------------------------
# extrusion: maps

def _figsize(bounds, rows):
    """Figure size [inch] for ``rows`` equal-aspect maps of the domain ``bounds``;
    long dies get a wider figure so the map stays tall enough to read."""
    xmin, xmax, ymin, ymax = bounds
    aspect = (ymax - ymin) / max(xmax - xmin, 1e-12)
    width = min(14.0, max(10.0, 3.0 / max(aspect, 1e-3)))
    panel = min(max(width * 0.8 * aspect, 1.6), 5.0)
    return (width, rows * (panel + 1.2) + 0.4)


def _span(summary, key):
    """An ``[a, b]`` pair of ``summary[key]`` with a < b, as floats, or None."""
    pair = summary.get(key)
    if (isinstance(pair, (list, tuple)) and len(pair) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                    and math.isfinite(v) for v in pair) and pair[0] < pair[1]):
        return float(pair[0]), float(pair[1])
    return None


def _robust_limits(values, lo=0.5, hi=99.5):
    """Colour limits from the ``lo``-th and ``hi``-th percentiles of the finite
    values, so that a few extreme cells (the stress peaks at the entry corners)
    do not wash out the map."""
    values = np.asarray(values, float)
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return 0.0, 1.0
    vmin, vmax = np.percentile(finite, [lo, hi])
    if vmax <= vmin:
        vmin, vmax = finite.min(), finite.max()
    if vmax <= vmin:
        vmin, vmax = vmin - 0.5 * abs(vmin) - 0.5, vmax + 0.5 * abs(vmax) + 0.5
    return float(vmin), float(vmax)


def _scale_values(fields: CellFields, values, summary: dict) -> np.ndarray:
    """The values that set a map's colour scale.

    Finite values of the cells that saw particles, leaving out the force
    drive's insertion box (``summary["insertion_box"]``): the driven paste
    there is a boundary condition, and its cells (the half-filled column at
    the back wall, the stress rising from zero) would otherwise set one end
    of the scale. If only box cells have values, they are used.
    """
    values = np.asarray(values, float)
    keep = np.isfinite(values) & ~fields.empty_cells()
    box = _span(summary, "insertion_box")
    if box is not None:
        x = fields.centres()[:, 0]
        outside = keep & ~((x >= box[0]) & (x <= box[1]))
        if outside.any():
            keep = outside
    return values[keep]


def map_limits(fields: CellFields, values, summary: dict, lo=0.5, hi=99.5):
    """Colour limits of a map: percentiles of the cells outside the insertion box.

    Parameters
    ----------
    fields : CellFields
    values : (n_cells,) array
    summary : dict
        The run's summary (``insertion_box`` [d], force drive only).
    lo, hi : float
        Percentiles [%].

    Returns
    -------
    (float, float)
    """
    return _robust_limits(_scale_values(fields, values, summary), lo, hi)


def cell_map(ax, fields: CellFields, values, cmap="viridis", limits=None, label="",
             bar_pad=0.15):
    """Draw one value per cell as filled polygons, grey where empty, with the outline.

    Parameters
    ----------
    ax : matplotlib Axes
    fields : CellFields
    values : (n_cells,) array
        The values. NaN cells and the cells that saw no particle
        (:meth:`CellFields.empty_cells`) are drawn grey.
    cmap : str
        Colour map name.
    limits : (float, float), optional
        Colour limits; default: the 0.5th and 99.5th percentiles.
    label : str
        Colour-bar label (with units).
    bar_pad : float
        Gap between the map and its colour bar [inch].

    Returns
    -------
    matplotlib.collections.PolyCollection
    """
    import matplotlib
    from matplotlib.collections import LineCollection, PolyCollection

    values = np.where(fields.empty_cells(), np.nan, np.asarray(values, float))
    values = np.ma.masked_invalid(values)
    vmin, vmax = limits if limits is not None else _robust_limits(values.filled(np.nan))
    colours = matplotlib.colormaps[cmap].with_extremes(bad=EMPTY_GREY)
    coll = PolyCollection(fields.polygons(), array=values, cmap=colours,
                          edgecolors="face", linewidths=0.2)
    coll.set_clim(vmin, vmax)
    ax.add_collection(coll)
    # the outline above the streamlines that may follow the walls
    ax.add_collection(LineCollection(fields.outline(), colors="k", linewidths=1.2, zorder=4))
    xmin, xmax, ymin, ymax = fields.bounds()
    pad = 0.02 * (xmax - xmin)
    ax.set_xlim(xmin - pad, xmax + pad)
    ax.set_ylim(ymin - pad, ymax + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [d]")
    ax.set_ylabel("y [d]")
    finite = values.compressed()
    extend = "neither"
    if finite.size:
        low, high = finite.min() < vmin, finite.max() > vmax
        extend = {(True, True): "both", (True, False): "min",
                  (False, True): "max"}.get((low, high), "neither")
    # a colour bar as tall as the (equal-aspect) map
    from mpl_toolkits.axes_grid1 import make_axes_locatable

    cax = make_axes_locatable(ax).append_axes("right", size=0.18, pad=bar_pad)
    coll.colorbar_ = ax.figure.colorbar(coll, cax=cax, label=label, extend=extend)
    return coll


def _mark_insertion_box(ax, fields: CellFields, summary: dict):
    """Dashed outline of the force drive's insertion box on a map, labelled."""
    import matplotlib.patheffects as pe
    from matplotlib.patches import Rectangle

    box = _span(summary, "insertion_box")
    if box is None:
        return None
    _, _, ymin, ymax = fields.bounds()
    halo = [pe.withStroke(linewidth=2.6, foreground="k")]
    rect = Rectangle((box[0], ymin), box[1] - box[0], ymax - ymin, fill=False, ec="w",
                     ls="--", lw=1.3, zorder=5, path_effects=halo, label="insertion box")
    ax.add_patch(rect)
    ax.text(0.5 * (box[0] + box[1]), 0.5 * (ymin + ymax), "insertion box: not in the colour scale",
            rotation=90, ha="center", va="center", fontsize=7.5, zorder=6,
            bbox={"boxstyle": "round,pad=0.2", "fc": "w", "ec": "none", "alpha": 0.85})
    return rect


def _grey_note(fields: CellFields) -> str:
    """Title note on the grey cells: how many, or nothing if every cell saw particles."""
    n = int(fields.empty_cells().sum())
    return f";  grey: no particles ({n} cells)" if n else ""


def velocity_on_grid(fields: CellFields, spacing: float | None = None):
    """Cell velocities interpolated to a regular grid, masked outside the domain.

    Cell values are first averaged to the nodes (cells without particles left
    out), then interpolated linearly on the cells split into triangles, so the
    grid sees the die outline exactly and nothing leaks across the
    re-entrant corners.

    Parameters
    ----------
    fields : CellFields
        Must hold ``velocity``.
    spacing : float, optional
        Grid spacing [d]; default: the smallest cell edge, at least 1/400 of
        the longest extent.

    Returns
    -------
    x, y : 1D ndarray
        Grid coordinates [d].
    u, v : 2D masked ndarray, shape (len(y), len(x))
        Velocity components [d/tau], masked outside the domain and where no
        particles were seen.
    """
    from matplotlib.tri import LinearTriInterpolator, Triangulation

    vel = np.asarray(fields.data["velocity"], float)
    xmin, xmax, ymin, ymax = fields.bounds()
    if spacing is None:
        edges = np.concatenate([np.linalg.norm(fields.points[b] - fields.points[np.roll(b, -1, 1)],
                                               axis=2).ravel() for b in fields.cells])
        spacing = max(edges[edges > 0].min(), max(xmax - xmin, ymax - ymin) / 400.0)
    x = np.linspace(xmin, xmax, max(2, int(round((xmax - xmin) / spacing)) + 1))
    y = np.linspace(ymin, ymax, max(2, int(round((ymax - ymin) / spacing)) + 1))
    n_points = len(fields.points)
    node_sum = np.zeros((n_points, 2))
    node_count = np.zeros(n_points)
    start = 0
    for block in fields.cells:  # one pass per cell block (quads, triangles)
        v = vel[start:start + len(block), :2]
        ok = np.all(np.isfinite(v), axis=1)
        np.add.at(node_sum, block[ok].ravel(), np.repeat(v[ok], block.shape[1], axis=0))
        np.add.at(node_count, block[ok].ravel(), 1.0)
        start += len(block)
    with np.errstate(invalid="ignore", divide="ignore"):
        node_vel = node_sum / node_count[:, None]
    tri_cell = fields.triangle_cell()
    empty_cell = ~np.all(np.isfinite(vel[:, :2]), axis=1)
    tri = Triangulation(fields.points[:, 0], fields.points[:, 1], fields.triangles(),
                        mask=empty_cell[tri_cell])
    gx, gy = np.meshgrid(x, y)
    comps = []
    for k in range(2):
        values = np.where(np.isfinite(node_vel[:, k]), node_vel[:, k], 0.0)
        comps.append(LinearTriInterpolator(tri, values)(gx, gy))
    mask = np.ma.getmaskarray(comps[0]) | np.ma.getmaskarray(comps[1])
    u = np.ma.array(np.ma.filled(comps[0], 0.0), mask=mask)
    v = np.ma.array(np.ma.filled(comps[1], 0.0), mask=mask)
    return x, y, u, v


def _frame_title(summary, fields, frame):
    drive = summary.get("drive", "?")
    when = "time average" if frame is None else f"frame {frame}"
    if frame is not None and np.isfinite(fields.time):
        when += f" (t = {fields.time:.4g} \u03c4)"
    return f"extrusion ({drive} drive), {when}"


def _fmt(summary, key, unit=""):
    value = summary.get(key)
    if value is None or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    return f"{value:.3g}{(' ' + unit) if unit else ''}"


def velocity_figure(fields: CellFields, summary: dict, frame=None):
    """The figure of :func:`velocity_map`, not written (a matplotlib Figure)."""
    speed = fields.scalar("speed")
    v_barrel = summary.get("barrel_velocity")
    scaled_bar = (isinstance(v_barrel, (int, float)) and math.isfinite(v_barrel)
                  and v_barrel > 0)
    fig, ax = _subplots(figsize=_figsize(fields.bounds(), 1))
    coll = cell_map(ax, fields, speed, cmap="viridis",
                    limits=(0.0, map_limits(fields, speed, summary, 0.0, 99.5)[1]),
                    label="speed |v| [d/\u03c4]", bar_pad=0.75 if scaled_bar else 0.15)
    if scaled_bar:
        # the seed's V* = V / V_barrel (fig. 6.2) on the other side of the colour bar
        scaled = coll.colorbar_.ax.secondary_yaxis(
            "left", functions=(lambda s: s / v_barrel, lambda r: r * v_barrel))
        scaled.set_ylabel("V* = |v| / V_barrel [-]", fontsize=8)
        scaled.tick_params(labelsize=7)
    x, y, u, v = velocity_on_grid(fields)
    if np.any(~u.mask):
        # thin lines where the paste barely moves (static zones), so noise there
        # does not look like flow
        grid_speed = np.ma.filled(np.hypot(u, v), 0.0)
        top = grid_speed.max() or 1.0
        ax.streamplot(x, y, u, v, color="w", linewidth=0.25 + 1.0 * grid_speed / top,
                      density=(2.0, 1.0), arrowsize=0.7, broken_streamlines=True)
    _mark_insertion_box(ax, fields, summary)
    parts = [_frame_title(summary, fields, frame)]
    quoted = (("barrel_velocity", "V_barrel"), ("die_velocity", "V_die"))
    # the summary's figures are time averages: not quoted on a single frame
    for key, name in quoted if frame is None else ():
        text = _fmt(summary, key, "d/\u03c4")
        if text:
            parts.append(f"{name} = {text}")
    ax.set_title(";  ".join(parts) + _grey_note(fields), fontsize=9)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return fig


def velocity_map(fields: CellFields, summary: dict, path, frame=None) -> Path:
    """Speed |v| per cell with streamlines and the die outline (seed fig. 6.2b).

    Parameters
    ----------
    fields : CellFields
        Must hold ``velocity`` (``speed`` is used if present).
    summary : dict
        The run's summary (barrel and die velocities go in the title).
    path : path
        PNG to write.
    frame : int, optional
        Frame number for the title.

    Returns
    -------
    Path
    """
    return _save(velocity_figure(fields, summary, frame), path)


def stress_figure(fields: CellFields, summary: dict, frame=None):
    """The figure of :func:`stress_maps`, not written (a matplotlib Figure)."""
    panels = [(name, title, label) for name, title, label in
              (("pressure", "mean normal stress P = -tr(\u03c3)/3", "P [kn/d]"),
               ("axial_stress", "axial stress -\u03c3_xx", "-\u03c3_xx [kn/d]"))
              if fields.scalar(name) is not None]
    fig, axes = _subplots(len(panels), 1, figsize=_figsize(fields.bounds(), len(panels)),
                          squeeze=False)
    for ax, (name, title, label) in zip(axes[:, 0], panels):
        values = fields.scalar(name)
        cell_map(ax, fields, values, cmap="plasma", label=label,
                 limits=map_limits(fields, values, summary))
        _mark_insertion_box(ax, fields, summary)
        ax.set_title(title, fontsize=9, loc="left")
    title = _frame_title(summary, fields, frame)
    drop = _fmt(summary, "pressure_drop_total", "kn/d") if frame is None else None
    if drop:
        title += f";  total pressure drop {drop}"
    fig.suptitle(title + _grey_note(fields), fontsize=10)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return fig


def stress_maps(fields: CellFields, summary: dict, path, frame=None) -> Path:
    """Mean normal stress P = -tr(sigma)/3 and axial stress -sigma_xx maps (seed fig. 6.9a).

    Either panel is left out if its field is missing; colour limits are the
    0.5th-99.5th percentiles of the cells outside the insertion box (arrows
    on the colour bar mark values beyond).

    Parameters
    ----------
    fields : CellFields
        Holds ``pressure`` and/or ``axial_stress``.
    summary : dict
        The run's summary.
    path : path
        PNG to write.
    frame : int, optional
        Frame number for the title.

    Returns
    -------
    Path
    """
    return _save(stress_figure(fields, summary, frame), path)


def volume_fraction_figure(fields: CellFields, summary: dict, frame=None):
    """The figure of :func:`volume_fraction_map`, not written (a matplotlib Figure)."""
    phi = fields.scalar("volume_fraction")
    fig, ax = _subplots(figsize=_figsize(fields.bounds(), 1))
    cell_map(ax, fields, phi, cmap="cividis", label="volume fraction \u03c6 [-]",
             limits=map_limits(fields, phi, summary))
    _mark_insertion_box(ax, fields, summary)
    parts = [_frame_title(summary, fields, frame)]
    quoted = (("mean_volume_fraction", "mean \u03c6"),
              ("extrudate_volume_fraction", "extrudate \u03c6"))
    for key, name in quoted if frame is None else ():
        text = _fmt(summary, key)
        if text:
            parts.append(f"{name} = {text}")
    ax.set_title(";  ".join(parts) + _grey_note(fields), fontsize=9)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return fig


def volume_fraction_map(fields: CellFields, summary: dict, path, frame=None) -> Path:
    """Solid volume fraction per cell.

    Parameters
    ----------
    fields : CellFields
        Holds ``volume_fraction``.
    summary : dict
        The run's summary (mean and extrudate volume fractions in the title).
    path : path
        PNG to write.
    frame : int, optional
        Frame number for the title.

    Returns
    -------
    Path
    """
    return _save(volume_fraction_figure(fields, summary, frame), path)


def pore_pressure_figure(fields: CellFields, summary: dict, frame=None):
    """The figure of :func:`pore_pressure_map`, not written (a matplotlib Figure)."""
    p = fields.scalar("pore_pressure")
    fig, ax = _subplots(figsize=_figsize(fields.bounds(), 1))
    finite = _scale_values(fields, p, summary)
    top = float(np.abs(finite).max()) if finite.size else 1.0
    lo = float(finite.min()) if finite.size else 0.0
    limits = (-top, top) if lo < 0 else (0.0, top if top > 0 else 1.0)
    cell_map(ax, fields, p, cmap="RdBu_r" if lo < 0 else "viridis", limits=limits,
             label="pore pressure p [kn/d]")
    _mark_insertion_box(ax, fields, summary)
    parts = [_frame_title(summary, fields, frame)]
    text = _fmt(summary, "pore_pressure_drop_total")
    if text and frame is None:
        parts.append(f"pore part of the total drop {text}")
    ax.set_title(";  ".join(parts) + _grey_note(fields), fontsize=9)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return fig


def pore_pressure_map(fields: CellFields, summary: dict, path, frame=None) -> Path:
    """Pore pressure p per cell (coupled runs).

    Parameters
    ----------
    fields : CellFields
        Holds ``pore_pressure`` [kn/d].
    summary : dict
        The run's summary (the pore part of the total pressure drop in the title).
    path : path
        PNG to write.
    frame : int, optional
        Frame number for the title.

    Returns
    -------
    Path
    """
    return _save(pore_pressure_figure(fields, summary, frame), path)


# ---------------------------------------------------------------------------
# extrusion: profiles and time series

def _mark_die(ax, summary, label=True):
    """Die entry (dashed) and exit (dotted) lines, die land shaded, insertion box hatched."""
    box = _span(summary, "insertion_box")
    if box is not None:
        ax.axvspan(*box, facecolor="none", edgecolor="0.6", hatch="///", lw=0, zorder=0,
                   label="insertion box (driven)" if label else None)
    x_entry = summary.get("barrel_length")
    if not isinstance(x_entry, (int, float)):
        return
    ax.axvline(x_entry, color="0.3", ls="--", lw=1)
    die_length = summary.get("die_length")
    if isinstance(die_length, (int, float)):
        ax.axvspan(x_entry, x_entry + die_length, color="0.93", zorder=0)
    if label:
        ax.annotate("die entry", (x_entry, 0.97), xycoords=("data", "axes fraction"),
                    rotation=90, ha="right", va="top", fontsize=8, color="0.3")


#: the windows of ``summary["pressure_drop_windows"]``: key, name of the mean P there
PRESSURE_WINDOWS = (("start", "P_start"), ("barrel_end", "P_end"), ("die_start", "P_die"))
#: colour of the pressure-drop windows on the profiles
WINDOW_COLOUR = "#f2c26b"


def _window_levels(summary):
    """Mean P of each pressure-drop window [kn/d], from the summary's drops.

    The drops are differences of these means (seed section 6.3.2):
    total = P_start, barrel = P_start - P_end, entry = P_end - P_die, die = P_die.
    """
    def number(key):
        v = summary.get(key)
        return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else math.nan

    total, barrel, die = (number(f"pressure_drop_{k}") for k in ("total", "barrel", "die"))
    return {"start": total, "barrel_end": total - barrel, "die_start": die}


def _mark_pressure_windows(ax, summary):
    """Shade the pressure-drop windows and draw the mean P of each as a bar."""
    windows = summary.get("pressure_drop_windows")
    if not isinstance(windows, dict):
        return
    levels = _window_levels(summary)
    first = True
    for key, name in PRESSURE_WINDOWS:
        span = _span(windows, key)
        if span is None:
            continue
        ax.axvspan(*span, color=WINDOW_COLOUR, alpha=0.45, lw=0, zorder=0.5,
                   label="windows of the pressure drops" if first else None)
        level = levels[key]
        if math.isfinite(level):
            ax.hlines(level, *span, colors="k", lw=2.4, zorder=6,
                      label="mean P of a window (summary)" if first else None)
            ax.annotate(name, (0.5 * sum(span), level), xytext=(0, 4),
                        textcoords="offset points", ha="center", va="bottom", fontsize=8,
                        zorder=7, bbox={"boxstyle": "round,pad=0.15", "fc": "w", "ec": "none",
                                        "alpha": 0.8})
        else:
            ax.annotate(name, (0.5 * sum(span), 0.02), xycoords=("data", "axes fraction"),
                        ha="center", va="bottom", fontsize=8)
        first = False


def profile_figure(profiles: dict, summary: dict):
    """The figure of :func:`profile_plot`, not written (a matplotlib Figure)."""
    x = profiles["x"]
    has = {k: k in profiles and profiles[k].dtype.kind == "f"
           for k in ("pressure", "axial_stress", "velocity_x", "volume_fraction")}
    rows = [r for r in ("stress", "velocity_x", "volume_fraction")
            if (r == "stress" and (has["pressure"] or has["axial_stress"])) or has.get(r)]
    heights = [2.0 if r == "stress" else 1.0 for r in rows]
    fig, axes = _subplots(len(rows), 1, figsize=(8.0, 2.0 + 1.9 * sum(heights)), sharex=True,
                          gridspec_kw={"height_ratios": heights}, squeeze=False)
    axes = axes[:, 0]
    for ax, row in zip(axes, rows):
        _mark_die(ax, summary, label=ax is axes[0])
        if row == "stress":
            if has["pressure"]:
                ax.plot(x, profiles["pressure"], "-o", ms=2.5, lw=1.2, color="C3",
                        label="mean normal stress P")
            if has["axial_stress"]:
                ax.plot(x, profiles["axial_stress"], "-s", ms=2.5, lw=1.2, color="C0",
                        label="axial stress -\u03c3_xx")
            _mark_pressure_windows(ax, summary)
            ax.set_ylabel("stress [kn/d]")
            ax.axhline(0.0, color="0.6", lw=0.6)
            drops = [(name, rule, _fmt(summary, f"pressure_drop_{key}"))
                     for key, name, rule in (("total", "total", "P_start"),
                                             ("barrel", "barrel", "P_start - P_end"),
                                             ("entry", "entry", "P_end - P_die"),
                                             ("die", "die land", "P_die"))]
            text = "\n".join(f"\u0394P {name} = {rule} = {val}" for name, rule, val in drops
                             if val)
            if text:
                ax.text(0.99, 0.97, "pressure drops of P [kn/d]\n" + text,
                        transform=ax.transAxes, ha="right", va="top", fontsize=8, zorder=8,
                        bbox={"boxstyle": "round", "fc": "w", "ec": "0.7"})
            ax.legend(fontsize=7.5, loc="lower left")
        elif row == "velocity_x":
            ax.plot(x, profiles["velocity_x"], "-", lw=1.2, color="C2")
            ax.set_ylabel("v_x [d/\u03c4]")
            for key, ls in (("barrel_velocity", ":"), ("die_velocity", "-.")):
                val = summary.get(key)
                if isinstance(val, (int, float)) and math.isfinite(val):
                    ax.axhline(val, color="0.4", ls=ls, lw=0.9,
                               label=key.replace("_", " ") + f" {val:.3g}")
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=8, loc="upper left")
        else:
            ax.plot(x, profiles["volume_fraction"], "-", lw=1.2, color="C4")
            ax.set_ylabel("\u03c6 [-]")
    axes[-1].set_xlabel("x [d] (flow direction)")
    width = summary.get("die_width")
    band = (f" (means over |y| < W/2 = {0.5 * width:.3g} d)"
            if isinstance(width, (int, float)) else "")
    axes[0].set_title("centreline profiles" + band, fontsize=10)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    return fig


def profile_plot(profiles: dict, summary: dict, path) -> Path:
    """Centreline profiles against x (seed fig. 6.11): stresses, velocity, volume fraction.

    The stress panel shades the windows the summary's pressure drops are
    taken over (``pressure_drop_windows``) and draws the mean P of each as a
    bar at the level the drops imply; the insertion box of the force drive
    is hatched.

    Parameters
    ----------
    profiles : dict
        Columns of ``profiles.csv`` (``x`` and any of ``pressure``,
        ``axial_stress``, ``velocity_x``, ``volume_fraction``).
    summary : dict
        The run's summary (geometry, pressure drops and their windows).
    path : path
        PNG to write.

    Returns
    -------
    Path
    """
    return _save(profile_figure(profiles, summary), path)


#: time-series column -> the summary key that is its average over the window
_SUMMARY_OF_SERIES = {"flow_rate": "extrudate_flow_rate", "drive_force": "drive_force",
                      "ram_force": "ram_force", "pressure_drop_total": "pressure_drop_total"}


def timeseries_figure(ts: dict, summary: dict):
    """The figure of :func:`timeseries_plot`, not written (a matplotlib Figure)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    ram = summary.get("drive") == "ram" and "ram_force" in ts
    force_key = "ram_force" if ram else "drive_force"
    candidates = (("particles", "particles [-]"), ("flow_rate", "flow rate [d\u00b3/\u03c4]"),
                  (force_key, force_key.replace("_", " ") + " [kn\u00b7d]"),
                  ("pressure_drop_total", "\u0394P total [kn/d]"))
    panels = [(k, lab) for k, lab in candidates if k in ts and ts[k].dtype.kind == "f"]
    if not panels:
        raise InputError("timeseries.csv has none of the columns particles, flow_rate, "
                         "drive_force, ram_force, pressure_drop_total")
    fig, axes = _subplots(len(panels), 1, figsize=(7.5, 1.2 + 1.7 * len(panels)),
                          sharex=True, squeeze=False)
    t = ts["time"]
    window = _span(summary, "averaged_time")
    drawn_value = drawn_error = False
    for ax, (key, label) in zip(axes[:, 0], panels):
        if window is not None:
            ax.axvspan(*window, color=WINDOW_COLOUR, alpha=0.35, lw=0, zorder=0)
        ax.plot(t, ts[key], lw=1.1)
        value = summary.get(_SUMMARY_OF_SERIES.get(key, ""))
        if (window is not None and isinstance(value, (int, float))
                and math.isfinite(value)):
            ax.hlines(value, *window, colors="k", lw=1.6, ls="--", zorder=4)
            drawn_value = True
            se = summary.get(_SUMMARY_OF_SERIES.get(key, "") + "_stderr")
            if isinstance(se, (int, float)) and math.isfinite(se) and se > 0:
                ax.fill_between(window, value - se, value + se, color="k", alpha=0.15,
                                lw=0, zorder=3)
                drawn_error = True
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [\u03c4]")
    if window is not None:
        handles = [Patch(color=WINDOW_COLOUR, alpha=0.35,
                         label=f"averaging window, t = {window[0]:.3g}-{window[1]:.3g} \u03c4")]
        if drawn_value:
            handles.append(Line2D([], [], color="k", lw=1.6, ls="--",
                                  label="summary value (its average over the window)"))
        if drawn_error:
            handles.append(Patch(color="k", alpha=0.15,
                                 label="\u00b1 its standard error (summary KEY_stderr)"))
        axes[0, 0].legend(handles=handles, fontsize=7.5, loc="best")
    steady = summary.get("steady")
    title = f"extrusion ({summary.get('drive', '?')} drive) time series"
    if isinstance(steady, bool):
        title += ": steady state reached" if steady else ": steady state NOT reached"
    axes[0, 0].set_title(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    return fig


def timeseries_plot(ts: dict, summary: dict, path) -> Path:
    """Particles, flow rate, drive (or ram) force and total pressure drop against time.

    Panels whose column is missing are left out. The averaging window of the
    summary (``averaged_time``) is shaded, and the summary's value of a panel
    (``extrudate_flow_rate``, ``drive_force`` or ``ram_force``,
    ``pressure_drop_total``) is a dashed line over it, within a grey band of
    +- its standard error where the summary has one (``KEY_stderr``).

    Parameters
    ----------
    ts : dict
        Columns of the extrusion ``timeseries.csv`` (``time`` required).
    summary : dict
        The run's summary.
    path : path
        PNG to write.

    Returns
    -------
    Path
    """
    return _save(timeseries_figure(ts, summary), path)


def ram_plot(ts: dict, summary: dict, path) -> Path:
    """Ram pressure (ram force / ram area) against ram displacement.

    Parameters
    ----------
    ts : dict
        Columns of ``timeseries.csv`` with ``ram_displacement`` and ``ram_pressure``.
    summary : dict
        The run's summary.
    path : path
        PNG to write.

    Returns
    -------
    Path
    """
    fig, ax = _subplots(figsize=(6.4, 4.4))
    x = ts["ram_displacement"]
    parts = all(k in ts and ts[k].dtype.kind == "f"
                for k in ("ram_force_particle", "ram_force_pore"))
    ax.plot(x, ts["ram_pressure"], lw=1.4, color="C3", label="total")
    if parts and np.any(ts["ram_force_pore"] != 0):
        area = ts["ram_force"] / np.where(ts["ram_pressure"] != 0, ts["ram_pressure"], np.nan)
        area = float(np.nanmedian(area)) if np.isfinite(area).any() else 1.0
        ax.plot(x, ts["ram_force_particle"] / area, lw=1.0, color="C0", label="particle (contacts)")
        ax.plot(x, ts["ram_force_pore"] / area, lw=1.0, color="C2", label="pore pressure")
        ax.legend(fontsize=8)
    ax.set_xlabel("ram displacement [d]")
    ax.set_ylabel("ram pressure = ram force / ram area [kn/d]")
    ax.grid(alpha=0.3)
    title = "ram extrusion"
    v = _fmt(summary, "barrel_velocity", "d/\u03c4")
    if v:
        title += f", barrel velocity {v}"
    ax.set_title(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    return _save(fig, path)


def migration_plot(ts: dict, summary: dict, path) -> Path:
    """Extrudate composition and the billet's volume fraction of a tracked run.

    Left: the volume fraction (solid / (solid + liquid)) of each interval's
    extrudate and of all extrudate so far, against the extruded fraction of
    the billet's solid, with the billet's phi_0 +- 0.01. Right: the barrel's
    mapped volume fraction over the run.
    """
    solid, fluid = ts["extruded_solid"], ts["extruded_fluid"]
    frac = ts["extruded_fraction"] if "extruded_fraction" in ts else solid / max(solid[-1], 1e-300)
    ds, df = np.diff(np.concatenate([[0.0], solid])), np.diff(np.concatenate([[0.0], fluid]))
    with np.errstate(divide="ignore", invalid="ignore"):
        interval = np.where(ds + df > 0, ds / (ds + df), np.nan)
        cumulative = np.where(solid + fluid > 0, solid / (solid + fluid), np.nan)
    phi0 = summary.get("billet_volume_fraction_mapped")
    fig, (a1, a2) = _subplots(1, 2, figsize=(10, 3.8))
    a1.plot(frac, interval, ".", color="0.5", ms=4, label="each interval")
    a1.plot(frac, cumulative, "-", color="C3", label="all extrudate so far")
    if phi0 is not None:
        a1.axhline(phi0, color="k", lw=0.8)
        a1.axhspan(phi0 - 0.01, phi0 + 0.01, color="0.88", zorder=0, label="billet phi_0 +- 0.01")
    a1.set_xlabel("extruded fraction of the billet's solid")
    a1.set_ylabel("extrudate phi = solid / (solid + liquid)")
    a1.legend(fontsize=8)
    a1.set_title("coupled" if summary.get("coupling") else "uncoupled (fluid tracked)")
    a2.plot(ts["time"], ts["billet_volume_fraction_mapped"], color="C0")
    a2.set_xlabel("time [tau]")
    a2.set_ylabel("billet (barrel) mapped phi")
    a2.set_title("the billet")
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.2, top=0.9, wspace=0.3)
    return _save(fig, path)


def plot_extrusion(run_dir, out_dir, summary: dict | None = None,
                   frame: int | None = None) -> list[Path]:
    """Maps, centreline profiles and time series of an extrusion run.

    Parameters
    ----------
    run_dir, out_dir : path
        Run directory and output directory.
    summary : dict, optional
        The run's summary (read if not given).
    frame : int, optional
        Draw the maps of ``fields/fields_NNNN.vtu`` (names ``*_NNNN.png``)
        instead of ``fields/mean.vtu``; profiles and time series are drawn
        only for the mean.

    Returns
    -------
    list of Path
    """
    run_dir, out_dir = Path(run_dir), Path(out_dir)
    summary = summary if summary is not None else read_summary(run_dir)
    if frame is None:
        field_path, suffix = run_dir / "fields" / "mean.vtu", ""
    else:
        if frame < 0:
            raise InputError(f"--frame must be >= 0, got {frame}")
        field_path, suffix = run_dir / "fields" / f"fields_{frame:04d}.vtu", f"_{frame:04d}"
        if not field_path.is_file():
            have = sorted(p.name for p in (run_dir / "fields").glob("fields_*.vtu"))
            listing = f"{have[0]} ... {have[-1]}" if have else "none"
            raise InputError(f"{field_path} not found (frames present: {listing})")
    fields = read_cell_fields(field_path)
    written = []
    if "velocity" in fields.data:
        written.append(velocity_map(fields, summary, out_dir / f"velocity{suffix}.png", frame))
    else:
        _skip("velocity map", f"{field_path.name} has no cell field 'velocity'")
    if fields.scalar("pressure") is not None or fields.scalar("axial_stress") is not None:
        written.append(stress_maps(fields, summary, out_dir / f"stress{suffix}.png", frame))
    else:
        _skip("stress maps", f"{field_path.name} has no cell field 'pressure' or 'axial_stress'")
    if fields.scalar("volume_fraction") is not None:
        written.append(volume_fraction_map(fields, summary,
                                           out_dir / f"volume_fraction{suffix}.png", frame))
    else:
        _skip("volume-fraction map", f"{field_path.name} has no cell field 'volume_fraction'")
    pore = fields.scalar("pore_pressure")
    if summary.get("coupling") and pore is not None:
        written.append(pore_pressure_map(fields, summary,
                                         out_dir / f"pore_pressure{suffix}.png", frame))
    if not written:
        raise InputError(f"{field_path} has none of the cell fields velocity, pressure, "
                         "axial_stress, volume_fraction")
    if frame is not None:
        return written
    if (run_dir / "profiles.csv").is_file():
        written.append(profile_plot(read_columns(run_dir / "profiles.csv", ("x",)), summary,
                                    out_dir / "profiles.png"))
    else:
        _skip("profiles.png", f"no {run_dir / 'profiles.csv'}")
    if (run_dir / "timeseries.csv").is_file():
        ts = read_columns(run_dir / "timeseries.csv", ("time",))
        written.append(timeseries_plot(ts, summary, out_dir / "timeseries.png"))
        if all(k in ts and ts[k].dtype.kind == "f" for k in ("ram_displacement", "ram_pressure")):
            written.append(ram_plot(ts, summary, out_dir / "ram.png"))
        if all(k in ts and ts[k].dtype.kind == "f"
               for k in ("extruded_solid", "extruded_fluid", "billet_volume_fraction_mapped")):
            written.append(migration_plot(ts, summary, out_dir / "migration.png"))
    else:
        _skip("timeseries.png", f"no {run_dir / 'timeseries.csv'}")
    return written
