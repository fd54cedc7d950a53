"""A short coupled ram extrusion through a W = 12 d die (CI-sized)."""

import csv
import json
import math
from pathlib import Path

import meshio
import numpy as np
import pytest

from pastex.case import derived_case
from pastex.cli import main
from pastex.coupling.section import SOLVE_ONLY_KEYS

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "coupled_small_die.toml"
CASE = derived_case(EXAMPLE, seed=2, drive={"ram_stroke": 2.5}, run={"field_frames": 2},
                    coupling={"interval": 10})


@pytest.fixture(scope="module")
def coupled(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("coupled")
    case = tmp / "case.toml"
    case.write_text(CASE)
    out = tmp / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    return out


def test_fluid_balance_closes_every_coupling_step(coupled):
    rows = list(csv.DictReader(open(coupled / "coupling.csv")))
    assert len(rows) > 100
    err = [abs(float(r["balance_error_relative"])) for r in rows]
    assert max(err) < 1e-6
    s = json.loads((coupled / "summary.json").read_text())
    assert s["coupling"] is True and s["fluid_balance_error_max_relative"] < 1e-6
    # the ram sweeps pore volume: fluid leaves through the die exit
    assert s["fluid_out_total"] > 0 and s["solid_out_total"] > 0
    assert 0.3 < s["extrudate_volume_fraction_outlet"] < 0.75


def test_total_stress_and_ram_force_include_the_pore_pressure(coupled):
    s = json.loads((coupled / "summary.json").read_text())
    assert s["ram_force"] == pytest.approx(s["ram_force_particle"] + s["ram_force_pore"],
                                           rel=1e-9)
    assert s["pressure_drop_total"] == pytest.approx(
        s["particle_pressure_drop_total"] + s["pore_pressure_drop_total"], rel=1e-9)
    # an impermeable ram on a nearly undrained billet: the fluid carries load
    assert s["ram_force_pore"] > 0
    ts = list(csv.DictReader(open(coupled / "timeseries.csv")))
    assert {"ram_force_particle", "ram_force_pore", "pore_fluid_out_outlet",
            "pore_cumulative_balance_error", "pore_solver_iterations",
            "pore_max_div_us", "pore_drag_x"} <= set(ts[0])


def test_fields_stay_below_one_and_carry_the_pore_pressure(coupled):
    m = meshio.read(coupled / "fields" / "mean.vtu")
    phi = m.cell_data["volume_fraction"][0]
    assert np.nanmax(phi) < 0.8
    assert "pore_pressure" in m.cell_data and "particle_pressure" in m.cell_data
    p = meshio.read(coupled / "fields" / "pore_pressure.vtu")
    assert np.all(np.isfinite(p.cell_data["pore_pressure"][0]))


def test_paraview_collections_list_each_frame_at_its_time(coupled):
    # fields/*.pvd: ParaView plays the frames at their simulated times, which
    # are the ends of output intervals (rows of the time series)
    import xml.etree.ElementTree as ET

    times = [float(r["time"]) for r in csv.DictReader(open(coupled / "timeseries.csv"))]
    for kind in ("fields", "pore_pressure"):
        root = ET.parse(coupled / "fields" / f"{kind}.pvd").getroot()
        sets = root.find("Collection").findall("DataSet")
        assert root.get("type") == "Collection" and len(sets) == 2
        t = [float(d.get("timestep")) for d in sets]
        assert t == sorted(t) and t[0] < t[1]
        for d, ti in zip(sets, t):
            assert (coupled / "fields" / d.get("file")).is_file()
            assert min(abs(ti - tr) for tr in times) < 1e-6 * max(times)


def test_plot_draws_pore_pressure_and_ram_parts(coupled, tmp_path):
    assert main(["plot", str(coupled), "--out", str(tmp_path)]) == 0
    names = {p.name for p in tmp_path.iterdir()}
    assert {"pore_pressure.png", "volume_fraction.png", "ram.png"} <= names


# a drained paste flows at once under the body force (insertions start early)
FORCE_CASE = derived_case(EXAMPLE, seed=4, drive={"kind": "force", "force": 1.0},
                          run={"duration": 10.0, "intervals": 10, "field_frames": 1},
                          coupling={"permeability_scale": 100.0})


@pytest.fixture(scope="module")
def force_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("force")
    case = tmp / "force.toml"
    case.write_text(FORCE_CASE)
    out = tmp / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    return out


def test_force_drive_feeds_paste_with_its_liquid_through_the_feed_face(force_run):
    out = force_run
    s = json.loads((out / "summary.json").read_text())
    rows = list(csv.DictReader(open(out / "coupling.csv")))
    assert max(abs(float(r["balance_error_relative"])) for r in rows) < 1e-6
    inserted = sum(int(r["inserted"]) for r in csv.DictReader(open(out / "timeseries.csv")))
    assert inserted > 0
    # the feed face: the first cell face a kernel half-width past the insertion
    # box (a refill's paste lies wholly behind it); 2 d cells on this die
    box_end, b = s["insertion_box"][1], 0.5 * s["kernel_width"]
    assert box_end + b <= s["feed_face_x"] < box_end + b + 2.0
    # the paste crossing it brings its liquid at its composition there: as
    # dense as the fill (0.58) or denser, below random close packing (0.647)
    fed = s["solid_fed_total"]
    assert fed == pytest.approx(sum(float(r["solid_in"]) for r in rows), rel=1e-9)
    phi_in = fed / (fed + s["fluid_injected_total"])
    assert 0.57 < phi_in < 0.647
    # volumes: initial + fed = remaining + extruded, solid to round-off and
    # liquid to the solver's tolerance, with the liquid the drained feed face
    # passed by Darcy flow (out: back into the feed; < 0: drawn from it)
    assert s["solid_initial"] + fed == pytest.approx(
        s["solid_remaining"] + s["extruded_solid"], rel=1e-9)
    back = s["fluid_out_feed_total"]
    assert abs(s["fluid_initial"] + s["fluid_injected_total"] - back - s["fluid_remaining"]
               - s["extruded_fluid"]) < 1e-8 * s["fluid_initial"]


def test_the_uncoupled_force_drive_tracks_its_fed_fluid(tmp_path):
    # the baseline with its implicit fluid tracked takes the same feed face:
    # the solid accounts close with the solid fed, the liquid only moves with
    # the solid (no Darcy flow, none through the feed face), and the gap in
    # the liquid's is what the baseline creates or destroys
    case = tmp_path / "case.toml"
    case.write_text(derived_case(EXAMPLE, seed=4, drive={"kind": "force", "force": 1.0},
                                 run={"duration": 6.0, "intervals": 8, "field_frames": 0},
                                 coupling={"enabled": False, "track_fluid": True}))
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["coupling"] is False and s["fluid_tracked"] is True
    fed = s["solid_fed_total"]
    assert fed > 0 and s["feed_face_x"] > s["insertion_box"][1]
    assert s["solid_initial"] + fed == pytest.approx(
        s["solid_remaining"] + s["extruded_solid"], rel=1e-9)
    assert s["fluid_out_feed_total"] == 0.0
    gap = (s["fluid_remaining"] + s["extruded_fluid"] - s["fluid_initial"]
           - s["fluid_injected_total"])
    assert gap == pytest.approx(s["fluid_created_total"], rel=1e-6, abs=1e-9 * s["fluid_initial"])


def test_a_feed_face_with_no_barrel_left_is_refused_by_key(tmp_path):
    # 4 d cells: the face a 4 d half-width past an 8.5 d box lands at x = 20,
    # within two cells of the die entry at 24: exit 2 naming the key, no DIR
    case = tmp_path / "case.toml"
    case.write_text(derived_case(EXAMPLE, drive={"kind": "force", "insertion_length": 8.5},
                                 coupling={"cell_size": 4.0}))
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 2
    assert not out.exists()
    import tomllib

    from pastex.errors import InputError
    from pastex.scenes import load_case

    with pytest.raises(InputError, match="drive.insertion_length = 8.5 d: the coupled force"):
        load_case(data=tomllib.loads(case.read_text()))


def test_a_coupled_force_drive_is_not_warned_about():
    import tomllib

    from pastex.api import advise

    assert not [w for w in advise(tomllib.loads(FORCE_CASE))["warnings"]
                if "force drive" in w]


def test_the_force_drives_migration_length_starts_at_its_feed_face(force_run):
    import tomllib

    from pastex.api import advise

    # the pressure domain, and the paste the liquid drains along, starts at
    # the feed face, not the back wall behind the insertion box; advise says
    # the same before the run
    s = json.loads((force_run / "summary.json").read_text())
    assert s["migration_length"] == pytest.approx(s["barrel_length"] - s["feed_face_x"],
                                                  rel=1e-12)
    assert advise(tomllib.loads(FORCE_CASE))["migration_length_estimate"] == pytest.approx(
        s["migration_length"], rel=1e-12)


def test_a_refill_does_not_kick_the_pore_pressure(force_run):
    # the coupling steps that follow a refill (the first after each interval
    # with inserted paste) see a pore pressure within 10x the largest of the
    # other steps (it was 330-1660 against ~0.7 when a refill put its paste
    # and liquid into full pores: docs/coupling.md, "Force drive: the feed face")
    rows = list(csv.DictReader(open(force_run / "coupling.csv")))
    t = np.array([float(r["time"]) for r in rows])
    p = np.array([float(r["pore_pressure_max"]) for r in rows])
    refilled = [float(r["time"]) for r in csv.DictReader(open(force_run / "timeseries.csv"))
                if int(r["inserted"]) > 0]
    after = np.searchsorted(t, np.array(refilled) + 1e-9)
    after = after[after < len(t)]
    refill = np.zeros(len(t), bool)
    refill[after] = True
    assert refill.sum() >= 8 and (~refill).any()
    assert p[refill].max() < 10.0 * np.abs(p[~refill]).max()
    # and no solid appears in the domain at a refill: the step after one takes
    # in no more solid than the steps around it
    solid_in = np.array([float(r["solid_in"]) for r in rows])
    assert solid_in[refill].max() < 3.0 * np.percentile(solid_in, 99)


def test_summary_reports_the_migration_number(coupled):
    # Pi = k P / (mu V L) with k = Kozeny-Carman at the mapped billet phi,
    # P the ram pressure, V the ram velocity, L the billet's length
    import tomllib

    from pastex.coupling.coupler import paste_sauter_diameter
    from pastex.scenes import load_case
    from pastex.solvers.permeability import KozenyCarman

    paste = load_case(data=tomllib.loads(CASE))[1].paste
    s = json.loads((coupled / "summary.json").read_text())
    d_s = paste_sauter_diameter(paste.diameters, paste.small_share, paste.basis)
    k = float(KozenyCarman(d_s)(np.array([s["billet_volume_fraction_mapped"]]))[0])
    assert s["migration_permeability"] == pytest.approx(k, rel=1e-12)
    assert s["migration_pressure"] == s["ram_pressure"]
    assert s["migration_velocity"] == 0.2 and s["migration_viscosity"] == 0.05
    # the billet: from the compacted ram face (back_wall_x) to the die entry
    # at x = barrel_length
    assert s["migration_length"] == pytest.approx(s["barrel_length"] - s["back_wall_x"],
                                                  rel=1e-12)
    assert s["migration_number"] == pytest.approx(
        k * s["ram_pressure"] / (0.05 * 0.2 * s["migration_length"]), rel=1e-12)
    # advise computes Pi before the run along the same length
    from pastex.api import advise

    assert advise(tomllib.loads(CASE))["migration_length_estimate"] == pytest.approx(
        s["migration_length"], rel=1e-12)


def _volumes(s):
    return (s["solid_initial"], s["solid_remaining"], s["extruded_solid"],
            s["fluid_initial"], s["fluid_remaining"], s["extruded_fluid"])


def test_solid_and_fluid_volumes_are_conserved_over_the_run(coupled):
    # extruded + remaining = initial: solid to round-off, fluid to the
    # solver's tolerance (the ram is impermeable: all fluid leaves through
    # the die exit); the particles themselves are counted exactly
    s = json.loads((coupled / "summary.json").read_text())
    solid0, solid1, solid_out, fluid0, fluid1, fluid_out = _volumes(s)
    assert solid_out > 0.05 * solid0 and fluid_out > 0
    assert solid1 + solid_out == pytest.approx(solid0, rel=1e-12)
    assert abs(fluid1 + fluid_out - fluid0) < 1e-8 * fluid0
    assert fluid_out == pytest.approx(s["fluid_out_total"], rel=1e-12)
    assert s["particle_volume_remaining"] + s["particle_volume_removed"] == pytest.approx(
        s["particle_volume_initial"], rel=1e-13)
    # the time series carries the same accounts row by row, ending at the summary
    rows = list(csv.DictReader(open(coupled / "timeseries.csv")))
    last = rows[-1]
    assert float(last["extruded_solid"]) == pytest.approx(solid_out, rel=1e-9)
    assert float(last["fluid_remaining"]) == pytest.approx(fluid1, rel=1e-9)
    assert all(float(a["extruded_solid"]) <= float(b["extruded_solid"]) + 1e-9
               for a, b in zip(rows, rows[1:]))


def test_the_uncoupled_baseline_does_not_conserve_its_fluid(tmp_path):
    # the same billet uncoupled, its implicit fluid tracked: the solid
    # accounts close as before, but the fluid the baseline loses as the
    # billet compacts (or makes as it dilates) is the balance's gap
    case = tmp_path / "case.toml"
    case.write_text(derived_case(EXAMPLE, seed=2, drive={"ram_stroke": 2.5},
                                 run={"field_frames": 0},
                                 coupling={"enabled": False, "track_fluid": True}))
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["coupling"] is False and s["fluid_tracked"] is True
    assert "migration_number" not in s and "ram_force_pore" in s and s["ram_force_pore"] == 0
    solid0, solid1, solid_out, fluid0, fluid1, fluid_out = _volumes(s)
    assert solid1 + solid_out == pytest.approx(solid0, rel=1e-12)
    gap = fluid1 + fluid_out - fluid0
    assert gap == pytest.approx(s["fluid_created_total"], rel=1e-6, abs=1e-9 * fluid0)
    assert abs(gap) > 1e-3 * fluid0
    rows = list(csv.DictReader(open(out / "coupling.csv")))
    # no Darcy flow: the fluid only leaves with the solid
    assert all(float(r["fluid_out_darcy"]) == 0.0 for r in rows)
    # and the keys only the pressure solve reads change nothing (the migration
    # study reuses its uncoupled runs across pastes that differ in them)
    other = {"enabled": False, "track_fluid": True, "scheme": "lagged", "bulk_modulus": 50.0,
             "cavitation_pressure": -3.0, "permeability": "constant",
             "permeability_value": 0.01, "permeability_scale": 7.0, "mobility_factor": 0.5,
             "unfelt_filter": 1}
    assert set(other) - {"enabled", "track_fluid"} == set(SOLVE_ONLY_KEYS)
    case.write_text(derived_case(EXAMPLE, seed=2, drive={"ram_stroke": 2.5},
                                 run={"field_frames": 0}, coupling=other))
    assert main(["run", str(case), "--out", str(tmp_path / "other"), "--quiet"]) == 0
    for name in ("timeseries.csv", "coupling.csv"):
        a = [r for r in csv.DictReader(open(out / name))]
        b = [r for r in csv.DictReader(open(tmp_path / "other" / name))]
        drop = {"solver_time_s", "pore_solver_time_s"}
        assert [{k: v for k, v in r.items() if k not in drop} for r in a] == \
            [{k: v for k, v in r.items() if k not in drop} for r in b], name


def test_cavitation_gas_is_carried_and_the_liquid_conserved(tmp_path):
    # a frictional billet at its jamming fraction must dilate to flow: with a
    # cavitation pressure the liquid it cannot draw becomes gas, which the
    # particles carry out of the die. The liquid then balances to solver
    # tolerance (extruded + remaining = initial), and the gas made equals the
    # gas extruded plus the gas left
    case = tmp_path / "case.toml"
    case.write_text(derived_case(EXAMPLE, seed=2, drive={"ram_stroke": 2.5, "ram_velocity": 0.5},
                                 contact={"friction": 1.0}, paste={"fill_fraction": 0.585},
                                 run={"field_frames": 0},
                                 coupling={"interval": 10, "cavitation_pressure": -0.2,
                                           "permeability_scale": 0.3}))
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    solid0, solid1, solid_out, fluid0, fluid1, fluid_out = _volumes(s)
    assert s["cavitated_volume_total"] > 1e-3 * fluid0        # the test makes gas
    assert solid1 + solid_out == pytest.approx(solid0, rel=1e-12)
    assert abs(fluid1 + fluid_out - fluid0) < 1e-8 * fluid0
    assert s["gas_out_total"] + s["gas_remaining"] == pytest.approx(
        s["cavitated_volume_total"], rel=1e-9, abs=1e-12 * fluid0)
    assert s["gas_remaining"] >= 0 and s["gas_out_total"] >= -1e-12 * fluid0
    rows = list(csv.DictReader(open(out / "coupling.csv")))
    # the pressure never falls below the cavitation pressure
    assert min(float(r["pore_pressure_min"]) for r in rows) >= -0.2 - 1e-9
    assert s["fluid_balance_error_max_relative"] < 1e-6


def test_ram_summary_has_its_window_standard_errors(coupled):
    """ram_pressure_stderr and die_velocity_stderr: window_stderr of the time
    series' rows in the averaging window (those after averaged_time[0])."""
    from pastex.scenes.common import window_stderr

    s = json.loads((coupled / "summary.json").read_text())
    with (coupled / "timeseries.csv").open(newline="") as f:
        # (times kept to 10 digits: the row at averaged_time[0] may read above it)
        start = s["averaged_time"][0] * (1.0 + 1e-7) + 1e-12
        rows = [r for r in csv.DictReader(f) if float(r["time"]) > start]
    assert len(rows) >= 4
    for key in ("ram_pressure", "ram_force", "die_velocity", "pressure_drop_total"):
        expected = window_stderr([float(r[key]) for r in rows])
        if key.startswith("ram"):
            assert math.isfinite(expected) and expected > 0.0
        if math.isfinite(expected):
            assert s[f"{key}_stderr"] == pytest.approx(expected, rel=1e-6), key
        else:       # a row without the figure (no paste in the die yet): null
            assert s[f"{key}_stderr"] is None, key
