"""Time step and particle mass from the physics (DESIGN section 2).

pastex resolves the overdamped (Stokesian) regime with an explicit
velocity-Verlet integrator, so the particle mass is a numerical parameter:
it only has to keep the Stokes number ``St = rho gdot d^2 / eta_f`` below the
case's bound. A larger mass allows a larger step, so the density is chosen as
the largest one that keeps St at its bound (unless the case fixes it).

Two limits bound the step:

contact
    ``t_c = pi sqrt(m_eff / kn)`` for the lightest pair (two small spheres,
    ``m_eff = m/2``); ``dt_contact = t_c / contact_resolution``.
lubrication
    A pair at ``h <= h_min`` acts as a linear dashpot of constant
    ``c = 6 pi eta_f a_sq(h_min)``. An explicit step of a damped network is
    stable while ``dt < 2 / lambda_max`` with ``lambda_max`` the largest
    eigenvalue of ``M^-1/2 C M^-1/2``; by Gershgorin's theorem
    ``lambda_max <= max_i sum_j c_ij (1/m_i + 1/sqrt(m_i m_j))`` over a
    particle's neighbours at ``h_min``. We take the worst neighbour shell: as
    many spheres of one species as can touch sphere i (a kissing-number
    estimate, 12 for equal spheres). ``dt_lubrication = safety * 2 /
    lambda_max``; for equal spheres this is ``safety m / (12 c)``, i.e.
    ``0.5 m_min / sum_j c_ij`` with the default safety 0.5.

For the seed's h_min = 0.001 d_ij the lubrication limit is far below the
contact one: the strain per step is then ``~ St / (72 Z a_sq/a)`` whatever
kn and eta_f are, which is what makes these simulations expensive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pastex.engine.forcefield import (PLUGIN_KINDS, ContactModel, LubricationModel,
                                      reduced_diameter)
from pastex.errors import InputError

#: fraction of the solid angle that touching spheres can cover (12 equal
#: spheres around one cover 0.78 of the 14.9 spherical caps that would tile it)
_KISSING_PACKING = 0.78


def kissing_number(d_center: float, d_shell: float) -> int:
    """Estimated number of spheres of diameter ``d_shell`` touching one of ``d_center``.

    Solid-angle estimate ``0.78 * 2 / (1 - cos(theta))`` with
    ``sin(theta) = d_shell / (d_center + d_shell)``; exact (12) for equal spheres.
    """
    s = d_shell / (d_center + d_shell)
    cap = 1.0 - math.sqrt(1.0 - s * s)
    return max(1, math.ceil(_KISSING_PACKING * 2.0 / cap - 1e-9))


def sphere_mass(diameter: float, density: float) -> float:
    """Mass of a sphere [mass]."""
    return density * math.pi * diameter**3 / 6.0


@dataclass(frozen=True)
class TimeStepPlan:
    """The step, the mass and the control numbers of a run.

    Attributes
    ----------
    density : float
        Particle density rho [mass/d^3].
    dt : float
        Time step used [time].
    dt_contact, dt_lubrication : float
        The two stability limits [time] (``inf`` when a limit does not apply).
    dt_limit : float
        ``min(dt_contact, dt_lubrication)`` [time].
    rate : float
        Characteristic shear rate |gdot| [1/time].
    stokes_number, reduced_shear_rate, eta_hat : float
        ``St = rho gdot d^2/eta_f``, ``gdot d / sqrt(kn/(rho d))`` and
        ``eta_f / sqrt(kn rho d)`` [-], with d the smallest diameter.
    steps_per_strain : float
        ``1 / (|gdot| dt)`` [-].
    warnings : tuple of str
        Regime warnings (inertial, soft particles).
    dt_implicit : float
        The limit with the squeeze implicit (``lubrication.squeeze =
        "implicit"``): the step such a run takes [time]; ``dt_limit`` when
        the squeeze already is implicit or there is no pastex lubrication.
    """

    density: float
    dt: float
    dt_contact: float
    dt_lubrication: float
    dt_limit: float
    rate: float
    stokes_number: float
    reduced_shear_rate: float
    eta_hat: float
    steps_per_strain: float
    limited_by: str
    warnings: tuple = field(default=())
    dt_implicit: float = math.inf

    def describe(self) -> str:
        """Human-readable summary, printed at the start of a run."""
        return (f"time step {self.dt:.4g} (contact limit {self.dt_contact:.4g}, "
                f"lubrication limit {self.dt_lubrication:.4g}; {self.limited_by}-limited), "
                f"density {self.density:.4g}, St {self.stokes_number:.3g}, "
                f"reduced rate {self.reduced_shear_rate:.3g}, "
                f"{self.steps_per_strain:.3g} steps per unit strain")


def lubrication_time_step(diameters, density: float, lubrication: LubricationModel,
                          safety: float = 0.5, frozen_diameters=()) -> float:
    """Gershgorin bound on the stable step of the lubrication dashpots [time].

    Parameters
    ----------
    diameters : sequence of float
        Particle diameters present [d].
    density : float
        Particle density [mass/d^3].
    lubrication : LubricationModel
        Lubrication model (viscosity, h_min, kind).
    safety : float
        Fraction of the bound used [-].
    frozen_diameters : sequence of float
        Diameters of immobile (wall) spheres [d]: infinite mass, and at most
        half a shell of them touches a particle (a wall is one-sided).
    """
    if lubrication.kind == "none":
        return math.inf
    if lubrication.squeeze == "implicit":
        return _tangential_time_step(diameters, density, lubrication, safety, frozen_diameters)
    from pastex.engine.lubrication import squeeze_resistance

    lam = 0.0
    for di in diameters:
        mi = sphere_mass(di, density)
        for dj in diameters:
            mj = sphere_mass(dj, density)
            dij = reduced_diameter(di, dj)
            c = float(squeeze_resistance(di, dj, lubrication.h_min * dij, lubrication.h_min,
                                         kind=_reference_kind(lubrication.kind),
                                         viscosity=lubrication.viscosity))
            z = kissing_number(di, dj)
            lam = max(lam, z * c * (1.0 / mi + 1.0 / math.sqrt(mi * mj)))
        for dj in frozen_diameters:
            dij = reduced_diameter(di, dj)
            c = float(squeeze_resistance(di, dj, lubrication.h_min * dij, lubrication.h_min,
                                         kind=_reference_kind(lubrication.kind),
                                         viscosity=lubrication.viscosity))
            z = math.ceil(0.5 * kissing_number(di, dj))
            lam = max(lam, z * c / mi)
    return safety * 2.0 / lam


def _tangential_time_step(diameters, density, lubrication, safety, frozen_diameters):
    """The same bound for the terms an implicit squeeze leaves explicit [time].

    The shear dashpot 6 pi eta A_sh acts on the surface velocity difference,
    to which a sphere's translation contributes with its mass m and its spin
    with I / lever^2 (I = 0.4 m a^2), and the pump 8 pi eta A_pu on the spins
    (inertia I): per sphere, with the worst shell as for the squeeze,
    ``lambda <= z [6 pi eta A_sh (1/m_i + 1/sqrt(m_i m_j)) (1 + lever^2/(0.4 a^2))
    + 8 pi eta A_pu (1/I_i + 1/sqrt(I_i I_j))]``. Both are ~ln(1/xi) where the
    squeeze is ~1/xi: at h_min = 0.001 d_ij this bound is ~60 times the
    squeeze's.
    """
    from pastex.engine.lubrication import resistances

    kind = _reference_kind(lubrication.kind)
    lam = 0.0

    def rate(di, dj, mj, ij, shell):
        ai, aj = 0.5 * di, 0.5 * dj
        dij = reduced_diameter(di, dj)
        r = resistances(ai, aj, lubrication.h_min * dij, lubrication.h_min,
                        lubrication.h_max, kind)
        mi = sphere_mass(di, density)
        ii = 0.4 * mi * ai * ai
        c_sh = 6.0 * math.pi * lubrication.viscosity * float(r.shear)
        c_pu = 8.0 * math.pi * lubrication.viscosity * float(r.pump_i)
        spin = 1.0 + float(r.lever_i) ** 2 / (0.4 * ai * ai)
        other = 0.0 if mj is None else 1.0 / math.sqrt(mi * mj)
        other_rot = 0.0 if ij is None else 1.0 / math.sqrt(ii * ij)
        return shell * (c_sh * (1.0 / mi + other) * spin + c_pu * (1.0 / ii + other_rot))

    for di in diameters:
        for dj in diameters:
            mj = sphere_mass(dj, density)
            lam = max(lam, rate(di, dj, mj, 0.4 * mj * (0.5 * dj) ** 2, kissing_number(di, dj)))
        for dj in frozen_diameters:
            lam = max(lam, rate(di, dj, None, None, math.ceil(0.5 * kissing_number(di, dj))))
    return safety * 2.0 / lam if lam > 0.0 else math.inf


def _reference_kind(kind: str) -> str:
    # lubricate/poly's squeeze term has the same leading 1/h divergence as ours
    return "full" if kind == "lammps_poly" else kind


def contact_time_step(diameters, density: float, contact: ContactModel,
                      resolution: float = 25.0) -> float:
    """``t_c / resolution`` for the lightest pair [time].

    A cohesive contact adds the slope of its ramp, F_a / (h_a d_ij), to the
    spring kn: two small spheres in the ramp oscillate on the sum.
    """
    d = min(diameters)
    m = sphere_mass(d, density)
    stiffness = contact.stiffness
    if contact.cohesive:
        stiffness += contact.cohesion / (contact.cohesion_range * 0.5 * d)
    t_c = math.pi * math.sqrt(0.5 * m / stiffness)
    return t_c / resolution


@np.errstate(all="ignore")   # an overflow is refused below, by name: no numpy warning first
def plan_time_step(diameters, contact: ContactModel, lubrication: LubricationModel,
                   rate: float, stokes_max: float, density: float | None = None,
                   dt: float | None = None, contact_resolution: float = 25.0,
                   lubrication_safety: float = 0.5, key: str = "time",
                   frozen_diameters=()) -> TimeStepPlan:
    """Choose the density and the step for a run.

    Parameters
    ----------
    diameters : sequence of float
        Particle diameters [d]; the smallest is the reference d of St.
    contact, lubrication
        The force field.
    rate : float
        Characteristic shear rate |gdot| [1/time] (nonzero).
    stokes_max : float
        Upper bound on St [-]; sets the density when ``density`` is None.
    density : float, optional
        Fixed particle density [mass/d^3].
    dt : float, optional
        User-given step [time]; refused above the stability limit.
    contact_resolution : float
        Steps per contact time t_c [-].
    lubrication_safety : float
        Fraction of the lubrication bound used [-].
    key : str
        Case-file section name used in error messages.
    frozen_diameters : sequence of float
        Diameters of frozen wall spheres [d] (see :func:`lubrication_time_step`).

    Raises
    ------
    InputError
        St above its bound, ``dt`` above the stability limit, or a density,
        step or step count that double precision cannot hold (the message
        lists the inputs, the farthest from 1 first).
    """
    rate = abs(rate)
    d = min(diameters)
    eta = lubrication.viscosity
    inputs = {"contact.stiffness": contact.stiffness, "lubrication.viscosity": eta,
              "lubrication.h_min": lubrication.h_min, "the smallest diameter": d,
              "the largest diameter": max(diameters), "the characteristic shear rate": rate}
    inputs.update({f"{key}.density": density} if density is not None
                  else {f"{key}.stokes_max": stokes_max})
    try:
        if density is None:
            density = stokes_max * eta / (rate * d * d)
        _require_finite("the particle density", density, inputs)
        st = density * rate * d * d / eta
        if st > stokes_max * (1 + 1e-12):
            raise InputError(f"{key}.density = {density:g} gives St = {st:.3g} above {key}."
                             f"stokes_max = {stokes_max:g}: lower the density or raise the bound")
        dt_c = contact_time_step(diameters, density, contact, contact_resolution)
        _require_finite("the contact time step", dt_c, inputs)
        dt_l = lubrication_time_step(diameters, density, lubrication, lubrication_safety,
                                     frozen_diameters)
        if not dt_l > 0.0:
            _require_finite("the lubrication time step", dt_l, inputs)
        limit = min(dt_c, dt_l)
        dt_i = limit
        if lubrication.kind in PLUGIN_KINDS and lubrication.squeeze == "explicit":
            dt_i = min(dt_c, _tangential_time_step(diameters, density, lubrication,
                                                   lubrication_safety, frozen_diameters))
        if dt is None:
            dt = limit
        elif dt > limit * (1 + 1e-12):
            which = "lubrication" if dt_l < dt_c else "contact"
            raise InputError(
                f"{key}.dt = {dt:g} exceeds the stability limit {limit:.4g} "
                f"({which} limit; contact {dt_c:.4g}, lubrication {dt_l:.4g}): "
                f"remove {key}.dt to use the limit, or lower it")
        steps_per_strain = 1.0 / (rate * dt)
        _require_finite("the number of steps per unit strain", steps_per_strain, inputs)
        gdot_hat = rate * d / math.sqrt(contact.stiffness / (density * d))
        eta_hat = eta / math.sqrt(contact.stiffness * density * d)
    except (ZeroDivisionError, OverflowError):
        _require_finite("a figure of the plan", math.nan, inputs)
    warns = []
    if st > 0.1 * (1 + 1e-9):
        warns.append(f"St = {st:.3g} > 0.1: particle inertia is not negligible")
    if gdot_hat > 1e-3 * (1 + 1e-9):
        warns.append(f"reduced shear rate {gdot_hat:.3g} > 1e-3: particles are not "
                     "hard (overlaps may exceed 0.01 d); lower the rate or raise kn")
    return TimeStepPlan(
        density=density, dt=dt, dt_contact=dt_c, dt_lubrication=dt_l, dt_limit=limit,
        rate=rate, stokes_number=st, reduced_shear_rate=gdot_hat, eta_hat=eta_hat,
        steps_per_strain=steps_per_strain,
        limited_by="lubrication" if dt_l < dt_c else "contact", warnings=tuple(warns),
        dt_implicit=dt_i)


def _require_finite(what: str, value: float, inputs: dict) -> None:
    """Refuse a plan figure that double precision cannot hold, naming the inputs.

    Parameters
    ----------
    what : str
        The figure (``the particle density``, ``the contact time step`` ...).
    value : float
        Its value; it must be finite and positive.
    inputs : dict
        Case key (or description) -> value of every input of the plan; the
        message lists them, the farthest from 1 first.
    """
    if math.isfinite(value) and value > 0.0:
        return

    def distance(v):
        return abs(math.log10(abs(v))) if v else math.inf

    listed = ", ".join(f"{k} = {v:g}" for k, v in sorted(inputs.items(),
                                                          key=lambda kv: -distance(kv[1])))
    raise InputError(f"the time step cannot be computed in double precision ({what} comes "
                     f"out {value:g}) from {listed}: bring the first of these nearer 1 "
                     "(pastex's units: d = 1, eta_f and kn as the case gives them, typically "
                     "eta_f ~ 1, kn ~ 1e4)")


def hardness(d_small: float, stiffness: float, h_min: float, plan, pressure: float) -> dict:
    """Typical contact overlap against h_min, and the stiffness the time step allows.

    The overlap estimate is ``P d^2 / kn`` (P the particle pressure, d the
    small diameter): the force of a typical contact over the spring
    constant. Where it is not small against the lubrication floor
    ``h_min d_ij`` of two small spheres, the particles are soft on the scale
    that sets the lubrication forces and the rheology departs from the
    hard-particle limit the seed reports (near phi_c eta_r flattens:
    docs/validation.md). While the time step is lubrication-limited, kn can
    rise to ``kn (dt_contact / dt_lubrication)^2`` at no cost.

    Parameters
    ----------
    d_small : float
        Small diameter [length].
    stiffness : float
        kn [force/length].
    h_min : float
        Lubrication floor in units of d_ij [-].
    plan : TimeStepPlan
        Supplies ``dt_contact`` and ``dt_lubrication`` [time].
    pressure : float
        Particle pressure [force/length^2] (the largest in the scene).

    Returns
    -------
    dict
        ``overlap_estimate`` [length], ``overlap_over_h_min`` [-],
        ``stiffness_free_up_to`` [force/length].
    """
    overlap = pressure * d_small * d_small / stiffness if pressure > 0 else 0.0
    floor = h_min * 0.5 * d_small
    free = stiffness
    if plan.dt_lubrication and math.isfinite(plan.dt_lubrication):
        try:
            free = max(stiffness, stiffness * (plan.dt_contact / plan.dt_lubrication) ** 2)
        except OverflowError:   # no bound in double precision: the advice shows null
            free = math.inf
    return {"overlap_estimate": overlap, "overlap_over_h_min": overlap / floor,
            "stiffness_free_up_to": free}


def soft_warning(values: dict) -> str | None:
    """Warning text when the estimated overlap exceeds 0.1 h_min, else None."""
    ratio = values["overlap_over_h_min"]
    if not ratio > 0.1:
        return None
    return (f"typical contact overlap ~{ratio:.2g} h_min (P d^2/kn = "
            f"{values['overlap_estimate']:.2g}): the particles are soft on the lubrication "
            f"scale; raise contact.stiffness (up to {values['stiffness_free_up_to']:.3g} keeps "
            "the time step) for hard-particle rheology")
