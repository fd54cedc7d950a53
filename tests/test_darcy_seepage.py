"""Seepage faces: fluid seeps out at the outside pressure, none is drawn in."""

import numpy as np
import pytest

from pastex.geometries.die_mesh import rectangle_mesh, square_entry_die_mesh
from pastex.solvers.darcy import (ConstantPermeability, DarcySolver, FixedPressure,
                                  SeepageFace)

MU, K = 0.5, 0.02


def bar(right_pressure, left=SeepageFace(0.0)):
    mesh = rectangle_mesh(4.0, 1.0, 16, 2)
    return DarcySolver(mesh, MU, ConstantPermeability(K),
                       boundaries={"left": left, "right": FixedPressure(right_pressure)})


def test_an_outflowing_seepage_face_is_a_fixed_pressure():
    # p = 1 at the right end pushes fluid out through the left: both
    # conditions give the same linear profile and flow k/mu dp/L A
    seep, fixed = bar(1.0), bar(1.0, FixedPressure(0.0))
    p_seep, p_fixed = seep.solve(0.5), fixed.solve(0.5)
    np.testing.assert_allclose(p_seep, p_fixed, rtol=1e-12)
    x = seep.cell_centers[:, 0]
    np.testing.assert_allclose(p_seep, x / 4.0, rtol=1e-10)
    assert seep.boundary_flow("left") == pytest.approx(K / MU * 1.0 / 4.0 * 1.0, rel=1e-10)
    assert len(seep.seepage_open) == 2


def test_a_seepage_face_under_suction_closes():
    # p = -1 at the right end: a reservoir at the left would feed fluid in
    # (linear profile, inflow); a seepage face closes and the suction
    # spreads through the whole bar with no flow at all
    reservoir, seep = bar(-1.0, FixedPressure(0.0)), bar(-1.0)
    assert reservoir.solve(0.5).min() < -0.5 and reservoir.boundary_flow("left") < 0
    p = seep.solve(0.5)
    np.testing.assert_allclose(p, -1.0, rtol=1e-12)
    assert seep.boundary_flow("left") == 0.0
    assert len(seep.seepage_open) == 0


def test_complementarity_on_a_die_exit_with_mixed_sources():
    # a die whose upstream half expels fluid and whose die land draws it
    # (dilation): every open exit face carries outflow, every closed one
    # holds its cell at or below the outside pressure, and the volume
    # balance closes with the faces found
    mesh = square_entry_die_mesh(barrel_width=8.0, barrel_length=8.0, die_width=4.0,
                                 die_length=6.0, cell_size=0.5)
    solver = DarcySolver(mesh, MU, ConstantPermeability(K),
                         boundaries={"outlet": SeepageFace(0.0)})
    x, y = solver.cell_centers.T
    source = np.where(x < 8.0, 2e-3, 0.0) - np.where((x > 11.0) & (y > 0.0), 2e-2, 0.0)
    p = solver.solve(0.5, source)
    outlet = solver.boundary_faces["outlet"]
    cells = solver._c1[outlet]
    open_ = np.isin(outlet, solver.seepage_open)
    assert 0 < open_.sum() < len(outlet)        # the test splits the exit
    flux = solver.face_flux()[outlet]
    assert np.all(flux[open_] >= -1e-14)
    assert np.all(p[cells[~open_]] <= 1e-12)
    assert np.all(flux[~open_] == 0.0)
    produced = float(np.sum(source * solver.cell_volumes))
    assert solver.boundary_flow("outlet") == pytest.approx(produced, rel=1e-9)
    # the reservoir exit draws fluid in through the same faces
    reservoir = DarcySolver(mesh, MU, ConstantPermeability(K),
                            boundaries={"outlet": FixedPressure(0.0)})
    reservoir.solve(0.5, source)
    assert reservoir.face_flux()[outlet].min() < 0
