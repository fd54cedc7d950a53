"""Liquid phase migration: the measures, and the velocity trend on a tiny billet (CI-sized).

The full study (three seeds, 30x in velocity, 100x in permeability) is
tests/validation/test_migration_study.py; docs/phase-migration.md has its numbers.
"""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from pastex.case import derived_case
from pastex.cli import main
from pastex.errors import InputError
from pastex.migration import extrudate_fraction_between, mean_band, read_run, run_metrics

BILLET = Path(__file__).resolve().parent.parent / "examples" / "migration_billet.toml"


def _fake_run(tmp_path, solid, fluid, force, billet=0.6):
    """A run directory with the tracked columns (a ram at 1 d per row)."""
    rows = [{"time": float(i + 1), "ram_displacement": float(i + 1), "ram_force": f,
             "ram_force_pore": 0.5 * f, "extruded_solid": s, "extruded_fluid": fl,
             "extruded_fraction": s / 100.0, "billet_volume_fraction_mapped": billet}
            for i, (s, fl, f) in enumerate(zip(solid, fluid, force))]
    with open(tmp_path / "timeseries.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    summary = {"billet_volume_fraction_mapped": billet, "die_length": 1.0, "die_width": 1.0,
               "depth": 1.0, "extruded_fluid": fluid[-1], "cavitated_volume_total": 0.0,
               "ram_velocity": 0.1, "ram_pressure": 1.0}
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    return tmp_path


def test_extrudate_fraction_of_a_stretch_and_the_force_rise(tmp_path):
    # 8 rows of 10 solid each; the first half carries 10 fluid per row, the
    # second 5: the first half is at 0.5, the second at 2/3
    solid = np.arange(1, 9) * 10.0
    fluid = np.cumsum([10.0] * 4 + [5.0] * 4)
    force = [1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0]
    run = read_run(_fake_run(tmp_path, solid, fluid, force))
    assert extrudate_fraction_between(run, 0.0, 0.5) == pytest.approx(0.5, rel=1e-12)
    assert extrudate_fraction_between(run, 0.5, 1.0) == pytest.approx(2 / 3, rel=1e-12)
    # interpolated within rows: a quarter of the way is still in the wet part
    assert extrudate_fraction_between(run, 0.1, 0.3) == pytest.approx(0.5, rel=1e-12)
    m = run_metrics(tmp_path)
    # start-up = the die land (1 d^3 at 0.6: 0.6 of 80 solid), then thirds
    assert m["startup_share"] == pytest.approx(0.6 / 80.0)
    assert m["last"] == pytest.approx(2 / 3, rel=1e-12)
    assert m["last_minus_billet"] == pytest.approx(2 / 3 - 0.6, rel=1e-12)
    # stroke 8: second quarter x in [2, 4] -> F 1, 2, 2; last quarter [6, 8] -> 3, 4, 4
    assert m["force_rise"] == pytest.approx((11 / 3) / (5 / 3), rel=1e-12)


def test_mean_band_is_three_standard_errors():
    mean, band = mean_band([1.0, 2.0, 3.0, float("nan"), None])
    assert mean == 2.0 and band == pytest.approx(3.0 * 1.0 / np.sqrt(3.0))
    assert mean_band([5.0]) == (5.0, 0.0)


def test_untracked_run_is_refused_by_name(tmp_path):
    (tmp_path / "summary.json").write_text("{}")
    (tmp_path / "timeseries.csv").write_text("time,ram_force\n1,2\n")
    with pytest.raises(InputError, match="track_fluid"):
        read_run(tmp_path)


# --------------------------------------------------------------------------
# the velocity trend of the yield-stress billet (two velocities, tiny billet)

TINY = dict(die={"barrel_length": 30.0},
            run={"intervals": 8, "field_frames": 0, "compaction_steps": 3000})
VELOCITIES = (0.5, 0.05)


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("migration")
    out = {}
    for v in VELOCITIES:
        case = tmp / f"v{v}.toml"
        case.write_text(derived_case(BILLET, drive={"ram_velocity": v, "ram_stroke": 4.0},
                                     coupling={"permeability_scale": 0.1}, **TINY))
        assert main(["run", str(case), "--out", str(tmp / f"v{v}"), "--quiet"]) == 0
        out[v] = tmp / f"v{v}"
    return out


def test_yield_stress_billet_keeps_its_pressure_as_the_ram_slows(tiny_runs):
    # a paste with a yield stress: the ram pressure falls much less than the
    # ram speed (a viscous paste's would fall 10x), so Pi = k P/(mu V L)
    # grows as the ram slows: migration is a slow-ram problem
    fast, slow = (run_metrics(tiny_runs[v]) for v in VELOCITIES)
    assert slow["ram_pressure"] > 0.2 * fast["ram_pressure"] > 0
    assert slow["migration_number"] > 2.0 * fast["migration_number"]
    # (whether the ram force rises more over the stroke at the slow ram is
    # not asserted here: on one tiny billet its order is the seed's, measured
    # F(x)/F(x_0) slow against fast 0.83 / 0.88 for this paste, and for the
    # cohesive paste 2.39 / 1.15 on seed 1 but 1.30 / 1.50 on seed 2; the
    # three-seed study asserts it, tests/validation/test_migration_study.py)


def test_liquid_balances_and_suction_stays_above_cavitation_in_the_tiny_billet(tiny_runs):
    for v in VELOCITIES:
        s = json.loads((tiny_runs[v] / "summary.json").read_text())
        assert abs(s["fluid_remaining"] + s["extruded_fluid"] - s["fluid_initial"]) < \
            1e-8 * s["fluid_initial"]
        rows = list(csv.DictReader(open(tiny_runs[v] / "coupling.csv")))
        assert min(float(r["pore_pressure_min"]) for r in rows) >= -1.0 - 1e-9, v


def test_an_unjammed_billet_is_made_uniform_up_to_the_ram_and_in_the_die(tmp_path):
    # the frictionless paste below jamming coasted on after the compaction
    # plate stopped and left a loose, liquid-rich layer 4-5 d deep at the ram
    # (phi 0.35-0.46 next to 0.58), which a coupled run keeps for the whole
    # stroke (its liquid cannot leave); the billet is now uniform up to the ram
    import meshio

    case = tmp_path / "case.toml"
    case.write_text(derived_case(BILLET, contact={"friction": 0.0}, paste={"fill_fraction": 0.55},
                                 drive={"ram_stroke": 0.05}, run={"intervals": 4,
                                                                  "field_frames": 1},
                                 coupling={"enabled": False}))
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    x_ram = json.loads((out / "summary.json").read_text())["back_wall_x"]
    m = meshio.read(out / "fields" / "fields_0001.vtu")
    c = m.points[m.cells[0].data].mean(axis=1)
    phi = m.cell_data["volume_fraction"][0]
    core = np.isfinite(phi) & (np.abs(c[:, 1]) < 11.0)

    def mean_between(a, b):
        sel = core & (c[:, 0] > x_ram + a) & (c[:, 0] < x_ram + b)
        return float(phi[sel].mean())

    near, inside = mean_between(1.0, 4.0), mean_between(8.0, 16.0)
    assert inside > 0.5
    assert near > 0.9 * inside, (near, inside)
    # the die land too: placed by random addition it stayed at ~0.27 (its
    # excess liquid, ~0.3 of its volume, then wetted the first extrudate)
    s = json.loads((out / "summary.json").read_text())
    x_entry = s["barrel_length"]
    sel = core & (c[:, 0] > x_entry + 0.5) & (c[:, 0] < x_entry + s["die_length"] - 1.0) \
        & (np.abs(c[:, 1]) < 0.5 * s["die_width"] - 1.0)
    die = float(phi[sel].mean())
    assert die > 0.9 * inside, (die, inside)
