"""The implicit corrector's particle-response operator A_G (pastex.coupling.mobility)."""

import numpy as np

from pastex.coupling.mobility import GradientMobility
from pastex.geometries.die import PRESETS, SquareEntryDie
from pastex.geometries.die_mesh import rectangle_mesh
from pastex.solvers.darcy import ConstantPermeability, DarcySolver, FixedPressure, NoFlux


def _die_solver():
    g = SquareEntryDie(**PRESETS["small"])
    s = DarcySolver(g.fluid_mesh(2.0), 0.05, ConstantPermeability(1e-3),
                    boundaries={"outlet": FixedPressure(0.0)}, linear_solver="lu")
    x = s.cell_centers[:, 0]
    s.set_active(x > x.min() + 5.0, ram=NoFlux())
    return s


def test_operator_is_the_adjoint_square_of_the_drag_gradient():
    s = _die_solver()
    rng = np.random.default_rng(0)
    act = s.active
    s.solve(0.6, source=np.where(act, rng.normal(size=s.n_cells), 0.0))
    p = np.where(act, rng.normal(size=s.n_cells), 0.0)
    s.set_pressure(p)
    gm = GradientMobility(s)
    gm._ensure()
    gx, gy = gm._gradients()
    # the same gradient the drag uses (uniform k: flux-continuous = mean)
    assert np.allclose(np.column_stack([gx @ p, gy @ p]), s.gradient(), rtol=0, atol=1e-12)
    m = rng.uniform(1.0, 2.0, s.n_cells)
    a = gm.operator(m).toarray()
    w = np.diag(s.cell_volumes * act * m)
    ref = gx.T.toarray() @ w @ gx.toarray() + gy.T.toarray() @ w @ gy.toarray()
    assert np.allclose(a, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    assert np.allclose(a, a.T) and np.linalg.eigvalsh(a[np.ix_(act, act)]).min() > -1e-12
    # energy identity: dp^T A_G dp = sum V M |G dp|^2
    np.testing.assert_allclose(
        p @ a @ p, np.sum(s.cell_volumes * act * m * ((gx @ p) ** 2 + (gy @ p) ** 2)),
        rtol=1e-12)


def test_the_odd_even_mode_is_not_felt():
    # periodic-free rectangle, no-flux all round: the checkerboard's
    # Green-Gauss gradient vanishes away from the boundary rows, so A_G
    # gives it (almost) nothing while the two-point operator gives it most
    s = DarcySolver(rectangle_mesh(16.0, 16.0, 8, 8), 1.0, ConstantPermeability(1.0),
                    boundaries={}, storage=1.0, linear_solver="lu")
    s.set_active(np.ones(s.n_cells, bool))
    s.solve(0.5, source=0.0, dt=1.0)
    ix = np.round(s.cell_centers[:, 0] / 2 - 0.5).astype(int)
    iy = np.round(s.cell_centers[:, 1] / 2 - 0.5).astype(int)
    chk = (-1.0) ** (ix + iy)
    interior = (ix > 0) & (ix < 7) & (iy > 0) & (iy < 7)
    chk_in = np.where(interior, chk, 0.0)
    a_g = GradientMobility(s).operator(np.ones(s.n_cells)).toarray()
    smooth = np.sin(np.pi * (ix + 0.5) / 8) * np.sin(np.pi * (iy + 0.5) / 8)
    two_point = s._matrix.toarray() - np.diag(s.cell_volumes)     # minus the storage
    ratio_chk = (chk_in @ a_g @ chk_in) / (chk_in @ two_point @ chk_in)
    ratio_smooth = (smooth @ a_g @ smooth) / (smooth @ two_point @ smooth)
    assert ratio_chk < 0.1 and ratio_smooth > 0.7     # measured 0.045 and 0.81
