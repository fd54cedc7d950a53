"""Rheometer against the seed thesis's figures (long: ``pytest -m validation``).

Each run's summary is written to ``$PASTEX_VALIDATION_OUT/<name>/`` (default:
pytest's temporary directory) so that the numbers can be copied to
``docs/validation.md``. Costs on one core are noted per test; they are set by
the explicit lubrication step (``pastex advise`` prints them).
"""

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import curve_fit

from pastex.scenes import load_case, rheometer

pytestmark = pytest.mark.validation


def out_dir(tmp_path, name):
    root = os.environ.get("PASTEX_VALIDATION_OUT")
    d = Path(root) / name if root else tmp_path / name
    d.mkdir(parents=True, exist_ok=True)
    return d


def run_case(tmp_path, name, data):
    d = out_dir(tmp_path, name)
    done = d / "summary.json"
    if done.exists():  # resumable: a finished point is not recomputed
        return json.loads(done.read_text())
    return rheometer.run(load_case(data=data)[1], d, quiet=True)


def shear_case(phi, friction, h_min, stokes, strain, count, seed=11, **shear):
    return {
        "scene": "rheometer", "seed": seed,
        "particles": {"count": count, "volume_fraction": phi},
        "contact": {"stiffness": 1.0e4, "friction": friction},
        "lubrication": {"viscosity": 1.0, "model": "full", "h_min": h_min},
        "shear": {"rate": 0.1, "strain": strain, "average_from": 0.5,
                  "samples_per_strain": 50, **shear},
        "time": {"stokes_max": stokes},
    }


PHIS = (0.50, 0.53, 0.55, 0.56, 0.57)


def test_viscosity_diverges_near_phi_c(tmp_path):
    """Seed ch. 2-3: eta_r ~ (phi_c - phi)^-2 with phi_c ~ 0.585 for mu_p = 1.

    300 particles, h_min = 0.001 d_ij, St = 0.05, strain 2 per point
    (~8 min each on one core).
    """
    eta = []
    for phi in PHIS:
        s = run_case(tmp_path, f"eta_phi{phi:.2f}", shear_case(phi, 1.0, 1e-3, 0.05, 2.0, 300))
        eta.append(s["relative_viscosity"])
    phi = np.array(PHIS)
    eta = np.array(eta)
    assert np.all(np.diff(eta) > 0), f"eta_r must rise with phi: {eta}"

    def model(p, log_a, phi_c, alpha):
        return log_a - alpha * np.log(np.clip(phi_c - p, 1e-6, None))

    popt, _ = curve_fit(model, phi, np.log(eta), p0=(0.0, 0.59, 2.0),
                        bounds=((-10, 0.575, 0.5), (10, 0.65, 4.0)))
    _, phi_c, alpha = popt
    # exponent with phi_c fixed at the seed's value
    slope = np.polyfit(np.log(0.585 - phi), np.log(eta), 1)[0]
    record = {"phi": phi.tolist(), "relative_viscosity": eta.tolist(), "fit_phi_c": phi_c,
              "fit_exponent": alpha, "exponent_at_phi_c_0.585": -slope}
    (out_dir(tmp_path, "eta_phi_fit") / "fit.json").write_text(json.dumps(record, indent=2))
    assert 0.57 < phi_c < 0.61
    assert 1.5 < alpha < 2.6
    assert 1.5 < -slope < 2.6


def test_contact_share_mu02_phi054(tmp_path):
    """Seed section 4.3.1: contacts carry ~60% of the shear stress at phi = 0.54,
    mu_p = 0.2, St < 1e-2 (h_min = 0.001 x harmonic-mean diameter = 0.002 d_ij).
    400 particles, strain 2.5 (~35 min on one core)."""
    s = run_case(tmp_path, "contact_share", shear_case(0.54, 0.2, 2e-3, 0.009, 2.5, 400))
    assert s["stokes_number"] < 1e-2
    assert 0.45 < s["contact_shear_fraction"] < 0.75


def test_reversal_hydrodynamic_transient(tmp_path):
    """Seed section 4.3.2: after reversal the hydrodynamic stress recovers its
    steady value within strain 1e-4 and peaks ~50% above it near strain 1e-3
    (phi = 0.54, mu_p = 0.2, h_min = 0.002 d_ij). Shortened protocol: forward
    1.5, rest 0.3, reverse 0.2, 400 particles (~25 min on one core)."""
    data = shear_case(0.54, 0.2, 2e-3, 0.009, 1.5, 400, protocol="reversal",
                      strain_forward=1.5, rest_strain=0.3, strain_reverse=0.2,
                      reversal_resolution=1e-5)
    s = run_case(tmp_path, "reversal", data)
    assert s["reversal_hydrodynamic_recovery_strain"] <= 2e-4
    assert 1.2 < s["reversal_hydrodynamic_peak_ratio"] < 1.9
    assert 3e-4 < s["reversal_hydrodynamic_peak_strain"] < 5e-3
    assert math.isfinite(s["reversal_contact_stress_initial"])
