"""Rheometer scene: small periodic-shear runs checked against physics.

CI-sized: a few hundred particles, h_min = 0.01 d_ij (steady rheology does not
depend on h_min, seed chapter 4; it makes the lubrication step 10x larger).
"""

import json
import math

import numpy as np
import pytest

from pastex.cli import main
from pastex.scenes import load_case, rheometer


def small_case(**over):
    data = {
        "scene": "rheometer",
        "seed": 3,
        "particles": {"count": 200, "volume_fraction": 0.50},
        "contact": {"stiffness": 1.0e4, "friction": 1.0},
        "lubrication": {"viscosity": 1.0, "model": "full", "h_min": 0.01},
        "shear": {"rate": 0.1, "strain": 1.5, "average_from": 0.4, "samples_per_strain": 40},
        "time": {"stokes_max": 0.05},
    }
    for sec, vals in over.items():
        data.setdefault(sec, {}).update(vals)
    return load_case(data=data)[1]


@pytest.fixture(scope="module")
def steady(tmp_path_factory):
    out = tmp_path_factory.mktemp("steady")
    summary = rheometer.run(small_case(), out, quiet=True)
    return summary, out


def test_steady_viscosity_and_contact_share(steady):
    s, _ = steady
    assert math.isfinite(s["relative_viscosity"]) and s["relative_viscosity"] > 1.0
    assert 0.0 < s["contact_shear_fraction"] < 1.0
    assert s["particle_pressure"] > 0.0
    assert 0.0 < s["stress_ratio"] < 2.0
    assert s["stokes_number"] <= 0.05 * (1 + 1e-12)
    assert abs(s["volume_fraction"] - 0.50) < 1e-9
    for key in ("volume_fraction", "shear_rate", "stokes_number", "reduced_shear_rate",
                "relative_viscosity", "contact_shear_fraction", "stress_ratio",
                "particle_pressure", "n_particles", "steps", "wall_time_s"):
        assert key in s


def test_steady_window_reports_steady(tmp_path):
    """Past the start-up (strains 0.8-2, 48 samples) the stress of a box of 300
    hard spheres (reduced rate 3e-4) at phi = 0.45 holds within ~10% per quarter
    strain: steady, and nothing is warned about it. (Denser small boxes wander
    by up to 25% over a strain of ~1, which a window this short cannot tell
    from a drift: docs/rheometer.md.)"""
    case = small_case(particles={"count": 300, "volume_fraction": 0.45},
                      contact={"stiffness": 1.0e5}, time={"stokes_max": 0.1},
                      shear={"strain": 2.0})
    s = rheometer.run(case, tmp_path, quiet=True)
    assert s["averaged_samples"] >= 48 and not s["window_too_short"]
    assert s["steady"] is True, s["steady_detail"]
    assert s["steady_detail"].startswith("shear stress ")
    assert math.isfinite(s["relative_viscosity_stderr"])
    assert s["relative_viscosity_stderr"] < 0.1 * s["relative_viscosity"]
    assert s["warnings"] == []


def test_start_up_window_is_not_steady(tmp_path, capsys):
    """Averaged from the packing on, the window holds the stress building up."""
    case = small_case(shear={"strain": 0.3, "average_from": 0.0, "samples_per_strain": 100})
    s = rheometer.run(case, tmp_path, quiet=True)
    assert s["averaged_samples"] == 30 and not s["window_too_short"]
    assert s["steady"] is False, s["steady_detail"]
    warning = [w for w in s["warnings"] if w.startswith("not steady")]
    assert len(warning) == 1 and "shear.strain" in warning[0]
    assert warning[0] in capsys.readouterr().err


def test_run_too_short_to_average_is_flagged(tmp_path, capsys):
    """``shear.strain = 1e-12``: one sample. Exit 0, but the summary says the
    window was too short, and so does stderr, even with --quiet."""
    case = tmp_path / "short.toml"
    case.write_text('scene = "rheometer"\n[particles]\ncount = 60\nvolume_fraction = 0.4\n'
                    '[lubrication]\nh_min = 0.01\n[shear]\nstrain = 1e-12\n'
                    '[time]\nstokes_max = 0.05\n')
    out = tmp_path / "run"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["averaged_samples"] == 1 and s["window_too_short"] is True
    assert s["steady"] is False and "too short" in s["steady_detail"]
    assert s["relative_viscosity_stderr"] is None
    warning = [w for w in s["warnings"] if "fewer than the 16" in w]
    assert len(warning) == 1 and "shear.strain" in warning[0]
    assert warning[0] in capsys.readouterr().err


def test_stress_parts_sum_to_lammps_pair_virial(steady):
    """Contact + hydrodynamic stress equals LAMMPS's total pair virial."""
    s, out = steady
    rows = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True,
                         dtype=None, encoding=None)
    scale = np.abs(rows["pressure"]).max()
    assert s["max_pair_virial_residual"] <= 1e-10 * scale
    # the total is the sum of its parts, sample by sample (CSV keeps 10 digits)
    total = (rows["contact_shear_stress"] + rows["hydrodynamic_shear_stress"]
             + rows["kinetic_shear_stress"])
    assert np.allclose(total, rows["shear_stress"], rtol=1e-8, atol=1e-9 * scale)
    # kinetic stress is negligible at St << 1
    assert np.abs(rows["kinetic_shear_stress"][-5:]).max() < 0.05 * abs(s["shear_stress"])


def test_dilute_suspension_is_hydrodynamic(tmp_path):
    """Far below jamming (phi = 0.3) contacts are rare: the shear stress is
    viscous (positive) and mostly hydrodynamic."""
    case = small_case(particles={"volume_fraction": 0.30, "count": 200}, shear={"strain": 0.2})
    s = rheometer.run(case, tmp_path, quiet=True)
    assert s["hydrodynamic_shear_stress"] > 0
    assert s["contact_shear_fraction"] < 0.5


def test_rate_independence_at_small_stokes(tmp_path):
    """Relative viscosity independent of the rate in the viscous, hard regime."""
    fixed_density = {"density": 0.5, "stokes_max": 0.06}
    runs = {}
    for name, rate in (("fast", 0.1), ("slow", 0.05)):
        (tmp_path / name).mkdir()
        runs[name] = rheometer.run(small_case(shear={"rate": rate}, time=fixed_density),
                                   tmp_path / name, quiet=True)
    a, b = runs["fast"], runs["slow"]
    assert a["stokes_number"] == pytest.approx(2 * b["stokes_number"])
    assert b["relative_viscosity"] == pytest.approx(a["relative_viscosity"], rel=0.2)


def test_cli_run_writes_outputs(tmp_path):
    case = tmp_path / "c.toml"
    case.write_text('scene = "rheometer"\n[particles]\ncount = 60\nvolume_fraction = 0.4\n'
                    '[lubrication]\nh_min = 0.01\n[shear]\nstrain = 0.05\n'
                    'samples_per_strain = 100\n[time]\nstokes_max = 0.05\n'
                    '[output]\ndump_interval = 0.025\n')
    out = tmp_path / "run"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["n_particles"] == 60
    assert (out / "timeseries.csv").read_text().startswith("phase,strain")
    assert (out / "particles_shear.lammpstrj").stat().st_size > 0
    # the case's [particles] (a deprecated spelling) is stored as [paste]
    assert json.loads((out / "case.json").read_text())["paste"]["count"] == 60
    # a second run into the same directory is refused, the first kept
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 2
    assert (out / "summary.json").exists()


def test_hardness_estimate_and_soft_warning():
    """Overlap P d^2/kn against h_min d_ij, and the stiffness the time step allows."""
    from types import SimpleNamespace as NS

    from pastex.engine.timestep import soft_warning
    from pastex.scenes.rheometer import hardness

    def case(kn):
        return NS(particles=NS(diameters=[1.0, 1.4]), contact=NS(stiffness=kn),
                  lubrication=NS(h_min=1e-3))

    plan = NS(dt_contact=4e-4, dt_lubrication=1e-5)
    # the seed-like mu_p = 1 point near phi_c at kn = 1e4: P ~ 130 -> overlap 0.013 d,
    # 26 times the floor h_min d_ij = 5e-4 d
    soft = hardness(case(1e4), plan, 130.0)
    assert soft["overlap_estimate"] == pytest.approx(0.013)
    assert soft["overlap_over_h_min"] == pytest.approx(26.0)
    # dt_contact ~ kn^-1/2: it meets dt_lubrication at kn (4e-4 / 1e-5)^2
    assert soft["stiffness_free_up_to"] == pytest.approx(1e4 * 1600.0)
    msg = soft_warning(soft)
    assert msg and "contact.stiffness" in msg and "1.6e+07" in msg
    hard = hardness(case(2e7), NS(dt_contact=4e-4 * (1e4 / 2e7) ** 0.5, dt_lubrication=1e-5), 130.0)
    assert hard["overlap_over_h_min"] < 0.1 and soft_warning(hard) is None
    # already contact-limited: no free stiffness beyond the present one
    assert hardness(case(1e4), NS(dt_contact=1e-6, dt_lubrication=1e-5), 1.0)[
        "stiffness_free_up_to"] == 1e4


def test_reversal_protocol_small(tmp_path):
    """Shear, stop, reverse (seed 4.2-4.3) on a small box: at cessation the
    contact stress relaxes; right after the reversal the hydrodynamic stress
    has the new sign and dominates the contacts (seed 4.3.2)."""
    case = small_case(shear={"protocol": "reversal", "strain_forward": 0.8,
                             "rest_strain": 0.1, "strain_reverse": 0.05,
                             "reversal_resolution": 1e-4})
    (tmp_path / "rev").mkdir()
    s = rheometer.run(case, tmp_path / "rev", quiet=True)
    rows = np.genfromtxt(tmp_path / "rev" / "timeseries.csv", delimiter=",", names=True,
                         dtype=None, encoding=None)
    phase = rows["phase"].astype(str)
    tau_c = s["contact_shear_stress"]
    assert s["hydrodynamic_shear_stress"] > 0 and tau_c > 0
    rest = rows[phase == "rest"]
    assert abs(rest["contact_shear_stress"][-1]) < 0.1 * tau_c
    assert abs(rest["hydrodynamic_shear_stress"][-1]) < 0.1 * s["hydrodynamic_shear_stress"]
    rev = rows[phase == "reverse"]
    early = rev[rev["phase_strain"] <= 1e-3]
    assert early.size >= 3
    assert np.all(early["hydrodynamic_shear_stress"] < 0)
    hydrodynamic = np.abs(early["hydrodynamic_shear_stress"])
    assert np.all(hydrodynamic > np.abs(early["contact_shear_stress"]))
    for key in ("reversal_hydrodynamic_peak_ratio", "reversal_hydrodynamic_peak_strain",
                "reversal_hydrodynamic_ratio_at_1e-04", "reversal_hydrodynamic_ratio_at_1e-03"):
        assert math.isfinite(s[key]), key
    assert s["reversal_hydrodynamic_peak_ratio"] >= s["reversal_hydrodynamic_ratio_at_1e-03"]


def test_reset_velocities_false_keeps_the_flow_at_cessation(tmp_path):
    """``shear.reset_velocities = false``: at cessation the particles keep the
    streaming profile and coast (a kinetic pressure ~ rho gdot^2 L^2 / 12 that
    lubrication then damps); with the reset (the default) they start from rest."""
    kinetic = {}
    for reset in (True, False):
        case = small_case(shear={"protocol": "reversal", "strain_forward": 0.3,
                                 "rest_strain": 0.05, "strain_reverse": 0.01,
                                 "reversal_resolution": 1e-3, "reset_velocities": reset})
        out = tmp_path / f"reset_{reset}"
        out.mkdir()
        rheometer.run(case, out, quiet=True)
        rows = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True,
                             dtype=None, encoding=None)
        rest = rows[rows["phase"].astype(str) == "rest"]
        kinetic[reset] = rest["kinetic_pressure"]
    # averaged over the first interval (strain 1e-3 at the old rate) the coasting
    # particles carry far more kinetic stress than the reset ones
    assert kinetic[False][0] > 10.0 * abs(kinetic[True][0])
    # and lubrication damps the coasting over the rest period
    assert kinetic[False][-1] < 0.1 * kinetic[False][0]
