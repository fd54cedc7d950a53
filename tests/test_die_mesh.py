"""Square-entry die and rectangle meshes: geometry and named boundary sets."""

import numpy as np
import pytest

from pastex.errors import InputError
from pastex.geometries.die_mesh import rectangle_mesh, square_entry_die_mesh


def edge_lengths(mesh, name):
    lines = mesh.cells[1].data[mesh.cell_sets[name][1]]
    d = mesh.points[lines[:, 1]] - mesh.points[lines[:, 0]]
    return np.linalg.norm(d, axis=1), 0.5 * (mesh.points[lines[:, 0]]
                                             + mesh.points[lines[:, 1]])


def quad_areas(mesh):
    p, q = mesh.points, mesh.cells[0].data
    x, y = p[q, 0], p[q, 1]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=1)
                        - np.roll(x, -1, axis=1) * y, axis=1)


@pytest.mark.parametrize("grading", [None, 3.0])
def test_die_geometry_and_sets(grading):
    w0, lb, w, ld = 32.0, 50.0, 8.0, 24.0
    mesh = square_entry_die_mesh(w0, lb, w, ld, 2.0, grading=grading)
    assert [b.type for b in mesh.cells] == ["quad", "line"]
    areas = quad_areas(mesh)
    assert np.all(areas > 0)                        # counter-clockwise
    assert areas.sum() == pytest.approx(w0 * lb + w * ld, rel=1e-12)
    expected = {"inlet": w0, "outlet": w, "barrel_wall": 2 * lb,
                "entry_wall": w0 - w, "die_wall": 2 * ld}
    for name, length in expected.items():
        lengths, mid = edge_lengths(mesh, name)
        assert lengths.sum() == pytest.approx(length, rel=1e-12), name
    assert np.all(edge_lengths(mesh, "inlet")[1][:, 0] == 0.0)
    assert np.allclose(edge_lengths(mesh, "outlet")[1][:, 0], lb + ld)
    walls = set(mesh.cell_sets["walls"][1])
    parts = [set(mesh.cell_sets[n][1]) for n in
             ("barrel_wall", "entry_wall", "die_wall")]
    assert walls == set().union(*parts)
    everything = set().union(walls, mesh.cell_sets["inlet"][1],
                             mesh.cell_sets["outlet"][1])
    assert everything == set(range(len(mesh.cells[1].data)))
    # The 2D block of every set is empty (the documented convention).
    assert all(len(v[0]) == 0 for v in mesh.cell_sets.values())


def test_grading_refines_toward_the_entry_corners():
    mesh = square_entry_die_mesh(32.0, 50.0, 8.0, 24.0, 2.0, grading=4.0)
    areas = quad_areas(mesh)
    c = mesh.points[mesh.cells[0].data].mean(axis=1)
    corner = np.linalg.norm(c[:, :2] - [50.0, 4.0], axis=1)
    assert areas[np.argmin(corner)] < areas.mean() / 4.0
    # Largest over smallest cell size along an edge: the requested ratio
    # (up to the discrete end cells).
    lengths, _ = edge_lengths(mesh, "barrel_wall")
    assert 3.0 < lengths.max() / lengths.min() < 4.5


def test_straight_channel_and_rectangle():
    mesh = square_entry_die_mesh(4.0, 3.0, 4.0, 2.0, 0.5)
    assert len(mesh.cell_sets["entry_wall"][1]) == 0
    # The empty set is still a known boundary name for the solver.
    from pastex.solvers.darcy import DarcySolver, NoFlux
    solver = DarcySolver(mesh, 1.0, boundaries={"entry_wall": NoFlux(),
                                                "outlet": NoFlux(),
                                                "inlet": NoFlux()},
                         storage=1.0)
    solver.solve(0.5, 0.0, dt=1.0)
    assert solver.boundary_flow("entry_wall") == 0.0
    assert quad_areas(mesh).sum() == pytest.approx(20.0)
    rect = rectangle_mesh(2.0, 6.0, 1, 12)
    assert len(rect.cells[0].data) == 12
    for name, n in {"left": 12, "right": 12, "bottom": 1, "top": 1,
                    "walls": 2}.items():
        assert len(rect.cell_sets[name][1]) == n


@pytest.mark.parametrize("args, match", [
    ((8.0, 10.0, 9.0, 5.0, 1.0), "die_width"),
    ((8.0, -1.0, 2.0, 5.0, 1.0), "barrel_length"),
    ((8.0, 10.0, 2.0, 5.0, 0.0), "cell_size"),
])
def test_impossible_geometry(args, match):
    with pytest.raises(InputError, match=match):
        square_entry_die_mesh(*args)
