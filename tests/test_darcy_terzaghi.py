"""Terzaghi 1D consolidation (continuum, elastic skeleton) vs the series."""

import numpy as np
import pytest

from pastex.solvers.terzaghi import (simulate_terzaghi, terzaghi_degree,
                                     terzaghi_pressure, time_factor_steps)


def test_series_landmarks():
    # U = 0.5 at T_v ~ 0.197 and U = 0.9 at T_v ~ 0.848 (textbook values).
    assert terzaghi_degree(0.197) == pytest.approx(0.5, abs=1e-3)
    assert terzaghi_degree(0.848) == pytest.approx(0.9, abs=1e-3)
    # Early times: U = 2 sqrt(T_v / pi).
    assert terzaghi_degree(1e-3) == pytest.approx(2 * np.sqrt(1e-3 / np.pi),
                                                  rel=1e-6)
    # Pressure: zero at the drained face, p0 deep down at early times.
    assert terzaghi_pressure(np.array([0.0]), 0.01)[0] == pytest.approx(0.0)
    assert terzaghi_pressure(np.array([1.0]), 0.01, 2.0)[0] == pytest.approx(
        2.0, rel=1e-9)


def test_time_levels_reach_the_end():
    levels = time_factor_steps(1e-5, 1.02, 0.01, 2.0)
    assert levels[-1] == 2.0 and np.all(np.diff(levels) > 0)
    assert np.diff(levels).max() <= 0.01 + 1e-15


@pytest.mark.parametrize("storage, modulus", [(0.0, 1.0), (0.0, 40.0),
                                              (0.5, 1.0), (0.05, 40.0)])
def test_consolidation_matches_series(storage, modulus):
    run = simulate_terzaghi(storage=storage, oedometric_modulus=modulus,
                            load=3.0, permeability=0.2, viscosity=0.5,
                            height=2.0)
    assert run.initial_pressure == pytest.approx(3.0 / (1 + storage * modulus))
    assert run.consolidation_coefficient == pytest.approx(
        0.2 / (0.5 * (1 / modulus + storage)))
    p_err, u_err = run.max_error(0.01, 2.0)
    assert p_err <= 0.005
    assert u_err <= 0.005
    # The run really consolidates: U passes 0.5 near T_v = 0.197.
    t50 = np.interp(0.5, run.degree, run.time_factor)
    assert t50 == pytest.approx(0.197, rel=0.02)


def test_wrong_storage_is_detected():
    # The same run compared against the S = 0 series must fail the 0.5%
    # criterion: the check has teeth.
    run = simulate_terzaghi(storage=0.5)
    wrong = np.array([terzaghi_pressure(run.depth, tv * 1.5, 1.0)
                      for tv in run.time_factor])
    sel = run.time_factor >= 0.01
    assert np.abs(run.pressure[sel] - wrong[sel]).max() > 0.05


def test_consolidation_example_writes_png_and_meets_tolerance(tmp_path):
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    path = root / "examples" / "consolidation.py"
    spec = importlib.util.spec_from_file_location("consolidation_example",
                                                  path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    result = example.main(out=tmp_path)
    assert result["png"].stat().st_size > 10000
    for storage in (0.0, 0.5):
        assert result[storage][0] <= 0.005
