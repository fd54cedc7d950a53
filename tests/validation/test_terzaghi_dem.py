"""DEM Terzaghi oedometer against the series (issue goals), both schemes.

``PASTEX_VALIDATION_OUT=runs/validation python -m pytest -m validation
tests/validation/test_terzaghi_dem.py``; results in docs/validation.md.
"""

import json

import pytest

from tests.column_cases import drained_then_coupled
from tests.validation import out_dir

pytestmark = pytest.mark.validation


@pytest.mark.parametrize("scheme, interval, scale", [
    ("lagged", 2, 1.0),        # the skeleton relaxes in ~0.05 of the consolidation time
    ("implicit", 5, 0.25),     # ~0.013: lagged is unstable here at N >= 2
])
def test_dem_terzaghi(tmp_path, scheme, interval, scale):
    out = out_dir(tmp_path, f"terzaghi_{scheme}_{interval}")
    _, drained, coupled_dir, s = drained_then_coupled(
        out, 8.0, 4.0, 12.0, 40.0 / scale, 80, scheme=scheme, interval=interval,
        permeability_scale=scale)
    (out / "result.json").write_text(json.dumps(
        {k: s[k] for k in ("T50_error", "T90_error", "settlement_error_max",
                           "pore_pressure_deviation_max", "pore_pressure_deviation_after_0.1",
                           "consolidation_time", "time_factor_end", "wall_time_s",
                           "n_particles")}, indent=1))
    assert abs(s["T90_error"]) < 0.05
    assert abs(s["T50_error"]) < 0.10
    assert s["settlement_error_max"] < 0.03
    assert s["pore_pressure_deviation_max"] < 0.05
