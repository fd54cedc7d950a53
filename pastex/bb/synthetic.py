"""Synthetic extrusion data from known Benbow-Bridgwater parameters.

Used by the tests, the example data set and the benchmark.
"""

from __future__ import annotations

import numpy as np

from pastex.bb import model as bbm
from pastex.bb.data import BBData, from_arrays


def synthetic_rows(geometry, params, die_sizes, die_lengths, velocities, barrel,
                   noise=0.02, seed=0):
    """Every (die size, die length, velocity) combination with multiplicative noise.

    Parameters
    ----------
    geometry : {"axisymmetric", "planar"}
    params : array_like, shape (6,)
        True ``(sigma0, alpha, m, tau0, beta, n)`` in the units of the other
        arguments [pressure, pressure/velocity^m, -, pressure, pressure/velocity^n, -].
    die_sizes, die_lengths : sequence of float
        D (or W) and L [length].
    velocities : sequence of float
        Mean die-land velocities [velocity].
    barrel : float
        D0 (or W0) [length].
    noise : float
        Standard deviation of ln P (2% scatter: 0.02) [-].
    seed : int
        Seed of the noise generator.

    Returns
    -------
    dict of numpy.ndarray
        ``die_size``, ``die_length``, ``velocity``, ``pressure``, ``barrel_size``.
    """
    d, length, v = (a.ravel() for a in np.meshgrid(np.asarray(die_sizes, float),
                                                   np.asarray(die_lengths, float),
                                                   np.asarray(velocities, float), indexing="ij"))
    entry = bbm.entry_factor(geometry, d, np.full(d.shape, barrel))
    land = bbm.land_factor(geometry, d, length)
    clean = bbm.pressure(np.asarray(params, float), v, entry, land)
    rng = np.random.default_rng(seed)
    pressure = clean * np.exp(noise * rng.standard_normal(clean.size))
    return {"die_size": d, "die_length": length, "velocity": v, "pressure": pressure,
            "barrel_size": np.full(d.shape, float(barrel))}


def synthetic_data(geometry, params, die_sizes, die_lengths, velocities, barrel,
                   noise=0.02, seed=0, units=None) -> BBData:
    """:func:`synthetic_rows` as validated :class:`~pastex.bb.data.BBData`.

    `units` maps ``length``, ``velocity``, ``pressure`` to the units the other
    arguments are in (default SI).
    """
    rows = synthetic_rows(geometry, params, die_sizes, die_lengths, velocities, barrel,
                          noise, seed)
    return from_arrays(geometry, rows["die_size"], rows["die_length"], rows["velocity"],
                       rows["pressure"], rows["barrel_size"], units=units)
