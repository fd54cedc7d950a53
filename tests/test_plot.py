"""``pastex plot DIR``: PNGs of synthetic rheometer and extrusion run directories.

The extrusion directory holds analytic fields on the real die mesh: a
divergence-free contraction flow (plug flow in barrel and die, stagnant
corners), a linearly falling pressure and a near-uniform volume fraction,
loosely packed in the force drive's insertion box. Cells that saw no particle
have a volume fraction of 0 and NaN elsewhere, as the run writes them.
"""

import csv
import json

import meshio
import numpy as np
import pytest

from pastex.cli import main
from pastex.geometries import square_entry_die_mesh

GEOMETRY = {"barrel_width": 16.0, "barrel_length": 30.0, "die_width": 6.0,
            "die_length": 15.0, "depth": 3.0}
BARREL_VELOCITY = 0.02  # [d/tau]
PRESSURE_INLET = 5.0    # [kn/d]
INSERTION_LENGTH = 0.25 * GEOMETRY["barrel_width"]  # force drive [d]
PHI_INSERTION = 0.2     # volume fraction in the insertion box [-]
AVERAGED_TIME = [50.0, 100.0]  # [tau]
#: the windows extrusion.py averages P over (start after the insertion box or the ram face)
WINDOWS = {"start": [INSERTION_LENGTH, 2 * INSERTION_LENGTH],
           "barrel_end": [GEOMETRY["barrel_length"] - 0.75 * GEOMETRY["barrel_width"],
                          GEOMETRY["barrel_length"] - 0.5 * GEOMETRY["barrel_width"]],
           "die_start": [GEOMETRY["barrel_length"] + 0.5 * GEOMETRY["die_width"],
                         GEOMETRY["barrel_length"] + GEOMETRY["die_width"]]}


def write_csv(path, columns: dict):
    names = list(columns)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*(columns[n] for n in names)):
            w.writerow([f"{v:.10g}" if isinstance(v, float) else v for v in row])


def contraction_flow(x, y, g=GEOMETRY, v0=BARREL_VELOCITY):
    """Velocity of the stream function psi = (Q/2) clip(y / w(x), -1, 1).

    w(x) is the half-width of the flowing core: W0/2 upstream, narrowing
    smoothly to W/2 over the 8 d before the entry, W/2 in the die land; the
    corners outside the core are stagnant. u = dpsi/dy, v = -dpsi/dx.
    """
    half_q = 0.5 * v0 * g["barrel_width"]
    x_e, lc = g["barrel_length"], 8.0
    w_die, w_barrel = 0.5 * g["die_width"], 0.5 * g["barrel_width"]
    s = np.clip((x_e - x) / lc, 0.0, 1.0)
    smooth = s * s * (3.0 - 2.0 * s)
    dsmooth_dx = -6.0 * s * (1.0 - s) / lc
    w = w_die + (w_barrel - w_die) * smooth
    dw = (w_barrel - w_die) * dsmooth_dx
    core = np.abs(y) < w
    u = np.where(core, half_q / w, 0.0)
    v = np.where(core, half_q * y * dw / w**2, 0.0)
    return u, v


def make_extrusion_run(path, drive="force", frames=2, profiles=True, line_block=True):
    """A run directory as ``pastex run`` writes it for the extrusion scene."""
    g = GEOMETRY
    path.mkdir(parents=True)
    mesh = square_entry_die_mesh(g["barrel_width"], g["barrel_length"], g["die_width"],
                                 g["die_length"], 1.0)
    quads = mesh.cells_dict["quad"]
    centre = mesh.points[quads].mean(axis=1)
    x, y = centre[:, 0], centre[:, 1]
    x_end = g["barrel_length"] + g["die_length"]

    def fields(t):
        u, v = contraction_flow(x, y)
        velocity = np.stack([u, v, np.zeros_like(u)], axis=1) * (1.0 + 0.1 * t)
        pressure = PRESSURE_INLET * (x_end - x) / x_end
        phi = 0.55 + 0.02 * np.cos(2 * np.pi * y / g["barrel_width"]) + 0.005 * t
        if drive == "force":
            phi[x < INSERTION_LENGTH] = PHI_INSERTION
        # the outermost corner cells saw no particles: phi 0, the rest NaN (_Binner.fields)
        empty = (x > g["barrel_length"] - 2) & (np.abs(y) > 0.5 * g["barrel_width"] - 2)
        data = {"volume_fraction": phi, "velocity": velocity,
                "speed": np.linalg.norm(velocity, axis=1), "pressure": pressure,
                "axial_stress": 1.2 * pressure, "contact_pressure": 0.8 * pressure,
                "hydrodynamic_pressure": 0.2 * pressure, "shear_stress": 0.05 * y * pressure}
        for a in data.values():
            a[empty] = np.nan
        phi[empty] = 0.0
        return data

    def write(name, t):
        data = fields(t)
        if line_block:
            n_lines = len(mesh.cells_dict["line"])
            cells = [("quad", quads), ("line", mesh.cells_dict["line"])]
            cell_data = {k: [a, np.full((n_lines,) + a.shape[1:], np.nan)]
                         for k, a in data.items()}
        else:
            cells, cell_data = [("quad", quads)], {k: [a] for k, a in data.items()}
        meshio.Mesh(mesh.points, cells, cell_data=cell_data).write(path / "fields" / name)

    (path / "fields").mkdir()
    write("mean.vtu", 0.0)
    for k in range(frames):
        write(f"fields_{k:04d}.vtu", float(k))
    v_die = BARREL_VELOCITY * g["barrel_width"] / g["die_width"]
    summary = {"scene": "extrusion", "drive": drive, **g,
               "barrel_velocity": BARREL_VELOCITY, "die_velocity": v_die,
               "pressure_drop_total": PRESSURE_INLET, "pressure_drop_barrel": 0.4,
               "pressure_drop_entry": 3.5, "pressure_drop_die": 1.1, "steady": True,
               "mean_volume_fraction": 0.55, "extrudate_volume_fraction": 0.54,
               "extrudate_flow_rate": 0.3, "averaged_time": AVERAGED_TIME,
               "pressure_drop_windows": WINDOWS}
    if drive == "force":
        summary["insertion_box"] = [0.0, INSERTION_LENGTH]
        summary["drive_force"] = 0.01
    else:
        summary["pressure_drop_windows"] = {**WINDOWS, "start": [2.5, 6.5]}
    (path / "summary.json").write_text(json.dumps(summary, indent=2))
    if profiles:
        xp = np.arange(0.5, x_end, 1.0)
        pp = PRESSURE_INLET * (x_end - xp) / x_end
        write_csv(path / "profiles.csv", {
            "x": xp, "pressure": pp, "axial_stress": 1.2 * pp,
            "volume_fraction": np.full(xp.size, 0.55),
            "velocity_x": contraction_flow(xp, np.zeros_like(xp))[0]})
    t = np.linspace(0.0, 100.0, 51)
    ts = {"time": t, "particles": 500 + 300 * (1 - np.exp(-t / 20)),
          "flow_rate": 0.3 * (1 - np.exp(-t / 20)),
          "drive_force": np.full(t.size, 0.01), "pressure_drop_total": PRESSURE_INLET
          * (1 - np.exp(-t / 15))}
    if drive == "ram":
        ts["ram_displacement"] = BARREL_VELOCITY * t
        ts["ram_force"] = 40.0 * (1 - np.exp(-t / 10))
        ts["ram_pressure"] = ts["ram_force"] / (g["barrel_width"] * g["depth"])
    write_csv(path / "timeseries.csv", ts)
    return path


def make_rheometer_run(path, protocol="steady"):
    """A rheometer run directory with smooth synthetic stresses."""
    path.mkdir(parents=True)
    rate = 0.1
    cols = {k: [] for k in ("phase", "strain", "phase_strain", "time", "shear_rate")}
    parts = {}

    def add(phase, strains, signed_rate, strain0, t0, tau_c, tau_h):
        for i, g in enumerate(strains):
            cols["phase"].append(phase)
            cols["phase_strain"].append(float(g))
            cols["strain"].append(float(strain0 + np.sign(signed_rate) * g))
            cols["time"].append(float(t0 + g / rate))
            cols["shear_rate"].append(float(signed_rate))
            for key, value in (("contact", tau_c[i]), ("hydrodynamic", tau_h[i]),
                               ("kinetic", 1e-4 * tau_h[i])):
                parts.setdefault(f"{key}_shear_stress", []).append(float(value))
                parts.setdefault(f"{key}_pressure", []).append(float(1.3 * abs(value)))

    g = np.linspace(0.01, 3.0, 300)
    tau_c, tau_h = 6.0 * (1 - np.exp(-g / 0.3)), np.full(g.size, 4.0)
    add("shear" if protocol == "steady" else "forward", g, rate, 0.0, 0.0, tau_c, tau_h)
    if protocol == "reversal":
        gr = np.geomspace(1e-5, 2.0, 40)
        bump = 1.0 + 0.5 * np.exp(-np.log(gr / 1e-3) ** 2)
        add("reverse", gr, -rate, 3.0, 3.0 / rate, -6.0 * (1 - np.exp(-gr / 0.5)) + 6.0
            * np.exp(-gr / 0.05), -4.0 * bump)
    cols.update(parts)
    cols["shear_stress"] = [c + h + k for c, h, k in zip(parts["contact_shear_stress"],
                                                         parts["hydrodynamic_shear_stress"],
                                                         parts["kinetic_shear_stress"])]
    cols["pressure"] = [c + h for c, h in zip(parts["contact_pressure"],
                                              parts["hydrodynamic_pressure"])]
    cols["relative_viscosity"] = [s / rate for s in cols["shear_stress"]]
    write_csv(path / "timeseries.csv", cols)
    summary = {"scene": "rheometer", "protocol": protocol, "volume_fraction": 0.55,
               "shear_rate": rate, "relative_viscosity": 100.0, "shear_stress": 10.0,
               "contact_shear_stress": 6.0, "hydrodynamic_shear_stress": 4.0,
               "averaged_strain": [1.5, 3.0]}
    if protocol == "reversal":
        summary.update(reversal_hydrodynamic_peak_ratio=1.5,
                       reversal_hydrodynamic_peak_strain=1e-3)
    (path / "summary.json").write_text(json.dumps(summary))
    return path


def assert_real_image(path, min_bytes=15_000):
    """A PNG matplotlib reads back, of some size and more than a few colours."""
    import matplotlib.pyplot as plt

    assert path.is_file(), path
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size > min_bytes, (path, path.stat().st_size)
    img = plt.imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300
    rgb = np.round(255 * img[..., :3]).astype(np.int32).reshape(-1, 3)
    colours = np.unique(rgb[:, 0] << 16 | rgb[:, 1] << 8 | rgb[:, 2])
    assert len(colours) > 50, (path, len(colours))


def run_cli(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


EXTRUSION_PNGS = ("velocity.png", "stress.png", "volume_fraction.png", "profiles.png",
                  "timeseries.png")


def test_extrusion_force_drive(tmp_path, capsys):
    run = make_extrusion_run(tmp_path / "run")
    code, out, err = run_cli(["plot", str(run)], capsys)
    assert code == 0, err
    written = [line for line in out.splitlines() if line.strip()]
    assert sorted(written) == sorted(str(run / "plots" / n) for n in EXTRUSION_PNGS)
    for name in EXTRUSION_PNGS:
        assert_real_image(run / "plots" / name)
    assert not (run / "plots" / "ram.png").exists()
    # the library entry point case scripts call: same files, in order
    from pastex.plots import plot_run

    paths = plot_run(run, out_dir=tmp_path / "p")
    assert [p.name for p in paths] == list(EXTRUSION_PNGS)
    assert all(p.parent == tmp_path / "p" for p in paths)


def test_extrusion_ram_drive_and_out_dir(tmp_path, capsys):
    run = make_extrusion_run(tmp_path / "run", drive="ram", line_block=False)
    out_dir = tmp_path / "elsewhere" / "pngs"
    code, out, err = run_cli(["plot", str(run), "--out", str(out_dir)], capsys)
    assert code == 0, err
    for name in EXTRUSION_PNGS + ("ram.png",):
        assert_real_image(out_dir / name)
    assert not (run / "plots").exists()


def test_extrusion_frame(tmp_path, capsys):
    run = make_extrusion_run(tmp_path / "run")
    code, out, err = run_cli(["plot", str(run), "--frame", "1"], capsys)
    assert code == 0, err
    names = sorted(p.name for p in (run / "plots").iterdir())
    assert names == ["stress_0001.png", "velocity_0001.png", "volume_fraction_0001.png"]
    for name in names:
        assert_real_image(run / "plots" / name)
    code, out, err = run_cli(["plot", str(run), "--frame", "7"], capsys)
    assert code == 2
    assert "fields_0007.vtu" in err and "fields_0000.vtu ... fields_0001.vtu" in err


def test_extrusion_without_profiles_skips_that_plot(tmp_path, capsys):
    run = make_extrusion_run(tmp_path / "run", profiles=False)
    code, out, err = run_cli(["plot", str(run)], capsys)
    assert code == 0, err
    assert "profiles.csv" in err and "skipped" in err
    assert not (run / "plots" / "profiles.png").exists()
    assert_real_image(run / "plots" / "velocity.png")


def test_velocity_grid_follows_die_outline(tmp_path):
    """Interpolated plug velocities are right, and nothing leaks outside the die."""
    from pastex.plots import read_cell_fields, velocity_on_grid

    run = make_extrusion_run(tmp_path / "run", frames=0)
    x, y, u, v = velocity_on_grid(read_cell_fields(run / "fields" / "mean.vtu"), spacing=0.5)
    gx, gy = np.meshgrid(x, y)
    g = GEOMETRY
    x_e = g["barrel_length"]
    outside = (gx > x_e + 1e-9) & (np.abs(gy) > 0.5 * g["die_width"] + 1e-9)
    assert outside.any() and u.mask[outside].all()
    die_core = (gx > x_e + 3) & (gx < x_e + g["die_length"] - 1) & (np.abs(gy) < 2)
    v_die = BARREL_VELOCITY * g["barrel_width"] / g["die_width"]
    assert not u.mask[die_core].any()
    np.testing.assert_allclose(u[die_core], v_die, rtol=1e-9)
    np.testing.assert_allclose(v[die_core], 0.0, atol=1e-12)
    barrel_core = (gx > 2) & (gx < x_e - 10) & (np.abs(gy) < 6)
    np.testing.assert_allclose(u[barrel_core], BARREL_VELOCITY, rtol=1e-9)
    # the empty corner cells (NaN) are masked, not extrapolated
    corner = (gx > x_e - 1.5) & (gx < x_e) & (np.abs(gy) > 0.5 * g["barrel_width"] - 1.5)
    assert corner.any() and u.mask[corner].all()


@pytest.mark.parametrize("protocol, pngs", [("steady", ["stress.png"]),
                                            ("reversal", ["stress.png", "reversal.png"])])
def test_rheometer(tmp_path, capsys, protocol, pngs):
    run = make_rheometer_run(tmp_path / "run", protocol)
    code, out, err = run_cli(["plot", str(run)], capsys)
    assert code == 0, err
    assert out.split() == [str(run / "plots" / n) for n in pngs]
    for name in pngs:
        assert_real_image(run / "plots" / name)


def test_missing_summary_exits_2(tmp_path, capsys):
    (tmp_path / "not_a_run").mkdir()
    code, out, err = run_cli(["plot", str(tmp_path / "not_a_run")], capsys)
    assert code == 2
    assert "summary.json" in err and "Traceback" not in err
    code, out, err = run_cli(["plot", str(tmp_path / "missing")], capsys)
    assert code == 2 and "does not exist" in err
    rheometer = make_rheometer_run(tmp_path / "rheo")
    code, out, err = run_cli(["plot", str(rheometer), "--frame", "0"], capsys)
    assert code == 2 and "--frame" in err


@pytest.mark.parametrize("damage, expected", [
    ("no_field_file", "mean.vtu"),
    ("no_column", "'hydrodynamic_shear_stress'"),
    ("bad_scene", "'scene'"),
    ("bad_json", "not valid JSON"),
])
def test_bad_input_names_the_problem(tmp_path, capsys, damage, expected):
    if damage == "no_field_file":
        run = make_extrusion_run(tmp_path / "run", frames=0)
        (run / "fields" / "mean.vtu").unlink()
    else:
        run = make_rheometer_run(tmp_path / "run")
    if damage == "no_column":
        rows = list(csv.reader(open(run / "timeseries.csv")))
        drop = rows[0].index("hydrodynamic_shear_stress")
        write_csv(run / "timeseries.csv", {name: [r[i] for r in rows[1:]]
                                           for i, name in enumerate(rows[0]) if i != drop})
    elif damage == "bad_scene":
        (run / "summary.json").write_text(json.dumps({"scene": "silo"}))
    elif damage == "bad_json":
        (run / "summary.json").write_text("{not json")
    code, out, err = run_cli(["plot", str(run)], capsys)
    assert code == 2, err
    assert expected in err
    assert "Traceback" not in err


def test_mixed_quad_and_triangle_cells():
    """A quad and a triangle side by side: polygons, triangles and outline agree."""
    from pastex.plots import CellFields

    points = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [2, 0]], float)
    fields = CellFields(points=points, cells=[np.array([[0, 1, 2, 3]]), np.array([[1, 4, 2]])],
                        data={"pressure": np.array([1.0, 2.0])})
    polys = fields.polygons()
    assert polys.shape == (2, 4, 2)
    np.testing.assert_array_equal(polys[1, 3], polys[1, 2])  # triangle padded
    assert len(fields.triangles()) == 3
    np.testing.assert_array_equal(fields.triangle_cell(), [0, 0, 1])
    assert len(fields.outline()) == 5  # the shared edge 1-2 is interior
    assert fields.bounds() == (0.0, 2.0, 0.0, 1.0)
    np.testing.assert_array_equal(fields.scalar("pressure"), [1.0, 2.0])
    assert fields.scalar("speed") is None


# ---------------------------------------------------------------------------
# what the figures show (issue 13, item 5): checked on the figures themselves


def _x_span(patch):
    """(xmin, xmax) of a patch in its x coordinate (data x for axvspan)."""
    verts = patch.get_patch_transform().transform(patch.get_path().vertices)
    return float(verts[:, 0].min()), float(verts[:, 0].max())


def _spans(ax):
    return [_x_span(p) for p in ax.patches]


def _hlines(ax):
    """(y, xmin, xmax) of every horizontal segment drawn with hlines."""
    out = []
    for coll in ax.collections:
        for seg in getattr(coll, "get_segments", lambda: [])():
            seg = np.asarray(seg)
            if len(seg) == 2 and seg[0, 1] == seg[1, 1]:
                out.append((float(seg[0, 1]), float(seg[:, 0].min()), float(seg[:, 0].max())))
    return out


def _legend_labels(ax):
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend is not None else []


def _load(run):
    from pastex.plots import read_cell_fields, read_columns, read_summary

    return (read_summary(run), read_cell_fields(run / "fields" / "mean.vtu"),
            read_columns(run / "timeseries.csv", ("time",)),
            read_columns(run / "profiles.csv", ("x",)))


def test_timeseries_shades_the_averaging_window(tmp_path):
    from pastex.plots import timeseries_figure

    summary, _, ts, _ = _load(make_extrusion_run(tmp_path / "run", frames=0))
    fig = timeseries_figure(ts, summary)
    axes = fig.axes
    assert len(axes) == 4
    for ax in axes:
        assert any(np.allclose(span, AVERAGED_TIME) for span in _spans(ax)), ax.get_ylabel()
    # the summary's averages over the window: flow rate, drive force, total drop
    levels = {ax.get_ylabel(): _hlines(ax) for ax in axes}
    assert levels["particles [-]"] == []
    for label, value in (("flow rate", 0.3), ("drive force", 0.01),
                         ("\u0394P total", PRESSURE_INLET)):
        (line,) = [v for k, v in levels.items() if k.startswith(label)][0]
        np.testing.assert_allclose(line, (value, *AVERAGED_TIME))
    labels = _legend_labels(axes[0])
    assert any(lab.startswith("averaging window, t = 50-100") for lab in labels), labels
    assert not any("standard error" in lab for lab in labels)
    # with the summary's standard error, a band of +- it about the total drop's line
    fig = timeseries_figure(ts, {**summary, "pressure_drop_total_stderr": 0.05})
    drop = [ax for ax in fig.axes if ax.get_ylabel().startswith("\u0394P total")][0]
    bands = [c.get_paths()[0].vertices for c in drop.collections
             if not hasattr(c, "get_segments") and c.get_paths()]
    assert len(bands) == 1
    np.testing.assert_allclose([bands[0][:, 1].min(), bands[0][:, 1].max()],
                               [PRESSURE_INLET - 0.05, PRESSURE_INLET + 0.05])
    np.testing.assert_allclose([bands[0][:, 0].min(), bands[0][:, 0].max()], AVERAGED_TIME)
    assert any("standard error" in lab for lab in _legend_labels(fig.axes[0]))
    # a summary without the window (an older run) shades nothing
    del summary["averaged_time"]
    fig = timeseries_figure(ts, summary)
    assert all(_spans(ax) == [] and _hlines(ax) == [] for ax in fig.axes)


def test_profiles_mark_the_pressure_drop_windows(tmp_path):
    from pastex.plots import PRESSURE_WINDOWS, profile_figure

    summary, _, _, profiles = _load(make_extrusion_run(tmp_path / "run", frames=0))
    fig = profile_figure(profiles, summary)
    stress = fig.axes[0]
    spans = _spans(stress)
    for key, _ in PRESSURE_WINDOWS:
        assert any(np.allclose(span, WINDOWS[key]) for span in spans), key
    # the insertion box is marked too (hatched, on every panel)
    for ax in fig.axes:
        assert any(np.allclose(span, [0.0, INSERTION_LENGTH]) for span in _spans(ax))
    # the bars sit at the window means the drops imply: P_start = total,
    # P_end = total - barrel, P_die = die
    expected = {"start": PRESSURE_INLET, "barrel_end": PRESSURE_INLET - 0.4, "die_start": 1.1}
    bars = _hlines(stress)
    for key, level in expected.items():
        assert any(np.allclose(bar, (level, *WINDOWS[key])) for bar in bars), (key, bars)
    names = {t.get_text() for t in stress.texts}
    assert {"P_start", "P_end", "P_die"} <= names
    labels = _legend_labels(stress)
    assert "windows of the pressure drops" in labels and "insertion box (driven)" in labels
    box = [t.get_text() for t in stress.texts if t.get_text().startswith("pressure drops")]
    assert box and "\u0394P barrel = P_start - P_end = 0.4" in box[0]


def test_pressure_drop_windows_are_the_cells_the_drops_average(tmp_path):
    """The windows the summary reports select exactly the cells pressure_drops averages."""
    from pastex.scenes import extrusion, load_case

    case = load_case(data={"scene": "extrusion", "die": {"preset": "small"},
                           "drive": {"kind": "force", "force": 1.0}})[1]
    run = extrusion.ExtrusionRun(case, tmp_path / "never_written")
    run._regions()
    x_start = run._x_start(0.0)
    windows = run.pressure_drop_windows(x_start)
    assert run.reg_barrel_end.any() and run.reg_die_start.any()
    np.testing.assert_array_equal(run.xband(*windows["barrel_end"]), run.reg_barrel_end)
    np.testing.assert_array_equal(run.xband(*windows["die_start"]), run.reg_die_start)
    # a pressure that is a different constant in each window gives drops of those constants
    x = run.locator.centers[:, 0]
    pressure = np.full(len(x), 100.0)
    for value, key in ((7.0, "start"), (5.0, "barrel_end"), (2.0, "die_start")):
        pressure[run.xband(*windows[key])] = value
    fields = {k: pressure for k in ("pressure", "axial_stress", "particle_pressure",
                                    "pore_pressure")}
    drops = run.pressure_drops(fields, x_start)
    assert (drops["pressure_drop_total"], drops["pressure_drop_barrel"],
            drops["pressure_drop_entry"], drops["pressure_drop_die"]) == (7.0, 2.0, 3.0, 2.0)
    assert windows["start"][0] == case.insertion_length


@pytest.mark.parametrize("figure", ["velocity_figure", "stress_figure",
                                    "volume_fraction_figure"])
def test_empty_cells_are_grey(tmp_path, figure):
    """Cells without particles are grey in every map, the volume fraction's (0, not NaN) too."""
    import matplotlib.colors

    from pastex import plots

    summary, fields, _, _ = _load(make_extrusion_run(tmp_path / "run", frames=0))
    empty = fields.empty_cells()
    assert 0 < empty.sum() < 0.1 * fields.n_cells
    assert np.all(fields.scalar("volume_fraction")[empty] == 0.0)
    fig = getattr(plots, figure)(fields, summary)
    maps = [ax for ax in fig.axes if ax.get_aspect() == 1.0]
    assert maps
    grey = matplotlib.colors.to_rgba(plots.EMPTY_GREY)
    for ax in maps:
        cells = ax.collections[0]
        cells.update_scalarmappable()
        colours = cells.get_facecolor()
        assert len(colours) == fields.n_cells
        is_grey = np.all(np.isclose(colours, grey), axis=1)
        np.testing.assert_array_equal(is_grey, empty)
    titles = [ax.get_title() for ax in fig.axes]
    if fig._suptitle is not None:  # the stress maps' title is the figure's
        titles.append(fig._suptitle.get_text())
    assert any(f"grey: no particles ({int(empty.sum())} cells)" in t for t in titles)


def test_colour_scale_leaves_out_the_insertion_box(tmp_path):
    from pastex.plots import map_limits, volume_fraction_figure

    summary, fields, _, _ = _load(make_extrusion_run(tmp_path / "run", frames=0))
    phi = fields.scalar("volume_fraction")
    low, high = map_limits(fields, phi, summary)
    assert 0.5 < low < high < 0.6, (low, high)
    # without the box in the summary its loose cells set the lower end
    older = {k: v for k, v in summary.items() if k != "insertion_box"}
    assert map_limits(fields, phi, older)[0] == pytest.approx(PHI_INSERTION)
    fig = volume_fraction_figure(fields, summary)
    ax = fig.axes[0]
    assert ax.collections[0].get_clim() == (low, high)
    # the box is outlined, and the colour bar's arrow says some cells lie below
    (box,) = [p for p in ax.patches if p.get_label() == "insertion box"]
    np.testing.assert_allclose(_x_span(box), [0.0, INSERTION_LENGTH])
    assert ax.collections[0].colorbar_.extend == "min"


def _bb_result():
    from pathlib import Path

    from pastex.bb import fit, read_csv

    csv_path = Path(__file__).resolve().parents[1] / "examples" / "bb_synthetic.csv"
    return fit(read_csv(csv_path, geometry="planar"), model=6, bootstrap=0)


def test_readable_units():
    from pastex.bb.plots import readable_unit

    assert readable_unit("pressure", np.array([1e6, 2.2e7]), "Pa", 1.0) == ("MPa", 1e6)
    assert readable_unit("pressure", np.array([300.0, 900.0]), "Pa", 1.0) == ("Pa", 1.0)
    assert readable_unit("pressure", np.array([2e6, 5e6]), "bar", 1e5) == ("bar", 1e5)
    assert readable_unit("pressure", np.array([2e12]), "kPa", 1e3) == ("GPa", 1e9)
    assert readable_unit("pressure", np.array([0.002, 0.5]), "-", 1.0) == ("-", 1.0)
    assert readable_unit("length", np.array([0.002, 0.032]), "m", 1.0) == ("mm", 1e-3)
    assert readable_unit("length", np.array([2e-3, 32e-3]), "mm", 1e-3) == ("mm", 1e-3)


def test_bagley_plot_one_colour_per_die_and_readable_pressures():
    from pastex.bb.plots import _dies, bagley_figure

    result = _bb_result()
    data = result.data
    fig = bagley_figure(result)
    ax = fig.axes[0]
    assert ax.get_ylabel() == "P [MPa]"
    assert max(ax.get_yticks()) < 1000
    dies = _dies(data)
    colour_of_die = {}
    points = 0
    for line in ax.lines:
        if line.get_linestyle() != "None":
            continue
        for xv, yv in zip(line.get_xdata(), line.get_ydata()):
            row = np.flatnonzero(np.isclose(data.bagley_x, xv)
                                 & np.isclose(data.pressure / 1e6, yv))
            assert row.size >= 1
            colour_of_die.setdefault(int(dies[row[0]]), set()).add(line.get_color())
            points += 1
    assert points == len(data.pressure)
    n_dies = dies.max() + 1
    assert n_dies == 8 and len(colour_of_die) == n_dies
    assert all(len(c) == 1 for c in colour_of_die.values())
    assert len({c.pop() for c in colour_of_die.values()}) == n_dies
    labels = _legend_labels(ax)
    assert "W = 2 mm, L = 4 mm" in labels and "V = 0.001 m/s" in labels
    assert {"one-stage fit", "Bagley line (stage 1)"} <= set(labels)


def test_residual_plot_has_a_legend_of_the_dies():
    from pastex.bb.plots import die_styles, residual_figure

    result = _bb_result()
    _, colours, labels, _ = die_styles(result.data)
    fig = residual_figure(result)
    legend = _legend_labels(fig.axes[1])
    assert legend[:len(labels)] == labels and len(set(labels)) == 8
    assert legend[-1].startswith("\u00b12 s")
    assert fig.axes[1].get_xlabel() == "fitted P [MPa]"
