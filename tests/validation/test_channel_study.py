"""Channel flow against the seed's chapter-5 statements: examples/channel_study.py.

``python -m pytest -m validation tests/validation/test_channel_study.py`` runs
3 realisations x 3 applied forces of a 40 d x 16 d x 4 d channel (not run yet:
its cost is estimated in docs/channel.md). Each check is one statement of
issue 14's "What it must show", first bullet. ``PASTEX_VALIDATION_OUT=DIR``
keeps the runs.
"""

import os
from pathlib import Path

import pytest

from tests.validation.examples import load_example

pytestmark = pytest.mark.validation


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    mod = load_example("channel_study")
    root = Path(os.environ.get("PASTEX_VALIDATION_OUT", tmp_path_factory.mktemp("v")))
    records = mod.run_study(root / "channel_study", workers=2)
    out = mod.analyse(records)
    print(mod.report(out))
    return out


def test_every_run_balances_its_force_and_is_steady(result):
    for entry in result["by_force"].values():
        assert entry["force_balance"] == pytest.approx(1.0, abs=0.1)
    assert result["unsteady_runs"] == []


def test_scaled_velocity_profiles_collapse(result):
    # the rms spread between the forces' u/u_c profiles, over the rms of u/u_c
    assert result["profile_collapse_rms"] < 0.05


def test_band_width_does_not_change_with_the_pressure_drop(result):
    # the fitted change over the Delta P range is within two of its standard errors
    # (the run scatter) or below one slab
    change, err = result["band_width_change"], result["band_width_change_stderr"]
    assert abs(change) < max(2.0 * err, 1.0)


def test_volume_fraction_is_lower_at_the_walls(result):
    assert result["phi_lower_at_walls"]


def test_flow_rate_is_linear_in_the_pressure_drop(result):
    # frictionless paste, viscous regime: Q ~ Delta P (seed fig. 5.2a, V_r = k2 F_app)
    assert result["flow_exponent"] == pytest.approx(1.0, abs=0.2)
