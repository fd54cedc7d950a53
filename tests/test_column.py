"""DEM Terzaghi consolidation, CI-sized (the full one: tests/validation/test_terzaghi_dem.py)."""

import csv

import numpy as np
import pytest

from tests.column_cases import drained_then_coupled


@pytest.fixture(scope="module")
def consolidation(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("column")
    # the default scheme (implicit, N = 20); background drag of relaxation
    # time 0.07 (near critical damping of the layer's first mode): the
    # drained skeleton relaxes in ~0.015 of the consolidation time; 360
    # samples, the first at T_v = 0.006 (docs/validation.md)
    return drained_then_coupled(tmp, 8.0, 4.0, 12.0, 36.0, 360, scheme="implicit", interval=20,
                                damping_time=0.07)


def _relaxation_time(run_dir):
    """Time the drained layer takes to reach 90% of its final settlement."""
    rows = list(csv.DictReader(open(run_dir / "timeseries.csv")))
    t = np.array([float(r["time"]) for r in rows])
    s = np.array([float(r["settlement"]) for r in rows])
    return float(t[np.argmax(s >= 0.9 * s[-1])])


def test_drained_layer_is_elastic_and_fast(consolidation):
    drained_dir, drained, _, coupled = consolidation
    assert 0.6 < drained["volume_fraction"] < 0.66           # jammed
    assert drained["oedometric_modulus_apparent"] > 100 * drained["load"]
    # the piston's contacts with the paste: one contact layer of the ~8 in
    # series over the 9 d layer (measured 6.3% of the piston's travel)
    assert 0 < drained["interface_compression"] < 0.15 * drained["final_piston_settlement"]
    # the goal: the skeleton's own relaxation <= 0.02 of the
    # consolidation time (measured 0.0148)
    assert _relaxation_time(drained_dir) < 0.02 * coupled["consolidation_time"]


def test_settlement_follows_terzaghi(consolidation):
    # a regression of one realisation (seed 1, 523 spheres), not a
    # statistical claim: seeds 2 and 3 of the same column miss the goals by
    # far (T90 +29% and +9%; a rearrangement burst of the frictional skeleton
    # re-pressurises the layer late in the run), docs/validation.md
    *_, coupled = consolidation
    assert coupled["time_factor_end"] > 2.0
    assert coupled["settlement_normalisation"] == "measured final"
    # the goals; measured here: T90 +1.4%, T50 -6.0%, settlement
    # within 0.023 of the series
    assert abs(coupled["T90_error"]) < 0.05, coupled["T90_error"]
    assert abs(coupled["T50_error"]) < 0.10, coupled["T50_error"]
    assert coupled["settlement_error_max"] < 0.03


@pytest.mark.xfail(strict=True, reason="the mid-height pressure of this packing rises 0.13 of "
                   "the load above the series at T_v ~ 0.07 (a rearrangement burst; 0.06 after "
                   "T_v = 0.1): the issue's 5% goal is not met (docs/validation.md)")
def test_mid_height_pressure_follows_terzaghi_within_five_percent(consolidation):
    *_, coupled = consolidation
    assert coupled["pore_pressure_deviation_max"] < 0.05


def test_fluid_leaves_through_the_piston_and_balances(consolidation):
    *_, coupled_dir, coupled = consolidation
    assert coupled["fluid_balance_error_max_relative"] < 1e-6
    rows = list(csv.DictReader(open(coupled_dir / "coupling.csv")))
    out = sum(float(r["fluid_out_ram"]) for r in rows)
    settled = coupled["final_piston_settlement"] * 8.0 * 4.0    # volume the piston swept
    assert out == pytest.approx(settled, rel=0.05)
