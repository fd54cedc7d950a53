"""Time step and mass from physics (DESIGN section 2)."""

import math

import pytest

from pastex.engine.forcefield import ContactModel, LubricationModel
from pastex.engine.lubrication import squeeze_resistance
from pastex.engine.timestep import (kissing_number, lubrication_time_step, plan_time_step,
                                    sphere_mass)
from pastex.errors import InputError, RunFailed
from pastex.scenes import load_case, rheometer


def test_kissing_number_of_equal_spheres_is_12():
    assert kissing_number(1.0, 1.0) == 12
    assert kissing_number(1.4, 1.0) > 12 > kissing_number(1.0, 1.4)


def test_equal_sphere_bound_is_half_m_over_sum_of_dashpots():
    lub = LubricationModel(viscosity=2.0, h_min=1e-3)
    rho = 0.7
    c = float(squeeze_resistance(1.0, 1.0, 1e-3 * 0.5, 1e-3, viscosity=2.0))
    expected = 0.5 * sphere_mass(1.0, rho) / (12 * c)
    assert lubrication_time_step([1.0], rho, lub) == pytest.approx(expected, rel=1e-12)
    # walls (frozen) relax the bound for a one-species suspension of equal spheres
    assert lubrication_time_step([1.0], rho, lub, frozen_diameters=(0.5,)) <= expected


def test_density_from_stokes_bound_and_refusal_of_large_dt():
    contact = ContactModel(stiffness=1e4, friction=1.0)
    lub = LubricationModel(viscosity=1.0, h_min=1e-3)
    plan = plan_time_step([1.0, 1.4], contact, lub, rate=0.1, stokes_max=0.02)
    assert plan.stokes_number == pytest.approx(0.02)
    assert plan.density == pytest.approx(0.02 * 1.0 / 0.1)
    assert plan.limited_by == "lubrication"
    assert plan.dt == pytest.approx(min(plan.dt_contact, plan.dt_lubrication))
    assert plan.steps_per_strain == pytest.approx(1 / (0.1 * plan.dt))
    with pytest.raises(InputError, match="exceeds the stability limit"):
        plan_time_step([1.0, 1.4], contact, lub, 0.1, 0.02, dt=2 * plan.dt)
    ok = plan_time_step([1.0, 1.4], contact, lub, 0.1, 0.02, dt=0.5 * plan.dt)
    assert ok.dt == 0.5 * plan.dt
    with pytest.raises(InputError, match="St = "):
        plan_time_step([1.0, 1.4], contact, lub, 0.1, 0.02, density=1.0)
    # contact limit: t_c / 25 for two small spheres
    m = sphere_mass(1.0, plan.density)
    assert plan.dt_contact == pytest.approx(math.pi * math.sqrt(0.5 * m / 1e4) / 25)


def _short_shear(tmp_path, factor, monkeypatch):
    import pastex.engine.timestep as ts

    orig = ts.lubrication_time_step
    monkeypatch.setattr(ts, "lubrication_time_step", lambda *a, **k: factor * orig(*a, **k))
    case = load_case(data={
        "scene": "rheometer", "seed": 5,
        "particles": {"count": 150, "volume_fraction": 0.55},
        "lubrication": {"h_min": 1e-3},
        "shear": {"strain": 0.02, "samples_per_strain": 200},
        "time": {"stokes_max": 0.05}})[1]
    return rheometer.run(case, tmp_path, quiet=True)


def test_lubrication_bound_is_stable_and_far_above_it_is_not(tmp_path, monkeypatch):
    """At the bound the run is stable; at 256x the bound it blows up
    (the bound is conservative, but a limit exists: docs/time-step.md)."""
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    s = _short_shear(tmp_path / "a", 1.0, monkeypatch)
    assert math.isfinite(s["relative_viscosity"]) and s["relative_viscosity"] > 1
    with pytest.raises(RunFailed, match="unstable"):
        _short_shear(tmp_path / "b", 256.0, monkeypatch)
