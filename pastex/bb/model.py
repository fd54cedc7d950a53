"""The Benbow-Bridgwater extrusion-pressure equation for each die geometry.

Every geometry is the general form (DESIGN section 7, seed eq. 6.1)::

    P = (sigma0 + alpha V^m) ln(A0/A) + (tau0 + beta V^n) L S / A

with V the mean velocity in the die land, A0 the barrel cross-section, A the die
land cross-section, S its wetted perimeter and L its length. The two geometric
multipliers are called here the *entry factor* ``ln(A0/A)`` and the *land factor*
``L S / A``:

* axisymmetric (round barrel D0, round die D): ``ln(A0/A) = 2 ln(D0/D)`` and
  ``L S / A = 4 L / D``;
* planar (slot barrel W0, slot die W, per unit depth, end walls neglected):
  ``ln(A0/A) = ln(W0/W)`` and ``L S / A = 2 L / W``;
* general: A0, A and S given per row.

With the factors computed once per row the same pressure function serves every
geometry; the geometry only decides how the factors are built, and which
parameters may be compared (a planar entry flow is not an axisymmetric one, so
parameters fitted in one geometry are not used for the other).
"""

from __future__ import annotations

import numpy as np

from pastex.errors import InputError

#: geometries the fit and prediction know
GEOMETRIES = ("axisymmetric", "planar", "general")

#: parameter order of every parameter vector in pastex.bb
PARAMETER_NAMES = ("sigma0", "alpha", "m", "tau0", "beta", "n")

#: index of each parameter in a full parameter vector
INDEX = {name: i for i, name in enumerate(PARAMETER_NAMES)}

#: indices of the free parameters of each model; the 4-parameter form fixes m = n = 1
FREE = {6: (0, 1, 2, 3, 4, 5), 4: (0, 1, 3, 4)}

#: bounds of each parameter (issue 5): stresses >= 0, 0 < m, n <= 2
LOWER = np.array([0.0, 0.0, 1e-6, 0.0, 0.0, 1e-6])
UPPER = np.array([np.inf, np.inf, 2.0, np.inf, np.inf, 2.0])


def entry_factor(geometry: str, die_size, barrel_size=None, die_area=None, barrel_area=None):
    """Entry factor ``ln(A0/A)`` of each row.

    Parameters
    ----------
    geometry : {"axisymmetric", "planar", "general"}
    die_size : array_like
        Die diameter D (axisymmetric) or slot width W (planar) [length].
    barrel_size : array_like, optional
        Barrel diameter D0 or width W0 [length], same unit as `die_size`.
    die_area, barrel_area : array_like, optional
        A and A0 for the general geometry [length^2].

    Returns
    -------
    numpy.ndarray
        ``ln(A0/A)`` [-].
    """
    if geometry == "axisymmetric":
        return 2.0 * np.log(np.asarray(barrel_size, float) / np.asarray(die_size, float))
    if geometry == "planar":
        return np.log(np.asarray(barrel_size, float) / np.asarray(die_size, float))
    if geometry == "general":
        return np.log(np.asarray(barrel_area, float) / np.asarray(die_area, float))
    raise InputError(f"unknown geometry {geometry!r}; use one of {', '.join(GEOMETRIES)}")


def land_factor(geometry: str, die_size, die_length, die_area=None, die_perimeter=None):
    """Land factor ``L S / A`` of each row.

    Parameters
    ----------
    geometry : {"axisymmetric", "planar", "general"}
    die_size : array_like
        Die diameter D or slot width W [length].
    die_length : array_like
        Die land length L [length], same unit as `die_size`.
    die_area, die_perimeter : array_like, optional
        A [length^2] and S [length] for the general geometry.

    Returns
    -------
    numpy.ndarray
        ``L S / A`` [-].
    """
    length = np.asarray(die_length, float)
    if geometry == "axisymmetric":
        return 4.0 * length / np.asarray(die_size, float)
    if geometry == "planar":
        return 2.0 * length / np.asarray(die_size, float)
    if geometry == "general":
        return length * np.asarray(die_perimeter, float) / np.asarray(die_area, float)
    raise InputError(f"unknown geometry {geometry!r}; use one of {', '.join(GEOMETRIES)}")


def area_ratio(geometry: str, die_size=None, barrel_size=None, die_area=None, barrel_area=None):
    """Barrel-to-die area ratio ``A0/A`` [-], which turns a ram velocity into a die velocity.

    Axisymmetric ``(D0/D)^2``, planar ``W0/W``, general ``A0/A``.
    """
    if geometry == "axisymmetric":
        return (np.asarray(barrel_size, float) / np.asarray(die_size, float)) ** 2
    if geometry == "planar":
        return np.asarray(barrel_size, float) / np.asarray(die_size, float)
    if geometry == "general":
        return np.asarray(barrel_area, float) / np.asarray(die_area, float)
    raise InputError(f"unknown geometry {geometry!r}; use one of {', '.join(GEOMETRIES)}")


def full_parameters(free_values, model: int) -> np.ndarray:
    """Expand free parameters to the full ``(sigma0, alpha, m, tau0, beta, n)`` vector.

    Parameters
    ----------
    free_values : array_like, shape (..., 6) or (..., 4)
        Free parameters in the order of :data:`FREE` ``[model]``.
    model : {6, 4}

    Returns
    -------
    numpy.ndarray, shape (..., 6)
        With m = n = 1 for the 4-parameter model.
    """
    free_values = np.asarray(free_values, float)
    if model == 6:
        return free_values
    full = np.ones(free_values.shape[:-1] + (6,))
    full[..., list(FREE[4])] = free_values
    return full


def pressure(params, velocity, entry, land):
    """Benbow-Bridgwater pressure ``(sigma0 + alpha V^m) E + (tau0 + beta V^n) G``.

    Parameters
    ----------
    params : array_like, shape (..., 6)
        ``(sigma0, alpha, m, tau0, beta, n)`` in one consistent unit system
        [pressure, pressure/velocity^m, -, pressure, pressure/velocity^n, -].
    velocity : array_like
        Mean die-land velocity V [velocity].
    entry, land : array_like
        Entry factor ``ln(A0/A)`` and land factor ``L S / A`` [-].

    Returns
    -------
    numpy.ndarray
        Extrusion pressure [pressure]; broadcasts parameter sets against rows.
    """
    p = np.asarray(params, float)[..., None, :]
    sigma = p[..., 0] + p[..., 1] * np.asarray(velocity, float) ** p[..., 2]
    tau = p[..., 3] + p[..., 4] * np.asarray(velocity, float) ** p[..., 5]
    return sigma * entry + tau * land


def pressure_jacobian(params, velocity, entry, land):
    """Derivative of :func:`pressure` with respect to the six parameters.

    Parameters
    ----------
    params : array_like, shape (..., 6)
    velocity, entry, land : array_like, shape (rows,)

    Returns
    -------
    numpy.ndarray, shape (..., rows, 6)
    """
    p = np.asarray(params, float)[..., None, :]
    v = np.asarray(velocity, float)
    log_v = np.log(v)
    vm = v ** p[..., 2]
    vn = v ** p[..., 5]
    jac = np.stack(
        [
            np.broadcast_to(entry, vm.shape),
            vm * entry,
            p[..., 1] * vm * log_v * entry,
            np.broadcast_to(land, vn.shape),
            vn * land,
            p[..., 4] * vn * log_v * land,
        ],
        axis=-1,
    )
    return jac


def convert_parameters(params, pressure_scale: float, velocity_scale: float):
    """Express parameters in another unit system.

    If ``P_new = P / pressure_scale`` and ``V_new = V / velocity_scale``, then
    ``sigma0_new = sigma0 / pressure_scale`` and
    ``alpha_new = alpha velocity_scale^m / pressure_scale`` (likewise tau0, beta).

    Parameters
    ----------
    params : array_like, shape (..., 6)
    pressure_scale, velocity_scale : float
        Size of the new units in the old ones [old pressure], [old velocity].

    Returns
    -------
    params_new : numpy.ndarray, shape (..., 6)
    jacobian : numpy.ndarray, shape (..., 6, 6)
        ``d params_new / d params``, for carrying a covariance across (delta method).
    """
    p = np.array(params, float)
    new = p.copy()
    jac = np.zeros(p.shape[:-1] + (6, 6))
    for i in range(6):
        jac[..., i, i] = 1.0
    log_vs = np.log(velocity_scale)
    for stress, coef, expo in ((0, 1, 2), (3, 4, 5)):
        factor = velocity_scale ** p[..., expo] / pressure_scale
        new[..., stress] = p[..., stress] / pressure_scale
        new[..., coef] = p[..., coef] * factor
        jac[..., stress, stress] = 1.0 / pressure_scale
        jac[..., coef, coef] = factor
        jac[..., coef, expo] = new[..., coef] * log_vs
    return new, jac
