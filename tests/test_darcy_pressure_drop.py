"""Pressure drop of a fixed bed in the barrel + die with an imposed inflow."""

import numpy as np
import pytest

from pastex.geometries.die_mesh import square_entry_die_mesh
from pastex.solvers.darcy import (ConstantPermeability, DarcySolver,
                                  FixedPressure, KozenyCarman, PrescribedFlux)

MU, FLOW = 1.3, 0.7
PHI = 0.55
MODEL = KozenyCarman(1.0)
K = float(MODEL(PHI))


def pressure_drop(barrel_width, barrel_length, die_width, die_length,
                  cell_size, grading=None):
    mesh = square_entry_die_mesh(barrel_width, barrel_length, die_width,
                                 die_length, cell_size, grading=grading)
    solver = DarcySolver(mesh, MU, MODEL,
                         boundaries={"outlet": FixedPressure(0.0),
                                     "inlet": PrescribedFlux(flow_rate=FLOW)})
    solver.solve(np.full(solver.n_cells, PHI), 0.0)
    # All the imposed inflow leaves through the die exit.
    assert solver.boundary_flow("outlet") == pytest.approx(FLOW, rel=1e-9)
    return solver.boundary_pressure("inlet") - solver.boundary_pressure(
        "outlet")


def richardson(values, ratio=2.0):
    """Extrapolated limit and observed order from the three finest values."""
    a, b, c = values[-3:]
    order = np.log((a - b) / (b - c)) / np.log(ratio)
    return c + (c - b) / (ratio ** order - 1.0), order


@pytest.mark.parametrize("grading", [None, 3.0])
def test_short_die_against_richardson_reference(grading):
    # Seed-like proportions W0/W = 4, L/W = 2: the entry matters (~10%).
    geometry = (8.0, 8.0, 2.0, 4.0)
    sizes = [0.5, 0.25, 0.125, 0.0625]
    drops = [pressure_drop(*geometry, h, grading) for h in sizes]
    reference, order = richardson(drops)
    # Re-entrant 270-degree corners: p ~ r^(2/3), so the drop converges at
    # about 4/3, not 2 (uniform cells; grading toward the corners helps).
    assert 1.15 < order < 1.75
    assert abs(drops[1] / reference - 1.0) < 0.01
    series = FLOW * MU / K * (8.0 / 8.0 + 4.0 / 2.0)
    assert reference / series - 1.0 > 0.05   # the contraction adds resistance


def test_long_die_matches_series_resistance():
    # L/W = 20: the contraction adds < 2% to barrel + land in series.
    w0, lb, w, ld = 8.0, 8.0, 2.0, 40.0
    series = FLOW * MU / K * (lb / w0 + ld / w)
    drop = pressure_drop(w0, lb, w, ld, 0.25)
    assert abs(drop / series - 1.0) < 0.02
    assert drop > series   # the entry can only add resistance


def test_straight_channel_is_exact():
    # No contraction: a uniform flow, linear pressure, exact on any mesh.
    drop = pressure_drop(4.0, 10.0, 4.0, 5.0, 1.0)
    assert drop == pytest.approx(FLOW * MU / K * 15.0 / 4.0, rel=1e-10)
