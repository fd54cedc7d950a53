"""Longer Darcy checks (``pytest -m validation``): large meshes, fine runs."""

import numpy as np
import pytest

from pastex.geometries.die_mesh import square_entry_die_mesh
from pastex.solvers.darcy import (DarcySolver, FixedPressure, KozenyCarman,
                                  PrescribedFlux)
from pastex.solvers.terzaghi import simulate_terzaghi


@pytest.mark.validation
def test_large_mesh_amg_and_lu_agree_and_conserve():
    mesh = square_entry_die_mesh(32.0, 64.0, 8.0, 32.0, 0.15, grading=2.0)
    bnd = {"outlet": FixedPressure(0.0),
           "inlet": PrescribedFlux(flow_rate=1.0)}
    solvers = [DarcySolver(mesh, 1.0, KozenyCarman(1.0), boundaries=bnd,
                           linear_solver=m) for m in ("direct", "amg")]
    assert solvers[0].n_cells > 1e5
    for call in range(4):
        results = []
        for solver in solvers:
            x, y = solver.cell_centers.T
            phi = 0.55 + 0.05 * np.sin(0.2 * x - 0.1 * call) * np.cos(0.3 * y)
            source = 1e-4 * np.cos(0.1 * x + 0.1 * call)
            results.append(solver.solve(phi, source))
            # Net production is ~1e-4 of the through-flow here: measure the
            # imbalance against the gross flow (the iterative solve's
            # residual, rtol 1e-10, is what is left).
            terms = solver.volume_balance()
            gross = np.abs(solver.face_flux()[solver._exterior]).sum()
            assert abs(terms["outflow"] - terms["production"]) <= 1e-10 * gross
        assert np.abs(results[0] - results[1]).max() <= 1e-8 * np.abs(
            results[0]).max()


@pytest.mark.validation
@pytest.mark.parametrize("storage", [0.0, 0.5])
def test_fine_terzaghi_is_ten_times_better(storage):
    run = simulate_terzaghi(n_cells=400, storage=storage, first_step=1e-6,
                            growth=1.002, max_step=1e-3)
    p_err, u_err = run.max_error(0.01, 2.0)
    assert p_err <= 0.0005 and u_err <= 0.0005
