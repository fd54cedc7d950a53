"""Critical-load shear thickening: the flow curve of examples/flow_curve.py (3 seeds).

``PASTEX_VALIDATION_OUT=runs python -m pytest -m validation
tests/validation/test_flow_curve.py`` runs (or reuses, in runs/flow_curve)
its 42 rheometer runs, about 1.5-2 hours on two cores; the numbers are in
docs/critical-load.md ("The flow curve"). Each check is a statement of seed
section 3.3.2: the flow is frictionless at gdot/gdot_0 = 0.01 and frictional
at 1, thickening between two quasi-Newtonian branches at an onset stress
independent of phi, continuous below phi ~ 0.53 and discontinuous above.
"""

import os
from pathlib import Path

import pytest

from tests.validation.examples import load_example

pytestmark = pytest.mark.validation


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    mod = load_example("flow_curve")
    root = Path(os.environ.get("PASTEX_VALIDATION_OUT", tmp_path_factory.mktemp("v")))
    out = root / "flow_curve"
    assert mod.main(["--out", str(out), "--workers", "2"]) == 0
    return mod, mod.aggregate(out, list(mod.PHIS), list(mod.SEEDS))


def _point(result, phi, ratio):
    return result["phis"][f"{phi:g}"]["points"][f"{ratio:g}"]


def test_every_point_ran_with_every_seed(study):
    mod, result = study
    for phi in mod.PHIS:
        for r in mod.RATIOS[phi]:
            assert _point(result, phi, r)["runs"] == len(mod.SEEDS), (phi, r)


@pytest.mark.parametrize("phi", [0.50, 0.56])
def test_contacts_are_frictionless_at_the_low_rate_and_frictional_at_the_high(study, phi):
    mod, result = study
    low = _point(result, phi, mod.RATIOS[phi][0])["frictional_contact_share"]
    high = _point(result, phi, mod.RATIOS[phi][-1])["frictional_contact_share"]
    assert low[0] + low[1] < 0.05, low
    assert high[0] - high[1] > 0.8, high


@pytest.mark.parametrize("phi", [0.50, 0.56])
def test_thickening_between_two_plateaus(study, phi):
    """eta_r rises from the frictionless to the frictional branch, flat at both ends."""
    mod, result = study
    r = mod.RATIOS[phi]
    lo_a, lo_b, hi_a, hi_b = (_point(result, phi, x)["relative_viscosity"]
                              for x in (r[0], r[1], r[-2], r[-1]))
    assert hi_a[0] - hi_a[1] > 2.0 * (lo_a[0] + lo_a[1]), (lo_a, hi_a)
    assert abs(lo_a[0] - lo_b[0]) <= lo_a[1] + lo_b[1], (lo_a, lo_b)
    assert abs(hi_a[0] - hi_b[0]) <= hi_a[1] + hi_b[1], (hi_a, hi_b)


def test_onset_pressure_does_not_depend_on_phi(study):
    mod, result = study
    a, b = (result["phis"][f"{phi:g}"]["onset_over_fcl"] for phi in mod.PHIS)
    assert abs(a[0] - b[0]) <= a[1] + b[1], (a, b)


def test_thickening_is_continuous_at_050_and_discontinuous_at_056(study):
    """Under imposed rate an S-shaped flow curve shows as a jump: between
    neighbouring rates the stress grows at least as gdot^2 (d ln eta_r /
    d ln gdot >= 1); continuous thickening stays below that slope."""
    mod, result = study
    assert result["phis"]["0.5"]["steepest_log_slope"] < 1.0, result["phis"]["0.5"]["log_slopes"]
    assert result["phis"]["0.56"]["steepest_log_slope"] >= 1.0, \
        result["phis"]["0.56"]["log_slopes"]
