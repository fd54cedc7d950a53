"""Extrusion pressure of a die from fitted Benbow-Bridgwater parameters (die design)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from pastex.bb import model as bbm
from pastex.bb.data import SI_UNITS, unit_scale
from pastex.errors import InputError


def load_parameters(path) -> dict:
    """Read a ``fit.json`` (or the ``--json`` output of ``pastex bb fit``).

    Raises
    ------
    InputError
        If the file is missing or not JSON.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"parameter file {str(path)!r} not found")
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path.name}: not a JSON parameter file ({exc})") from None


def _parameters(fitted: dict):
    """SI parameter vector, covariance (or None) and dof from a fit dictionary."""
    if not isinstance(fitted, dict):
        raise InputError("parameters: expected a JSON object as written by 'pastex bb fit'")
    block = fitted.get("parameters")
    if not isinstance(block, dict):
        raise InputError("parameters: missing key 'parameters' (SI values of "
                         + ", ".join(bbm.PARAMETER_NAMES) + ")")
    values = []
    for name in bbm.PARAMETER_NAMES:
        entry = block.get(name, 1.0 if name in ("m", "n") and fitted.get("model") == 4 else None)
        if isinstance(entry, dict):
            entry = entry.get("value")
        try:
            value = float(entry)
        except (TypeError, ValueError):
            raise InputError(f"parameters: key 'parameters.{name}' must be a number, "
                             f"got {entry!r}") from None
        if not math.isfinite(value) or value < 0 or (name in ("m", "n") and value <= 0):
            raise InputError(f"parameters: 'parameters.{name}' = {value!r} must be finite and "
                             + ("> 0" if name in ("m", "n") else ">= 0"))
        values.append(value)
    cov = fitted.get("covariance")
    if cov is not None:
        try:
            cov = np.array(cov, float)
        except (TypeError, ValueError):
            raise InputError("parameters: key 'covariance' must be a 6x6 matrix") from None
        if cov.shape != (6, 6):
            raise InputError("parameters: key 'covariance' must be a 6x6 matrix")
        cov = np.nan_to_num(cov)
    return np.array(values), cov, fitted.get("dof")


def predict(fitted: dict, die_length, velocity, die_size=None, barrel=None, geometry=None,
            velocity_kind="die", units=None, die_area=None, die_perimeter=None,
            barrel_area=None) -> dict:
    """Pressure for dies and velocities from fitted parameters.

    Parameters
    ----------
    fitted : dict
        ``BBFitResult.to_dict()`` or the same JSON read back; a hand-written
        ``{"geometry": ..., "parameters": {"sigma0": ..., ...}}`` in SI also works.
    die_length : float or array_like
        Land length L [length].
    velocity : float or array_like
        Die-land (or ram, with ``velocity_kind="ram"``) velocity [velocity].
    die_size : float, optional
        D (axisymmetric) or W (planar) [length].
    barrel : float, optional
        D0 or W0 [length]; default: the fit's barrel if it had one.
    geometry : str, optional
        Checked against the fitted geometry: parameters fitted in one geometry
        are refused for another.
    units : dict, optional
        ``length``, ``velocity``, ``pressure`` units of the arguments and the
        result; default the fit's input units.
    die_area, die_perimeter, barrel_area : float, optional
        A [length^2], S [length], A0 [length^2] for the general geometry.

    Returns
    -------
    dict
        Lists over every (die_length, velocity) pair: ``pressure``,
        ``pressure_ci95`` (delta method, when the covariance is known),
        ``entry_pressure``, ``land_pressure`` (in the pressure unit), and the inputs.
    """
    params, cov, dof = _parameters(fitted)
    fitted_geometry = fitted.get("geometry")
    if fitted_geometry not in bbm.GEOMETRIES:
        raise InputError(f"parameters: key 'geometry' must be one of {', '.join(bbm.GEOMETRIES)}, "
                         f"got {fitted_geometry!r}")
    if geometry is not None and geometry != fitted_geometry:
        raise InputError(f"--geometry {geometry}: the parameters were fitted for "
                         f"{fitted_geometry} dies; {fitted_geometry} and {geometry} parameters "
                         "are not interchangeable (the entry flows differ), refit with the "
                         "right geometry")
    geometry = fitted_geometry
    stored = fitted.get("units")
    stored = stored.get("input") if isinstance(stored, dict) else None
    fit_units = dict(SI_UNITS, **(stored if isinstance(stored, dict) else {}))
    for quantity in SI_UNITS:
        if not isinstance(fit_units[quantity], str):
            raise InputError(f"parameters: key 'units.input.{quantity}' must be a unit string")
    units = dict(fit_units, **{k: v for k, v in (units or {}).items() if v is not None})
    ls = unit_scale("length", units["length"], "length unit")[1]
    vs = unit_scale("velocity", units["velocity"], "velocity unit")[1]
    ps = unit_scale("pressure", units["pressure"], "pressure unit")[1]
    for quantity in ("length", "velocity", "pressure"):
        if (units[quantity] == "-") != (fit_units[quantity] == "-"):
            raise InputError(f"{quantity} unit {units[quantity]!r}: the fit was in "
                             f"{fit_units[quantity]!r}; dimensionless and dimensional values "
                             "do not mix")

    length = np.atleast_1d(np.asarray(die_length, float))
    vel = np.atleast_1d(np.asarray(velocity, float))
    if not (np.all(np.isfinite(length)) and np.all(length >= 0)):
        raise InputError("--length: die land lengths must be finite and >= 0")
    if not (np.all(np.isfinite(vel)) and np.all(vel > 0)):
        raise InputError("--velocity: velocities must be finite and > 0")
    length_grid, vel_grid = (a.ravel() for a in np.meshgrid(length, vel, indexing="ij"))

    if geometry == "general":
        for flag, value in (("--die-area", die_area), ("--die-perimeter", die_perimeter),
                            ("--barrel-area", barrel_area)):
            if value is None or not (float(value) > 0):
                raise InputError(f"{flag}: the general geometry needs a positive value")
        if not barrel_area > die_area:
            raise InputError("--barrel-area must exceed --die-area")
        a, s, a0 = die_area * ls**2, die_perimeter * ls, barrel_area * ls**2
        entry = bbm.entry_factor("general", None, die_area=a, barrel_area=a0)
        land = bbm.land_factor("general", None, length_grid * ls, die_area=a, die_perimeter=s)
        ratio = a0 / a
        size_si = barrel_si = None
    else:
        if die_size is None or not (float(die_size) > 0):
            what = "diameter D" if geometry == "axisymmetric" else "width W"
            raise InputError(f"--die: give the die {what} (> 0)")
        if barrel is None:
            barrels = fitted.get("barrel_size") or []
            if not isinstance(barrels, list) or len(barrels) != 1:
                raise InputError("--barrel: the fit had no single barrel size; give --barrel")
            barrel_si = float(barrels[0])
        else:
            barrel_si = float(barrel) * ls
        size_si = float(die_size) * ls
        if not barrel_si > size_si:
            raise InputError("--barrel must exceed --die: the die must be narrower than the "
                             "barrel")
        entry = bbm.entry_factor(geometry, size_si, barrel_si)
        land = bbm.land_factor(geometry, size_si, length_grid * ls)
        ratio = float(bbm.area_ratio(geometry, size_si, barrel_si))
    v_si = vel_grid * vs * (ratio if velocity_kind == "ram" else 1.0)

    entry = np.broadcast_to(entry, v_si.shape)
    sigma = params[0] + params[1] * v_si ** params[2]
    tau = params[3] + params[4] * v_si ** params[5]
    p_entry, p_land = sigma * entry, tau * land
    total = p_entry + p_land
    out = {"geometry": geometry,
           "units": {k: units[k] for k in ("length", "velocity", "pressure")},
           "die_size": None if size_si is None else size_si / ls,
           "barrel_size": None if barrel_si is None else barrel_si / ls,
           "die_length": (length_grid).tolist(), "velocity": (v_si / vs).tolist(),
           "velocity_input": velocity_kind,
           "pressure": (total / ps).tolist(), "entry_pressure": (p_entry / ps).tolist(),
           "land_pressure": (p_land / ps).tolist(), "warnings": []}
    if cov is not None:
        from scipy.stats import t

        jac = bbm.pressure_jacobian(params, v_si, entry, land)
        se = np.sqrt(np.clip(np.einsum("np,pq,nq->n", jac, cov, jac), 0, None))
        q = float(t.ppf(0.975, dof)) if isinstance(dof, int) and dof > 0 else 1.959963984540054
        out["pressure_ci95"] = [[(p - q * e) / ps, (p + q * e) / ps] for p, e in zip(total, se)]
    out["warnings"] += _extrapolation(fitted, geometry, v_si, land, entry, fit_units)
    return out


def _extrapolation(fitted, geometry, v_si, land, entry, fit_units):
    """Warn when a prediction leaves the velocity or L/D range of the fitted data."""
    table = fitted.get("table")
    if not table:
        return []
    try:
        vs = unit_scale("velocity", fit_units["velocity"], "velocity unit")[1]
        v_fit = np.array([row["velocity"] for row in table], float) * vs
    except (KeyError, TypeError, ValueError):
        return []
    notes = []
    lo, hi = v_fit.min(), v_fit.max()
    if np.any(v_si < lo * (1 - 1e-9)) or np.any(v_si > hi * (1 + 1e-9)):
        notes.append(f"velocity outside the fitted range [{lo / vs:g}, {hi / vs:g}] "
                     f"{fit_units['velocity']}: extrapolating")
    if geometry != "general":
        from pastex.bb.data import bagley_land_coefficient

        label = "L/D" if geometry == "axisymmetric" else "L/W"
        try:
            x_fit = np.array([row["die_length"] / row["die_size"] for row in table], float)
        except (KeyError, TypeError, ValueError, ZeroDivisionError):
            return notes
        x = np.asarray(land) / bagley_land_coefficient(geometry)
        if np.any(x < x_fit.min() * (1 - 1e-9)) or np.any(x > x_fit.max() * (1 + 1e-9)):
            notes.append(f"{label} outside the fitted range [{x_fit.min():g}, {x_fit.max():g}]: "
                         "extrapolating")
    return notes
