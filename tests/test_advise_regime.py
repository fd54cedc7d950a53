"""``pastex advise``'s regime entry: a case on the seed's regime map, its stress estimate,
and the coupled die's migration number from it, against pastex's measured runs.
Nothing here runs a simulation.
"""

import importlib.util
import json
from pathlib import Path

import pytest

import pastex
from pastex.cli import main

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _study():
    spec = importlib.util.spec_from_file_location("migration_study",
                                                  EXAMPLES / "migration_study.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_rheometer_example_estimate_against_its_runs():
    """examples/rheometer.toml (phi 0.55, mu_p 1, kn 2e7): eta_r 270 +- 23 measured (its header),
    282 +- 35 and P = 49.9 in the validation (docs/validation.md)."""
    r = pastex.advise(EXAMPLES / "rheometer.toml")["regime"]
    assert r["regime"] == "viscous" and r["dominant_term"] == "viscous"
    assert r["jamming_fraction"] == pytest.approx(0.585)
    assert r["pressure_estimate"] == pytest.approx(49.9, rel=0.1)
    assert r["relative_viscosity_estimate"] == pytest.approx(270.0, rel=0.2)
    assert r["overlap_over_h_min_estimate"] < 0.1       # hard, as the example says
    assert r["stiffness_for_hard_particles"] is None
    assert "hard already" in r["null_reasons"]["stiffness_for_hard_particles"]
    assert r["notes"] == []


def test_rheometer_near_jamming_in_a_small_box_gets_a_note():
    case = {"scene": "rheometer", "particles": {"volume_fraction": 0.57, "count": 300},
            "contact": {"stiffness": 2e7, "friction": 1.0}}
    r = pastex.advise(case)["regime"]
    assert any("jam intermittently" in n for n in r["notes"])
    case["particles"]["count"] = 1000
    assert not pastex.advise(case)["regime"]["notes"]


def test_soft_particles_get_the_stiffness_that_makes_them_hard_and_its_cost():
    case = {"scene": "rheometer", "particles": {"volume_fraction": 0.52, "count": 1000},
            "contact": {"stiffness": 1e3, "friction": 1.0}}
    a = pastex.advise(case)
    r = a["regime"]
    assert r["overlap_over_h_min_estimate"] > 0.1
    assert r["dominant_term"] == "intermediate"      # kn = 1e3 is soft at this rate
    # the kn whose overlap under the hard-particle pressure is 0.1 h_min d/2
    assert r["stiffness_for_hard_particles"] == pytest.approx(
        r["hard_pressure_estimate"] / (0.1 * 0.001 * 0.5), rel=1e-12)
    assert r["stiffness_for_hard_particles"] > 1e3
    free = a["stiffness_free_up_to"]
    assert r["hard_particle_cost_factor"] == pytest.approx(
        max(1.0, (r["stiffness_for_hard_particles"] / free) ** 0.5), rel=1e-12)


def test_above_jamming_the_rheometer_is_quasistatic():
    r = pastex.advise({"scene": "rheometer", "particles": {"volume_fraction": 0.62},
                       "contact": {"stiffness": 2e7, "friction": 1.0}})["regime"]
    assert r["regime"] == "quasistatic" and r["distance_to_jamming"] > 0
    assert r["stiffness_for_hard_particles"] is None       # overlaps set by phi, not kn
    assert "set by the volume fraction" in r["null_reasons"]["stiffness_for_hard_particles"]


# docs/phase-migration.md, "Results": coupled runs, 3 seeds, billet grown in
# place (December 2026); ram pressure and Pi
STUDY = [("yield", 0.5, 16.34, 0.0303),
         pytest.param("yield", 0.5 / 30.0, 5.17, 0.2878, marks=pytest.mark.xfail(
             strict=True, reason="estimated 9.46 against 5.17 measured (1.83x), Pi 1.71x, "
             "on the billet grown in place (1.56x on the plate-compacted billet)")),
         ("viscous", 0.5, 0.54, 0.0191), ("viscous", 0.5 / 30.0, 0.0179, 0.0188),
         # the cohesive paste on the corrected billet ("On the corrected billet"), its
         # rate-free part calibrated on the two slow rams (COHESIVE_PRESSURE_FACTOR)
         # at the margin: estimated 10.4 against 16.5 measured (0.63x), Pi 0.64x (the
         # fast coupled ram's pore-liquid resistance, 16.5 against 9.8 uncoupled, is not
         # in the estimate; Pi was 0.59x while advise took L from the back wall, not
         # from the ram face the run measures it from)
         ("cohesive", 0.5, 16.47, 0.0058),
         ("cohesive", 0.5 / 30.0, 6.12, 0.0640), ("cohesive", 0.005, 7.26, 0.2546)]


@pytest.mark.parametrize("paste, velocity, pressure, pi", STUDY)
def test_migration_estimate_against_the_migration_study(paste, velocity, pressure, pi):
    """The estimated ram pressure and Pi within a factor 1.6 of the coupled runs.

    The former estimate (600 eta_f gdot for every paste) was off by 0.03-5.6x on these.
    """
    a = pastex.advise(_study().case_data(paste, velocity, "coupled", 1))
    r = a["regime"]
    assert r["regime"] == ("quasistatic" if paste == "yield" else "viscous")
    assert a["migration_pressure_estimate"] == r["pressure_estimate"]
    if paste == "cohesive":     # the rate-free part is in the pressure and says so
        assert any("rate-free part" in n for n in r["notes"])
        if velocity < 0.1:      # at the slow rams it is nearly all of it
            assert r["cohesive_pressure_estimate"] > 0.9 * r["pressure_estimate"]
    assert 1 / 1.6 < r["pressure_estimate"] / pressure < 1.6
    assert 1 / 1.6 < a["migration_number_estimate"] / pi < 1.6
    if paste == "yield":        # phi_0 0.61 above phi_J 0.585: flows at phi_J after dilating
        assert r["static_pressure_estimate"] > 5 * r["pressure_estimate"]
        assert any("must dilate" in n for n in r["notes"])


def test_force_drive_regime_carries_the_drive_pressure():
    from pastex.api import load_case
    from pastex.scenes.extrusion import _ETA_R_GUESS, characteristic_rate
    from pastex.scenes.regime_advice import drive_pressure

    case = load_case(EXAMPLES / "small_die.toml")
    # the same figure characteristic_rate divides by its assumed viscosity
    assert characteristic_rate(case) == pytest.approx(
        drive_pressure(case) / (_ETA_R_GUESS * case.lubrication.viscosity), rel=1e-12)
    r = pastex.advise(case)["regime"]
    assert r["pressure_estimate"] == pytest.approx(r["drive_pressure"], rel=1e-6)
    assert r["volume_fraction"] < r["jamming_fraction"]


def test_cli_shows_the_regime(capsys):
    assert main(["advise", str(EXAMPLES / "migration_billet.toml"), "--json"]) == 0
    advice = json.loads(capsys.readouterr().out)
    assert advice["regime"]["regime"] == "quasistatic"
    assert main(["advise", str(EXAMPLES / "migration_billet.toml")]) == 0
    lines = capsys.readouterr().out.splitlines()
    row = next(x for x in lines if x.startswith("regime.pressure_estimate"))
    assert float(row.split()[1]) == pytest.approx(advice["regime"]["pressure_estimate"],
                                                  rel=1e-3)
    assert any(x.startswith("regime.notes") and "must dilate" in x for x in lines)
    assert not any(x.startswith("regime.null_reasons") for x in lines)


def test_the_cohesive_billet_at_the_slowest_ram_is_advised_to_couple():
    """Without its rate-free strength the estimate put Pi at 0.0014 for a run
    that measured 0.25 (180x low), and advised 'either'."""
    slow = pastex.advise(_study().case_data("cohesive", 0.005, "uncoupled", 1))
    assert slow["migration_number_estimate"] > 0.1
    assert slow["model_advice"]["recommended"] == "coupled"
    fast = pastex.advise(_study().case_data("cohesive", 0.5, "uncoupled", 1))
    assert fast["migration_number_estimate"] < 0.1 * slow["migration_number_estimate"]
    # without cohesion the same billet has no such part
    plain = _study().case_data("cohesive", 0.005, "uncoupled", 1)
    plain["contact"]["cohesion"] = 0.0
    r = pastex.advise(plain)["regime"]
    assert "cohesive_pressure_estimate" not in r
    assert r["pressure_estimate"] < 0.01 * slow["regime"]["pressure_estimate"]


def test_a_loose_force_driven_billet_is_told_it_compacts_before_it_flows():
    """The seed's Case A billet (phi_0 0.5) carries the drive's pressure only at
    ~0.56: uncoupled it compacted to 0.59 in the barrel, coupled at Pi ~5e-4 it
    held 0.55 and extruded denser (docs/coupling.md, 'Which model')."""
    from pastex.api import load_case
    from pastex.scenes.regime_advice import LOOSE_BILLET_MARGIN

    loose = pastex.advise(load_case(EXAMPLES / "seed_die.toml"))["regime"]
    assert loose["volume_fraction"] - 0.5 > LOOSE_BILLET_MARGIN
    (note,) = [n for n in loose["notes"] if "compacts before it flows" in n]
    assert note.endswith("couple if the extrudate's composition matters")
    # a case that couples already is not told to
    import dataclasses

    base = load_case(EXAMPLES / "seed_die.toml")
    coupled = dataclasses.replace(base, coupling=dataclasses.replace(base.coupling, enabled=True))
    (note,) = [n for n in pastex.advise(coupled)["regime"]["notes"] if "compacts before" in n]
    assert "couple if" not in note
    # the shipped small die's billet (0.62) is denser than its drive needs: no such note
    dense = pastex.advise(load_case(EXAMPLES / "small_die.toml"))["regime"]
    assert not any("compacts before it flows" in n for n in dense["notes"])
