"""Pressure drop of a fixed bed in the barrel + die with an imposed inflow."""

import numpy as np
import pytest

from pastex.geometries.die_mesh import square_entry_die_mesh
from pastex.solvers.darcy import (DarcySolver, FixedPressure, KozenyCarman,
                                  PrescribedFlux)
from pastex.solvers.fixed_bed import (die_pressure_drop, richardson,
                                      series_pressure_drop)

MU, FLOW, PHI = 1.3, 0.7, 0.55
MODEL = KozenyCarman(1.0)
K = float(MODEL(PHI))


def drop(geometry, cell_size, grading=None):
    return die_pressure_drop(*geometry, cell_size, MODEL, MU, FLOW,
                             volume_fraction=PHI, grading=grading)


@pytest.mark.parametrize("grading", [None, 3.0])
def test_short_die_against_richardson_reference(grading):
    # Seed-like proportions W0/W = 4, L/W = 2: the entry matters (~10%).
    geometry = (8.0, 8.0, 2.0, 4.0)
    drops = [drop(geometry, h, grading) for h in (0.5, 0.25, 0.125, 0.0625)]
    reference, order = richardson(drops)
    # Re-entrant 270-degree corners: p ~ r^(2/3), so the drop converges at
    # about 4/3, not 2 (uniform cells; grading toward the corners helps).
    assert 1.15 < order < 1.75
    assert abs(drops[1] / reference - 1.0) < 0.01
    series = series_pressure_drop(*geometry, K, MU, FLOW)
    assert reference / series - 1.0 > 0.05   # the contraction adds resistance


def test_long_die_matches_series_resistance():
    # L/W = 20: the contraction adds < 2% to barrel + land in series.
    geometry = (8.0, 8.0, 2.0, 40.0)
    ratio = drop(geometry, 0.25) / series_pressure_drop(*geometry, K, MU,
                                                        FLOW)
    assert 1.0 < ratio < 1.02   # the entry can only add resistance


def test_straight_channel_is_exact():
    # No contraction: uniform flow, linear pressure, exact on any mesh.
    geometry = (4.0, 10.0, 4.0, 5.0)
    assert drop(geometry, 1.0) == pytest.approx(
        series_pressure_drop(*geometry, K, MU, FLOW), rel=1e-10)


def test_all_inflow_leaves_through_the_exit():
    mesh = square_entry_die_mesh(8.0, 8.0, 2.0, 4.0, 0.5)
    solver = DarcySolver(mesh, MU, MODEL,
                         boundaries={"outlet": FixedPressure(0.0),
                                     "inlet": PrescribedFlux(flow_rate=FLOW)})
    solver.solve(np.full(solver.n_cells, PHI), 0.0)
    assert solver.boundary_flow("outlet") == pytest.approx(FLOW, rel=1e-10)
    assert solver.boundary_flow("inlet") == pytest.approx(-FLOW, rel=1e-12)
