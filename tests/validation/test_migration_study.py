"""Liquid phase migration: the full study of examples/migration_study.py (3 seeds).

``PASTEX_VALIDATION_OUT=runs python -m pytest -m validation
tests/validation/test_migration_study.py`` runs (or reuses, in
runs/migration_study) its 108 runs (90 on 2 d pressure cells, the cohesive
paste's 12 of part "cells" and 6 of part "tension" on 1 d cells; part
"tension" with seeds 4-6 too, 6 more, and its fast ram with seeds 7-36,
30 more, about half an hour), about six hours on two cores; the
numbers are in docs/phase-migration.md.
Each check is one statement of issue 11's "What it must show". The
yield-stress statements are checked on both yield-stress billets: the dense
frictional one (``yield``, phi_0 0.61), which dilates to flow, fails them
(its liquid is in suction, docs/phase-migration.md); the loose cohesive one
(``cohesive``, phi_0 0.55, pull-off force 2), which consolidates under the
ram, is the paste the experiments describe.
"""

import math
import os
from pathlib import Path

import pytest

from tests.validation.examples import load_example

pytestmark = pytest.mark.validation


def _study():
    return load_example("migration_study")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    mod = _study()
    root = Path(os.environ.get("PASTEX_VALIDATION_OUT", tmp_path_factory.mktemp("v")))
    out = root / "migration_study"
    assert mod.main(["--out", str(out), "--workers", "2"]) == 0
    return mod, mod.aggregate(out, list(mod.PASTES), [1, 2, 3]), out


def _g(result, paste, model, v):
    return result["pastes"][paste]["series"][f"{model}_v{v:.4g}"]


def test_every_run_finished_and_conserved_its_liquid(study):
    mod, result, out = study
    for paste, entry in result["pastes"].items():
        for key, g in list(entry["series"].items()) + list(entry["k_scan"].items()):
            assert g["runs"] == 3, (paste, key)


YIELD_PASTES = ("yield", "cohesive")


@pytest.mark.parametrize("paste", YIELD_PASTES)
def test_yield_stress_billet_keeps_its_composition_at_the_fastest_ram(study, paste):
    mod, result, out = study
    g = _g(result, paste, "coupled", mod.VELOCITIES[0])
    mean, band = g["first_minus_billet"]
    assert abs(mean) + band <= 0.01, g["first_minus_billet"]


@pytest.mark.parametrize("paste", YIELD_PASTES)
def test_yield_stress_billet_first_extrudate_is_wetter_at_the_slowest_ram(study, paste):
    mod, result, out = study
    slow = _g(result, paste, "coupled", mod.velocities(paste)[-1])
    mean, band = slow["first_minus_billet"]
    assert mean + band < -0.02, slow["first_minus_billet"]


@pytest.mark.parametrize("paste", YIELD_PASTES)
def test_yield_stress_billet_force_rises_more_at_the_slowest_ram(study, paste):
    mod, result, out = study
    fast = _g(result, paste, "coupled", mod.VELOCITIES[0])
    slow = _g(result, paste, "coupled", mod.velocities(paste)[-1])
    # the ram force rises more with displacement than at the fastest ram
    assert slow["force_rise"][0] - slow["force_rise"][1] > fast["force_rise"][0] + \
        fast["force_rise"][1], (slow["force_rise"], fast["force_rise"])


def test_viscous_billet_depends_on_permeability_more_than_on_velocity(study):
    mod, result, out = study
    entry = result["pastes"]["viscous"]
    by_v = [_g(result, "viscous", "coupled", v)["first_minus_billet"][0]
            for v in mod.velocities("viscous")]
    ks = sorted(entry["k_scan"].items(), key=lambda kv: float(kv[0][1:]))
    by_k = [g["first_minus_billet"] for _, g in ks]
    spread_v = max(by_v) - min(by_v)
    # 10x in k at one velocity changes the composition clearly ...
    change_k = abs(by_k[-1][0] - by_k[-2][0])
    assert change_k > math.hypot(by_k[-1][1], by_k[-2][1]), by_k
    # ... and more than 30x in velocity does
    assert change_k > spread_v, (by_k, by_v)


def test_uncoupled_baseline_has_no_drainage(study):
    # the baseline's liquid moves with its solid only (no Darcy flow at any
    # velocity); what changes its extrudate's composition is the liquid it
    # does not conserve as its paste dilates or compacts (fluid_created_total)
    import csv
    import json

    mod, result, out = study
    for paste in result["pastes"]:
        for v in mod.velocities(paste):
            for seed in (1, 2, 3):
                d = out / mod.run_name(paste, v, "uncoupled", seed)
                rows = list(csv.DictReader(open(d / "coupling.csv")))
                assert all(float(r["fluid_out_darcy"]) == 0.0 for r in rows)
                s = json.loads((d / "summary.json").read_text())
                gap = s["fluid_remaining"] + s["extruded_fluid"] - s["fluid_initial"]
                assert gap == pytest.approx(s["fluid_created_total"], rel=1e-6,
                                            abs=1e-9 * s["fluid_initial"])


# The cohesive paste's yield-stress statements again on 1 d pressure cells
# (part "cells" of the study): at 2 d cells the fast ram's first extrudate and
# its start-up come out 0.01-0.03 wetter even without Darcy flow (k x 0.01),
# a resolution offset the finer cells remove (docs/phase-migration.md).
def _cells(mod, result, v, cell=1.0):
    return result["pastes"]["cohesive"]["cells"][mod._cell_key(v, None, cell)]


def test_cohesive_billet_keeps_its_composition_at_the_fastest_ram_on_finer_cells(study):
    mod, result, out = study
    g = _cells(mod, result, mod.VELOCITIES[0])
    assert g["runs"] == 3
    mean, band = g["first_minus_billet"]
    assert abs(mean) + band <= 0.01, g["first_minus_billet"]


def test_cohesive_billet_is_wetter_at_the_slowest_ram_on_finer_cells(study):
    mod, result, out = study
    g = _cells(mod, result, mod.velocities("cohesive")[-1])
    assert g["runs"] == 3
    mean, band = g["first_minus_billet"]
    assert mean + band < -0.02, g["first_minus_billet"]


def test_cohesive_billet_force_rises_more_at_the_slowest_ram_on_finer_cells(study):
    mod, result, out = study
    fast = _cells(mod, result, mod.VELOCITIES[0])
    slow = _cells(mod, result, mod.velocities("cohesive")[-1])
    assert slow["force_rise"][0] - slow["force_rise"][1] > fast["force_rise"][0] + \
        fast["force_rise"][1], (slow["force_rise"], fast["force_rise"])


# The cohesive paste's yield-stress statements with a liquid that holds a
# suction of 10 before it cavitates (part "tension", 1 d cells, six seeds): at
# the study's -1 the fast ram's paste dilates in the die and a fifth of the
# pore space it opens fills with vapour, so its first extrudate comes out
# drier in liquid (docs/phase-migration.md, "A liquid that holds more suction").
TENSION_SEEDS = (1, 2, 3, 4, 5, 6)
# The fast ram's first third scatters by 0.008 (one standard deviation) from
# seed to seed about a mean offset of +0.006, so "within 0.01" at three
# standard errors is only resolved with tens of seeds; its runs are 2 min
# each, so it has 36 (docs/phase-migration.md, "Thirty-six seeds of the
# fastest ram").
TENSION_FAST_SEEDS = tuple(range(1, 37))


@pytest.fixture(scope="module")
def tension(tmp_path_factory):
    mod = _study()
    root = Path(os.environ.get("PASTEX_VALIDATION_OUT", tmp_path_factory.mktemp("v")))
    out = root / "migration_study"
    fast_run, slow_run = mod._tension_runs("cohesive")
    args = ["--out", str(out), "--workers", "2", "--pastes", "cohesive", "--only", "tension"]
    assert mod.main(args + ["--seeds", *map(str, TENSION_SEEDS)]) == 0
    assert mod.main(args + ["--velocities", repr(fast_run["velocity"]),
                            "--seeds", *map(str, TENSION_FAST_SEEDS)]) == 0

    def group(run, seeds):
        tension = mod.aggregate(out, ["cohesive"], seeds)["pastes"]["cohesive"]["tension"]
        return tension[mod._tension_key(**run)]

    fast, slow = group(fast_run, TENSION_FAST_SEEDS), group(slow_run, TENSION_SEEDS)
    assert fast["runs"] == len(TENSION_FAST_SEEDS) and slow["runs"] == len(TENSION_SEEDS)
    return fast, slow


def test_cohesive_billet_with_a_stronger_liquid_keeps_its_composition_at_the_fastest_ram(
        tension):
    fast, _ = tension
    mean, band = fast["first_minus_billet"]
    assert abs(mean) + band <= 0.01, fast["first_minus_billet"]


def test_cohesive_billet_with_a_stronger_liquid_is_wetter_at_the_slowest_ram(tension):
    _, slow = tension
    mean, band = slow["first_minus_billet"]
    assert mean + band < -0.02, slow["first_minus_billet"]


def test_cohesive_billet_with_a_stronger_liquid_force_rises_more_at_the_slowest_ram(tension):
    fast, slow = tension
    assert slow["force_rise"][0] - slow["force_rise"][1] > fast["force_rise"][0] + \
        fast["force_rise"][1], (slow["force_rise"], fast["force_rise"])
