"""Critical-load friction on the rheometer: the frictionless branch at low stress.

150 spheres at phi = 0.52, mu_p = 1, CI-sized (h_min = 0.01 d_ij, strain 1.2;
about 12 s per run on one core). The same packing is sheared three times:
with friction on every contact (F_CL = 0), with a critical load far above
every contact force (F_CL = 1e6: the critical-load model's frictionless
branch, gdot/gdot_0 ~ 5e-7) and with mu_p = 0. Measured (docs/critical-load.md):
eta_r 72.2 against 7.90 (contact shares 0.96 and 0.49; too short a run to be
steady, but the branches are a factor 9 apart), and the large critical load
reproduces mu_p = 0 to 5e-15 over 269,952 steps.
"""

import pytest

from pastex.scenes import load_case, rheometer


def _run(tmp_path, name, contact):
    data = {"scene": "rheometer", "seed": 3,
            "particles": {"count": 150, "volume_fraction": 0.52},
            "contact": {"stiffness": 1.0e4, **contact},
            "lubrication": {"viscosity": 1.0, "model": "full", "h_min": 0.01},
            "shear": {"rate": 0.1, "strain": 1.2, "average_from": 0.5,
                      "samples_per_strain": 40},
            "time": {"stokes_max": 0.05}}
    out = tmp_path / name
    out.mkdir()
    return rheometer.run(load_case(data=data)[1], out, quiet=True)


def test_large_critical_load_gives_the_frictionless_branch(tmp_path):
    frictional = _run(tmp_path, "fcl0", {"friction": 1.0})
    clm = _run(tmp_path, "fcl_large", {"friction": 1.0, "critical_load": 1.0e6})
    smooth = _run(tmp_path, "mu0", {"friction": 0.0})
    eta_f, eta_clm = frictional["relative_viscosity"], clm["relative_viscosity"]
    assert eta_clm > 1.0
    # the frictionless branch is several times less viscous at phi = 0.52
    assert eta_f > 3.0 * eta_clm, (eta_f, eta_clm)
    assert frictional["contact_shear_fraction"] > clm["contact_shear_fraction"]
    # the particles touch, but no contact is pressed beyond F_CL
    assert clm["contacts_per_particle"] > 0.1, clm["contacts_per_particle"]
    assert clm["frictional_contact_share"] == 0.0
    assert "frictional_contact_share" not in frictional     # no critical load, no count
    # no contact reaches F_CL: the run is that of mu_p = 0 (same packing, same steps)
    assert clm["steps"] == smooth["steps"]
    assert eta_clm == pytest.approx(smooth["relative_viscosity"], rel=1e-9)
