"""Benbow-Bridgwater equation per geometry, unit conversion, CSV reading."""

import math

import numpy as np
import pytest

from pastex.bb import model as bbm
from pastex.bb.data import from_arrays, read_csv, unit_scale
from pastex.errors import InputError

PARAMS = np.array([0.2, 0.5, 0.6, 0.01, 0.03, 0.8])


def test_axisymmetric_is_the_general_form_for_a_round_die():
    d0, d, length = 20.0, 2.0, 16.0
    e = bbm.entry_factor("axisymmetric", d, d0)
    g = bbm.land_factor("axisymmetric", d, length)
    assert e == pytest.approx(2 * math.log(10.0))
    assert g == pytest.approx(32.0)
    area, perim, area0 = math.pi * d**2 / 4, math.pi * d, math.pi * d0**2 / 4
    assert bbm.entry_factor("general", None, die_area=area, barrel_area=area0) == pytest.approx(e)
    general = bbm.land_factor("general", None, length, die_area=area, die_perimeter=perim)
    assert general == pytest.approx(g)
    assert bbm.area_ratio("axisymmetric", d, d0) == pytest.approx(100.0)


def test_planar_factors_per_unit_depth():
    assert bbm.entry_factor("planar", 2.0, 20.0) == pytest.approx(math.log(10.0))
    assert bbm.land_factor("planar", 2.0, 16.0) == pytest.approx(16.0)
    assert bbm.area_ratio("planar", 2.0, 20.0) == pytest.approx(10.0)


def test_pressure_matches_seed_equation_6_1():
    v, d0, d, length = 3.0, 20.0, 2.0, 16.0
    s0, a, m, t0, b, n = PARAMS
    expected = 2 * (s0 + a * v**m) * math.log(d0 / d) + 4 * (t0 + b * v**n) * length / d
    got = bbm.pressure(PARAMS, [v], bbm.entry_factor("axisymmetric", d, d0),
                       bbm.land_factor("axisymmetric", d, length))
    assert got[0] == pytest.approx(expected, rel=1e-12)


def test_jacobian_matches_finite_differences():
    v = np.array([0.5, 1.0, 4.0])
    e, g = np.array([4.6, 4.6, 3.0]), np.array([8.0, 16.0, 30.0])
    jac = bbm.pressure_jacobian(PARAMS, v, e, g)
    h = 1e-7
    for i in range(6):
        dp = np.zeros(6)
        dp[i] = h
        fd = (bbm.pressure(PARAMS + dp, v, e, g) - bbm.pressure(PARAMS - dp, v, e, g)) / (2 * h)
        np.testing.assert_allclose(jac[:, i], fd, rtol=1e-6)


def test_convert_parameters_keeps_the_pressure():
    # MPa, mm/s -> Pa, m/s
    si, jac = bbm.convert_parameters(PARAMS, 1e-6, 1e3)
    v_mm_s, e, g = np.array([0.5, 7.0]), np.array([4.0, 4.0]), np.array([8.0, 30.0])
    p_mpa = bbm.pressure(PARAMS, v_mm_s, e, g)
    p_pa = bbm.pressure(si, v_mm_s * 1e-3, e, g)
    np.testing.assert_allclose(p_pa, p_mpa * 1e6, rtol=1e-12)
    back, _ = bbm.convert_parameters(si, 1e6, 1e-3)
    np.testing.assert_allclose(back, PARAMS, rtol=1e-12)
    # d alpha_new / d m = alpha_new ln(velocity_scale)
    assert jac[1, 2] == pytest.approx(si[1] * math.log(1e3))


def test_units_and_aliases(tmp_path):
    path = tmp_path / "d.csv"
    path.write_text("D [mm],L [mm],V [mm/min],P [bar],d0 [mm]\n"
                    "2,8,60,10,20\n2,16,120,20,20\n")
    data = read_csv(path)
    assert data.geometry == "axisymmetric"
    np.testing.assert_allclose(data.velocity, [1e-3, 2e-3])
    np.testing.assert_allclose(data.pressure, [1e6, 2e6])
    np.testing.assert_allclose(data.land, [16.0, 32.0])
    assert data.units == {"velocity": "mm/min", "pressure": "bar", "length": "mm"}
    assert unit_scale("pressure", "MPa", "x") == ("MPa", 1e6)
    assert unit_scale("area", "mm^2", "x")[1] == pytest.approx(1e-6)


def test_ram_velocity_is_converted_by_the_area_ratio():
    die = from_arrays("axisymmetric", 2.0, [8.0, 16.0], [1.0, 1.0], [1.0, 2.0], 20.0,
                      velocity_kind="ram")
    np.testing.assert_allclose(die.velocity, [100.0, 100.0])
    slot = from_arrays("planar", 2.0, [8.0, 16.0], [1.0, 1.0], [1.0, 2.0], 20.0,
                       velocity_kind="ram")
    np.testing.assert_allclose(slot.velocity, [10.0, 10.0])


def test_dimensionless_passes_through(tmp_path):
    path = tmp_path / "sweep.csv"
    path.write_text("die_width [-],die_length [-],velocity [-],pressure [-],barrel_width [-]\n"
                    "10,40,0.1,3.5,60\n")
    data = read_csv(path)
    assert data.units == {"length": "-", "velocity": "-", "pressure": "-"}
    assert data.velocity[0] == 0.1 and data.pressure[0] == 3.5
    assert data.entry[0] == pytest.approx(math.log(6.0))


def test_general_geometry_from_areas_and_shapes(tmp_path):
    path = tmp_path / "g.csv"
    path.write_text("die_area [mm^2],die_perimeter [mm],barrel_area [mm^2],die_length [mm],"
                    "velocity [mm/s],pressure [MPa]\n4,8,400,10,1,2\n")
    data = read_csv(path)
    assert data.geometry == "general"
    assert data.entry[0] == pytest.approx(math.log(100.0))
    assert data.land[0] == pytest.approx(20.0)
    mixed = tmp_path / "m.csv"
    mixed.write_text("shape,die_size [mm],barrel_diameter [mm],barrel_width [mm],die_length [mm],"
                     "velocity [mm/s],pressure [MPa]\naxisymmetric,2,20,,8,1,2\n")
    data = read_csv(mixed, geometry="general")
    assert data.entry[0] == pytest.approx(2 * math.log(10.0))
    assert data.land[0] == pytest.approx(16.0)


def test_header_unit_conflicting_with_flag_is_refused(tmp_path):
    path = tmp_path / "d.csv"
    path.write_text("die_diameter [mm],die_length [mm],velocity [mm/s],pressure [MPa]\n2,8,1,1\n")
    with pytest.raises(InputError, match="pressure.*--pressure-unit"):
        read_csv(path, barrel=20, pressure_unit="kPa")
