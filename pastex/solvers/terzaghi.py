"""Terzaghi 1D consolidation: exact series and the continuum solver run.

A layer of height H on an impermeable base, drained at the top, is loaded by
a step total stress q at t = 0. The skeleton is linear elastic (oedometric
modulus E_oed, compression positive: strain eps = (q - p)/E_oed), the fluid
has storage S. Pore pressure obeys (DESIGN section 4 and 5, item 2)::

    (1/E_oed + S) dp/dt = (k/mu) d2p/dz2,   c_v = k / (mu (1/E_oed + S)),

from the undrained initial value p0 = q / (1 + S E_oed), with
p = 0 at the drained top and dp/dz = 0 at the base. Exact solution (z the
depth below the drained face, T_v = c_v t / H^2, M = pi (2m + 1) / 2)::

    p = p0 sum_m (2/M) sin(M z/H) exp(-M^2 T_v)
    U = 1 - sum_m (2/M^2) exp(-M^2 T_v)

The continuum run uses :class:`pastex.solvers.darcy.DarcySolver` on a
column mesh, with the skeleton's volume change as the source
-div u_s = d eps/dt taken implicitly (``source_slope = -1/(E_oed dt)``), so
S = 0 is a steady elliptic solve per step and S > 0 adds the fluid storage.
"""

from dataclasses import dataclass

import numpy as np

from pastex.errors import InputError
from pastex.geometries.die_mesh import rectangle_mesh
from pastex.solvers.darcy import (ConstantPermeability, DarcySolver,
                                  FixedPressure, NoFlux)

__all__ = ["terzaghi_pressure", "terzaghi_degree", "ConsolidationRun",
           "simulate_terzaghi", "time_factor_steps"]


def _modes(terms):
    return np.pi * (2 * np.arange(terms) + 1) / 2.0


def terzaghi_pressure(depth, time_factor, initial_pressure=1.0, terms=400):
    """Exact pore pressure of Terzaghi consolidation [pressure].

    Parameters
    ----------
    depth : array
        z / H, depth below the drained face over the layer height [-].
    time_factor : float
        T_v = c_v t / H^2 [-], > 0.
    initial_pressure : float
        p0 [pressure].
    terms : int
        Number of series terms (400 are exact to 1e-12 for T_v >= 1e-4).

    Returns
    -------
    numpy.ndarray
        p at each depth.
    """
    m = _modes(terms)
    z = np.asarray(depth, dtype=float)[..., None]
    return initial_pressure * np.sum(2.0 / m * np.sin(m * z)
                                     * np.exp(-m ** 2 * time_factor), axis=-1)


def terzaghi_degree(time_factor, terms=400):
    """Exact average degree of consolidation U(T_v) [-].

    Parameters
    ----------
    time_factor : float or array
        T_v [-].
    terms : int
        Number of series terms.
    """
    m = _modes(terms)
    tv = np.asarray(time_factor, dtype=float)[..., None]
    return 1.0 - np.sum(2.0 / m ** 2 * np.exp(-m ** 2 * tv), axis=-1)


def time_factor_steps(first_step, growth, max_step, end):
    """Time-factor levels of a geometrically growing step sequence.

    Backward Euler loses accuracy right after the load step, where p has a
    boundary layer of thickness ~sqrt(T_v) H; steps growing in proportion
    to T_v keep the relative error per step even.

    Parameters
    ----------
    first_step : float
        First step in T_v [-].
    growth : float
        Ratio of consecutive steps (> 1).
    max_step : float
        Largest step in T_v [-].
    end : float
        Final T_v [-].

    Returns
    -------
    numpy.ndarray
        Increasing T_v levels, the last equal to ``end`` (0 excluded).
    """
    levels, tv, step = [], 0.0, first_step
    while tv < end * (1 - 1e-12):
        tv = min(tv + step, end)
        levels.append(tv)
        step = min(step * growth, max_step)
    return np.array(levels)


@dataclass(frozen=True)
class ConsolidationRun:
    """Computed consolidation of a layer.

    Attributes
    ----------
    time_factor : numpy.ndarray, shape (n_steps,)
        T_v of each stored state [-].
    depth : numpy.ndarray, shape (n_cells,)
        z / H of the cell centres (0 at the drained top) [-].
    pressure : numpy.ndarray, shape (n_steps, n_cells)
        Computed pore pressure [pressure].
    degree : numpy.ndarray, shape (n_steps,)
        U from the skeleton settlement: (s - s0) / (s_inf - s0) [-].
    load : float
        Step load q [pressure].
    initial_pressure : float
        Undrained p0 = q / (1 + S E_oed) [pressure].
    consolidation_coefficient : float
        c_v [length^2/time].
    """

    time_factor: np.ndarray
    depth: np.ndarray
    pressure: np.ndarray
    degree: np.ndarray
    load: float
    initial_pressure: float
    consolidation_coefficient: float

    def exact_pressure(self):
        """Series pore pressure at the stored times and cells [pressure]."""
        return np.array([terzaghi_pressure(self.depth, tv,
                                           self.initial_pressure)
                         for tv in self.time_factor])

    def max_error(self, tv_min=0.01, tv_max=2.0):
        """Max |p - p_exact| / q and |U - U_exact| over T_v in [min, max].

        Returns
        -------
        (float, float)
            Pressure error as a fraction of the load, degree error.
        """
        sel = (self.time_factor >= tv_min * (1 - 1e-9)) & (
            self.time_factor <= tv_max * (1 + 1e-9))
        if not sel.any():
            raise InputError("no stored state in the requested T_v range")
        run = self.pressure[sel]
        exact = np.array([terzaghi_pressure(self.depth, tv,
                                            self.initial_pressure)
                          for tv in self.time_factor[sel]])
        p_err = np.abs(run - exact).max() / self.load
        u_err = np.abs(self.degree[sel]
                       - terzaghi_degree(self.time_factor[sel])).max()
        return float(p_err), float(u_err)


def simulate_terzaghi(n_cells=100, storage=0.0, height=1.0, load=1.0,
                      oedometric_modulus=1.0, permeability=1.0, viscosity=1.0,
                      first_step=1e-5, growth=1.02, max_step=0.01,
                      tv_end=2.0, linear_solver="auto"):
    """Run continuum Terzaghi consolidation with the Darcy solver.

    Parameters
    ----------
    n_cells : int
        Cells over the layer height.
    storage : float
        Fluid storage S [1/pressure]; 0 for an incompressible fluid.
    height : float
        Layer height H [length].
    load : float
        Step load q [pressure].
    oedometric_modulus : float
        E_oed of the skeleton [pressure].
    permeability : float
        k [length^2].
    viscosity : float
        mu [pressure time].
    first_step, growth, max_step, tv_end : float
        Time-factor steps, see :func:`time_factor_steps`.
    linear_solver : str
        Passed to :class:`DarcySolver`.

    Returns
    -------
    ConsolidationRun
    """
    if int(n_cells) < 2:
        raise InputError(f"n_cells must be >= 2, got {n_cells!r}")
    e_oed = float(oedometric_modulus)
    if not e_oed > 0:
        raise InputError(f"oedometric_modulus must be positive, got "
                         f"{oedometric_modulus!r}")
    width = height / n_cells
    mesh = rectangle_mesh(width, height, 1, int(n_cells))
    p0 = load / (1.0 + storage * e_oed)
    solver = DarcySolver(
        mesh, viscosity, ConstantPermeability(permeability), storage=storage,
        boundaries={"top": FixedPressure(0.0), "bottom": NoFlux()},
        initial_pressure=p0, linear_solver=linear_solver)
    c_v = permeability / (viscosity * (1.0 / e_oed + storage))
    depth = (height - solver.cell_centers[:, 1]) / height
    volumes = solver.cell_volumes
    # Skeleton strain (compression positive) right after the undrained load.
    strain = (load - solver.pressure) / e_oed
    settle_0 = np.sum(strain * volumes) / width
    settle_inf = load * height / e_oed
    levels = time_factor_steps(first_step, growth, max_step, tv_end)
    pressures = np.empty((len(levels), int(n_cells)))
    degree = np.empty(len(levels))
    tv_prev = 0.0
    for i, tv in enumerate(levels):
        dt = (tv - tv_prev) * height ** 2 / c_v
        # -div u_s = d eps/dt with eps_new = (q - p_new)/E_oed, implicit.
        source = ((load / e_oed - strain) / dt)
        p = solver.solve(0.5, source, dt=dt,
                         source_slope=-1.0 / (e_oed * dt))
        strain = (load - p) / e_oed
        pressures[i] = p
        settle = np.sum(strain * volumes) / width
        degree[i] = (settle - settle_0) / (settle_inf - settle_0)
        tv_prev = tv
    return ConsolidationRun(levels, depth, pressures, degree, float(load),
                            float(p0), float(c_v))
