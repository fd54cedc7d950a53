"""Rheometer against the seed thesis's figures (long: ``pytest -m validation``).

Each run's summary is written to ``$PASTEX_VALIDATION_OUT/<name>/`` (default:
pytest's temporary directory) so that the numbers can be copied to
``docs/validation.md``. Costs on one core are noted per test; they are set by
the explicit lubrication step (``pastex advise`` prints them).
"""

import json
import math

import numpy as np
import pytest
from scipy.optimize import curve_fit

from pastex.scenes import load_case, rheometer
from tests.validation import out_dir

pytestmark = pytest.mark.validation


def run_case(tmp_path, name, data):
    d = out_dir(tmp_path, name)
    done = d / "summary.json"
    if done.exists():  # resumable: a finished point is not recomputed
        return json.loads(done.read_text())
    return rheometer.run(load_case(data=data)[1], d, quiet=True)


#: kn / (eta_f gdot d) of the seed's chapter-4 runs: kn = 2e4, eta_f = 0.1,
#: gdot <= 1e-3 (St < 1e-2 at rho = d = 1). Here eta_f = 1, gdot = 0.1, so kn =
#: 2e7: overlaps stay far below h_min (hard particles). With kn = 1e4 (a
#: reduced rate of 3e-4 to 7e-4, "hard" by the reduced-rate criterion alone)
#: the overlaps near phi_c reached 1e-2 d, ten times h_min, and eta_r flattened
#: (529 instead of ~2600 at phi = 0.57): docs/validation.md. The contact time
#: step at 2e7 is still above the lubrication limit, so hardness costs nothing.
STIFFNESS = 2.0e7


def shear_case(phi, friction, h_min, stokes, strain, count, seed=11, h_max=0.05,
               stiffness=STIFFNESS, **shear):
    return {
        "scene": "rheometer", "seed": seed,
        "particles": {"count": count, "volume_fraction": phi},
        "contact": {"stiffness": stiffness, "friction": friction},
        "lubrication": {"viscosity": 1.0, "model": "full", "h_min": h_min, "h_max": h_max},
        "shear": {"rate": 0.1, "strain": strain, "average_from": 0.5,
                  "samples_per_strain": 50, **shear},
        "time": {"stokes_max": stokes},
    }


PHIS = (0.50, 0.53, 0.55, 0.56, 0.57)
#: total strain per point: the strain to steady state and the fluctuations
#: grow near phi_c
STRAINS = (2.0, 2.0, 2.0, 3.0, 3.0)
#: particles per point: at phi = 0.57 a 300-particle box (edge ~7 d) jams
#: intermittently (bursts of eta_r ~ 1e5 within strain 4: a finite-size
#: effect, docs/validation.md), so the two points nearest phi_c use 1000
COUNTS = (300, 300, 300, 1000, 1000)
#: random seeds of the initial configurations: each point is the mean over
#: these realisations (the seed averages 20; two halve the variance of one)
REALISATIONS = (11, 12)


def test_viscosity_diverges_near_phi_c(tmp_path):
    """Seed ch. 2-3: eta_r ~ (phi_c - phi)^-2 with phi_c ~ 0.585 for mu_p = 1.

    h_min = 0.001 d_ij, h_max = 0.05 d_ij (seed ch. 3), St = 0.05, hard
    particles; 300 particles to strain 2 (6-7 min each on one core), 1000
    particles to strain 3 at phi = 0.56 and 0.57 (~25-30 min each); two
    realisations per point.
    """
    eta, per_seed = [], []
    for phi, strain, count in zip(PHIS, STRAINS, COUNTS):
        base = f"hard_eta_phi{phi:.2f}" + ("" if count == 300 else f"_n{count}")
        values = [run_case(tmp_path, base + ("" if seed == 11 else f"_s{seed}"),
                           shear_case(phi, 1.0, 1e-3, 0.05, strain, count, seed=seed)
                           )["relative_viscosity"]
                  for seed in REALISATIONS]
        per_seed.append(values)
        eta.append(float(np.mean(values)))
    phi = np.array(PHIS)
    eta = np.array(eta)
    assert np.all(np.diff(eta) > 0), f"eta_r must rise with phi: {eta}"

    def model(p, log_a, phi_c, alpha):
        return log_a - alpha * np.log(np.clip(phi_c - p, 1e-6, None))

    popt, _ = curve_fit(model, phi, np.log(eta), p0=(0.0, 0.59, 2.0),
                        bounds=((-10, 0.575, 0.5), (10, 0.65, 4.0)))
    log_a, phi_c, alpha = popt
    # exponent with phi_c fixed at the seed's value
    slope = np.polyfit(np.log(0.585 - phi), np.log(eta), 1)[0]
    record = {"phi": phi.tolist(), "relative_viscosity": eta.tolist(),
              "realisations": dict(zip(map(str, REALISATIONS), map(list, zip(*per_seed)))),
              "fit_log_prefactor": log_a, "fit_phi_c": phi_c,
              "fit_exponent": alpha, "exponent_at_phi_c_0.585": -slope}
    (out_dir(tmp_path, "hard_eta_phi_fit") / "fit.json").write_text(json.dumps(record, indent=2))
    assert 0.57 < phi_c < 0.61
    assert 1.5 < alpha < 2.6
    assert 1.5 < -slope < 2.6


def test_contact_share_mu02_phi054(tmp_path):
    """Seed section 4.3.1: contacts carry ~60% of the shear stress at phi = 0.54,
    mu_p = 0.2, St < 1e-2 (seed ch. 4: h_min = 0.001 and h_max = 0.05 x the
    harmonic-mean diameter = 0.002 and 0.1 d_ij; kn / (eta_f gdot d) = 2e8).
    400 particles, strain 2.5 (~60 min on one core)."""
    s = run_case(tmp_path, "hard_contact_share",
                 shear_case(0.54, 0.2, 2e-3, 0.009, 2.5, 400, h_max=0.1))
    assert s["stokes_number"] < 1e-2
    assert 0.45 < s["contact_shear_fraction"] < 0.75


def test_reversal_hydrodynamic_transient(tmp_path):
    """Seed section 4.3.2: after reversal the hydrodynamic stress recovers its
    steady value within strain 1e-4 and peaks ~50% above it near strain 1e-3
    (phi = 0.54, mu_p = 0.2, h_min = 0.002 d_ij, h_max = 0.1 d_ij, hard
    particles as the seed's). Shortened protocol: forward 1.5, rest 0.3,
    reverse 0.2, 400 particles (~45 min on one core)."""
    data = shear_case(0.54, 0.2, 2e-3, 0.009, 1.5, 400, h_max=0.1, protocol="reversal",
                      strain_forward=1.5, rest_strain=0.3, strain_reverse=0.2,
                      reversal_resolution=1e-5)
    s = run_case(tmp_path, "hard_reversal", data)
    assert s["reversal_hydrodynamic_recovery_strain"] <= 2e-4
    assert 1.2 < s["reversal_hydrodynamic_peak_ratio"] < 1.9
    assert 3e-4 < s["reversal_hydrodynamic_peak_strain"] < 5e-3
    assert math.isfinite(s["reversal_contact_stress_initial"])
