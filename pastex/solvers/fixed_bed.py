"""Fixed-bed Darcy flow through the square-entry die (pressure drop).

A bed of uniform volume fraction fills barrel and die land; a flow rate Q is
imposed through the inlet (the ram face), the die exit is at p = 0 and the
walls are impermeable. Far from the entry the flow is uniform, so barrel and
land act as resistances in series (per unit depth)::

    dP_series = Q mu / k (L_barrel / W0 + L_die / W)

and the square entry adds a contraction resistance on top (re-entrant
corners, where grad p is singular like r^(-1/3)).
"""

import numpy as np

from pastex.errors import InputError
from pastex.geometries.die_mesh import square_entry_die_mesh
from pastex.solvers.darcy import DarcySolver, FixedPressure, PrescribedFlux

__all__ = ["die_pressure_drop", "series_pressure_drop", "richardson"]


def die_pressure_drop(barrel_width, barrel_length, die_width, die_length,
                      cell_size, permeability, viscosity, flow_rate,
                      volume_fraction=0.5, grading=None):
    """Inlet-to-outlet pressure drop of a fixed bed [pressure].

    Parameters
    ----------
    barrel_width, barrel_length, die_width, die_length : float
        Die geometry [length] (see :func:`square_entry_die_mesh`).
    cell_size : float
        Mean cell size [length].
    permeability : callable
        Permeability model k(phi) [length^2].
    viscosity : float
        mu [pressure time].
    flow_rate : float
        Imposed inflow Q [length^3/time] per unit depth.
    volume_fraction : float
        Uniform phi of the bed.
    grading : float, optional
        Mesh grading toward the entry corners.

    Returns
    -------
    float
        Area-averaged inlet pressure minus outlet pressure.
    """
    mesh = square_entry_die_mesh(barrel_width, barrel_length, die_width,
                                 die_length, cell_size, grading=grading)
    solver = DarcySolver(mesh, viscosity, permeability,
                         boundaries={"outlet": FixedPressure(0.0),
                                     "inlet": PrescribedFlux(
                                         flow_rate=flow_rate)})
    solver.solve(np.full(solver.n_cells, volume_fraction), 0.0)
    return (solver.boundary_pressure("inlet")
            - solver.boundary_pressure("outlet"))


def series_pressure_drop(barrel_width, barrel_length, die_width, die_length,
                         permeability, viscosity, flow_rate):
    """Barrel and die land as Darcy resistances in series [pressure].

    Parameters
    ----------
    permeability : float
        k [length^2] (uniform bed).
    viscosity, flow_rate : float
        mu [pressure time], Q [length^3/time] per unit depth.
    """
    return flow_rate * viscosity / permeability * (
        barrel_length / barrel_width + die_length / die_width)


def richardson(values, ratio=2.0):
    """Richardson extrapolation from the three finest of a refined sequence.

    Parameters
    ----------
    values : sequence of float
        Results at cell sizes h, h/ratio, h/ratio^2, ... (coarse first).
    ratio : float
        Refinement ratio between consecutive results.

    Returns
    -------
    (float, float)
        Extrapolated limit and the observed order of convergence.
    """
    if len(values) < 3:
        raise InputError("richardson needs at least three results")
    a, b, c = values[-3:]
    if (a - b) * (b - c) <= 0:
        raise InputError("results do not converge monotonically; refine "
                         "further before extrapolating")
    order = np.log((a - b) / (b - c)) / np.log(ratio)
    return float(c + (c - b) / (ratio ** order - 1.0)), float(order)
