"""A short coupled ram extrusion through a W = 12 d die (CI-sized)."""

import csv
import json
from pathlib import Path

import meshio
import numpy as np
import pytest

from pastex.case import derived_case
from pastex.cli import main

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


def test_plot_draws_pore_pressure_and_ram_parts(coupled, tmp_path):
    assert main(["plot", str(coupled), "--out", str(tmp_path)]) == 0
    names = {p.name for p in tmp_path.iterdir()}
    assert {"pore_pressure.png", "volume_fraction.png", "ram.png"} <= names


# a drained paste flows at once under the body force (insertions start early)
FORCE_CASE = derived_case(EXAMPLE, seed=4, drive={"kind": "force", "force": 1.0},
                          run={"duration": 10.0, "intervals": 10, "field_frames": 1},
                          coupling={"permeability_scale": 100.0})


def test_force_drive_brings_fluid_with_the_inserted_paste(tmp_path):
    case = tmp_path / "force.toml"
    case.write_text(FORCE_CASE)
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    rows = list(csv.DictReader(open(out / "coupling.csv")))
    assert max(abs(float(r["balance_error_relative"])) for r in rows) < 1e-6
    inserted = sum(int(r["inserted"]) for r in csv.DictReader(open(out / "timeseries.csv")))
    assert inserted > 0
    # fluid enters with the inserted paste at the fill fraction's composition
    solid_in = sum(float(r["solid_in"]) for r in rows)
    assert s["fluid_injected_total"] == pytest.approx(solid_in * (1 - 0.58) / 0.58, rel=1e-9)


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
