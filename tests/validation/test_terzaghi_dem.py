"""DEM Terzaghi oedometer against the series (issue goals), both schemes.

``PASTEX_VALIDATION_OUT=runs/validation python -m pytest -m validation
tests/validation/test_terzaghi_dem.py``; results in docs/validation.md.
"""

import csv
import json

import numpy as np
import pytest

from tests.column_cases import drained_then_coupled
from tests.validation import out_dir

pytestmark = pytest.mark.validation


@pytest.mark.parametrize("scheme, interval", [
    ("lagged", 2),        # below its drainage limit (~4 steps here)
    ("implicit", 20),     # the default
])
def test_dem_terzaghi(tmp_path, scheme, interval):
    # background drag of relaxation time 0.07 (near critical damping of the
    # layer's first mode): the skeleton relaxes in ~0.015 of the
    # consolidation time; 400 samples: the first at T_v = 0.006
    out = out_dir(tmp_path, f"terzaghi_{scheme}_{interval}_tau007")
    drained_dir, drained, coupled_dir, s = drained_then_coupled(
        out, 8.0, 4.0, 12.0, 40.0, 400, scheme=scheme, interval=interval, damping_time=0.07)
    (out / "result.json").write_text(json.dumps(
        {k: s[k] for k in ("T50_error", "T90_error", "settlement_error_max",
                           "pore_pressure_deviation_max", "pore_pressure_deviation_after_0.1",
                           "consolidation_time", "time_factor_end", "wall_time_s",
                           "n_particles")}, indent=1))
    assert abs(s["T90_error"]) < 0.05
    assert abs(s["T50_error"]) < 0.10
    assert s["settlement_error_max"] < 0.03
    assert s["pore_pressure_deviation_max"] < 0.05
    rows = list(csv.DictReader(open(drained_dir / "timeseries.csv")))
    t = np.array([float(r["time"]) for r in rows])
    settle = np.array([float(r["settlement"]) for r in rows])
    relax = float(t[np.argmax(settle >= 0.9 * settle[-1])])
    assert relax < 0.02 * s["consolidation_time"], relax / s["consolidation_time"]
