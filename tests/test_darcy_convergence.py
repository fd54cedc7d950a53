"""Manufactured-solution convergence of the Darcy solver on the die mesh.

The exact pressure and a smooth volume-fraction field are chosen; the source
and the boundary data follow from them analytically. Dirichlet data on inlet
and outlet, prescribed (non-zero) fluxes on the three wall sets, so both
kinds of boundary condition are in the measured error.
"""

import numpy as np
import pytest

from pastex.geometries.die_mesh import square_entry_die_mesh
from pastex.solvers.darcy import (DarcySolver, FixedPressure, KozenyCarman,
                                  PrescribedFlux)

# Barrel 4 x 4, die land 3 x 2: lengths chosen so that every cell size below
# divides every segment (nested uniform meshes).
BARREL_W, BARREL_L, DIE_W, DIE_L = 4.0, 4.0, 2.0, 3.0
MU = 2.0
D_S = 1.5
MODEL = KozenyCarman(D_S)


def phi_exact(x, y):
    return 0.5 + 0.08 * np.sin(0.7 * x) * np.cos(0.9 * y)


def phi_grad(x, y):
    return (0.08 * 0.7 * np.cos(0.7 * x) * np.cos(0.9 * y),
            -0.08 * 0.9 * np.sin(0.7 * x) * np.sin(0.9 * y))


def p_exact(x, y):
    return np.cos(0.6 * x) * np.sin(0.8 * y + 0.3) + 0.1 * x * y


def p_grad(x, y):
    return (-0.6 * np.sin(0.6 * x) * np.sin(0.8 * y + 0.3) + 0.1 * y,
            0.8 * np.cos(0.6 * x) * np.cos(0.8 * y + 0.3) + 0.1 * x)


def p_laplacian(x, y):
    return -(0.36 + 0.64) * np.cos(0.6 * x) * np.sin(0.8 * y + 0.3)


def mobility(x, y):
    """K = k(phi)/mu and its gradient."""
    phi = phi_exact(x, y)
    k = MODEL(phi)
    dk = D_S ** 2 / 180.0 * (-3 * (1 - phi) ** 2 / phi ** 2
                             - 2 * (1 - phi) ** 3 / phi ** 3)
    gx, gy = phi_grad(x, y)
    return k / MU, dk * gx / MU, dk * gy / MU


def source_exact(x, y):
    """s = -div(K grad p)."""
    k, kx, ky = mobility(x, y)
    px, py = p_grad(x, y)
    return -(kx * px + ky * py + k * p_laplacian(x, y))


def inflow(nx, ny):
    """Inflow density -q.n = K grad p . n on a wall of outward normal n."""
    def g(x, y):
        k, _, _ = mobility(x, y)
        px, py = p_grad(x, y)
        return k * (px * nx(x, y) + py * ny(x, y))
    return g


def manufactured_errors(cell_size, grading=None):
    mesh = square_entry_die_mesh(BARREL_W, BARREL_L, DIE_W, DIE_L, cell_size,
                                 grading=grading)
    zero = lambda x, y: np.zeros_like(x)  # noqa: E731
    one = lambda x, y: np.ones_like(x)  # noqa: E731
    sign_y = lambda x, y: np.sign(y)  # noqa: E731
    boundaries = {
        "inlet": FixedPressure(p_exact),
        "outlet": FixedPressure(p_exact),
        "barrel_wall": PrescribedFlux(flux_density=inflow(zero, sign_y)),
        "entry_wall": PrescribedFlux(flux_density=inflow(one, zero)),
        "die_wall": PrescribedFlux(flux_density=inflow(zero, sign_y)),
    }
    solver = DarcySolver(mesh, MU, MODEL, boundaries=boundaries)
    x, y = solver.cell_centers.T
    p = solver.solve(phi_exact(x, y), source_exact(x, y))
    err = p - p_exact(x, y)
    v = solver.cell_volumes
    l2 = np.sqrt(np.sum(v * err ** 2) / np.sum(v))
    h = np.sqrt(np.mean(v))
    return h, l2, np.abs(err).max()


def observed_orders(grading):
    rows = np.array([manufactured_errors(c, grading)
                     for c in (0.5, 0.25, 0.125, 0.0625)])
    h, l2, mx = rows.T
    return (np.polyfit(np.log(h), np.log(l2), 1)[0],
            np.polyfit(np.log(h), np.log(mx), 1)[0], rows)


@pytest.mark.parametrize("grading", [None, 3.0])
def test_pressure_converges_at_second_order(grading):
    order_l2, order_max, rows = observed_orders(grading)
    assert abs(order_l2 - 2.0) <= 0.2, rows
    assert abs(order_max - 2.0) <= 0.2, rows
    # The finest error is small in absolute terms too (p is O(1)).
    assert rows[-1, 2] < 2e-3


def test_graded_mesh_is_graded():
    mesh = square_entry_die_mesh(BARREL_W, BARREL_L, DIE_W, DIE_L, 0.25,
                                 grading=3.0)
    solver = DarcySolver(mesh, MU, MODEL)
    v = solver.cell_volumes
    assert v.max() / v.min() > 4.0
