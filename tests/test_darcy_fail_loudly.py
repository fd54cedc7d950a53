"""The Darcy solver refuses ill-posed problems instead of returning garbage."""

import meshio
import numpy as np
import pytest

from pastex.errors import InputError
from pastex.geometries.die_mesh import rectangle_mesh
from pastex.solvers.darcy import (ConstantPermeability, DarcySolver, FixedPressure,
                                  MeshConsistencyWarning)


def _channel(nx=20, ny=4):
    mesh = rectangle_mesh(20.0, 4.0, nx, ny)
    return DarcySolver(mesh, 1.0, ConstantPermeability(1.0),
                       boundaries={"right": FixedPressure(0.0), "left": FixedPressure(1.0)})


def test_island_cut_off_by_inactive_cells_is_named():
    solver = _channel()
    x = solver.cell_centers[:, 0]
    # a band of inactive cells at 5 < x < 7 cuts the part x < 5 off from the
    # exit; the left boundary is inactive too, so that piece floats
    active = ~((x > 5) & (x < 7)) & (x > 1)
    solver.set_active(active)
    with pytest.raises(InputError, match=r"active region .* cells around x = 3"):
        solver.solve(0.5, source=1.0)


def test_anchored_pieces_solve():
    solver = _channel()
    x = solver.cell_centers[:, 0]
    solver.set_active(~((x > 5) & (x < 7)))     # both pieces touch a fixed pressure
    p = solver.solve(0.5)
    assert np.all(np.isfinite(p)) and np.abs(p).max() <= 1.0 + 1e-9


def test_second_mesh_piece_is_refused():
    a = rectangle_mesh(4.0, 4.0, 4, 4)
    b = rectangle_mesh(4.0, 4.0, 4, 4, origin=(10.0, 0.0))
    quads = np.concatenate([a.cells[0].data, b.cells[0].data + len(a.points)])
    lines = np.concatenate([a.cells[1].data, b.cells[1].data + len(a.points)])
    sets = {"right": [np.zeros(0, int), np.concatenate(
        [a.cell_sets["right"][1], b.cell_sets["right"][1] + len(a.cells[1].data)])],
        "left": [np.zeros(0, int), a.cell_sets["left"][1]]}
    mesh = meshio.Mesh(np.concatenate([a.points, b.points]), [("quad", quads), ("line", lines)],
                       cell_sets=sets)
    solver = DarcySolver(mesh, 1.0, ConstantPermeability(1.0),
                         boundaries={"left": FixedPressure(0.0)})
    with pytest.raises(InputError, match="touches no fixed-pressure boundary"):
        solver.solve(0.5, source=1.0)


def test_skewed_quads_warn():
    mesh = rectangle_mesh(4.0, 4.0, 4, 4)
    pts = mesh.points.copy()
    pts[:, 0] += 0.3 * pts[:, 1]           # shear the grid: parallelograms
    mesh = meshio.Mesh(pts, mesh.cells, cell_sets=mesh.cell_sets)
    with pytest.warns(MeshConsistencyWarning, match="not orthogonal"):
        DarcySolver(mesh, 1.0, ConstantPermeability(1.0),
                    boundaries={"right": FixedPressure(0.0)})


def test_rectangles_do_not_warn(recwarn):
    _channel()
    assert not [w for w in recwarn if issubclass(w.category, MeshConsistencyWarning)]
