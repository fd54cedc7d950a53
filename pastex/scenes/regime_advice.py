"""The ``regime`` entry of ``pastex advise``: a case placed on the seed's regime map.

Before a run, :mod:`pastex.rheology` (seed eqs. 2.7-2.10, 3.4-3.6, with
:data:`~pastex.rheology.PASTEX_CONSTANTS`) turns a case's volume fraction,
rate and material into its regime, its dimensionless numbers and an estimate
of its stresses; from the stress follow the contact overlap against h_min
(whether the particles are hard, and what hardness would cost) and, for a
coupled die, the migration number. Nothing is run. ``docs/rheology.md``
says what each figure means and how far to trust it.
"""

from __future__ import annotations

import math

from pastex.case import key_as_read
from pastex.rheology import (PASTEX_CONSTANTS, finite_or_none, flowing_volume_fraction,
                             jamming_fraction, regime_summary)

#: overlap over h_min d_ij above which the particles count as soft (pastex.engine.timestep)
_SOFT_OVERLAP = 0.1
#: closer than this below phi_J a small rheometer box jams intermittently (docs/validation.md:
#: 300 particles at phi_J - 0.015 burst to eta_r ~ 1e5, 1000 particles did not)
_NEAR_JAMMING = 0.02
_NEAR_JAMMING_COUNT = 1000
#: the ram pressure a cohesive billet holds without rate, over phi_0 F_a / d_mean^2:
#: Rumpf's form of a cohesive network's strength (phi z F_a / (pi d^2)), its
#: coordination, pi and the die's geometry in one factor, calibrated on the
#: migration study's cohesive paste (F_a 2 within 0.05 d_ij, phi_0 0.55, mu_p 1,
#: W0/W 2, L/W 0.5, coupled at k x 0.1: ram pressure 6.1 and 7.3 at V = 1/60 and
#: 0.005, where the rate term is 0.14 and 0.04; docs/phase-migration.md)
COHESIVE_PRESSURE_FACTOR = 9.8
#: a force-driven billet further than this below the volume fraction that carries the
#: drive's pressure compacts before it flows (the model-choice die's phi_0 0.5 against
#: 0.556: its uncoupled barrel compacted to 0.59, coupled at Pi ~5e-4 it held 0.55)
LOOSE_BILLET_MARGIN = 0.02


def rheometer_regime(case, plan) -> dict:
    """The regime entry of a rheometer case at its volume fraction and shear rate.

    Parameters
    ----------
    case : RheometerCase
    plan : TimeStepPlan
        Supplies the density [mass/d^3] and the time-step limits [time].

    Returns
    -------
    dict
        :func:`pastex.rheology.regime_summary` plus the hardness figures of
        :func:`hardness_figures` and ``notes`` (list of str).
    """
    p = case.particles
    d = min(p.diameters)
    out = regime_summary(p.volume_fraction, case.shear.rate, case.lubrication.viscosity,
                         case.contact.stiffness, plan.density, d, case.contact.friction)
    notes = _regime_notes(out) + _cohesion_notes(case.contact) + _critical_load_notes(case.contact)
    gap = out["distance_to_jamming"]
    if -_NEAR_JAMMING < gap < 0.0 and p.count < _NEAR_JAMMING_COUNT:
        notes.append(f"phi is {-gap:.3g} below phi_J: a box of {p.count} particles may jam "
                     f"intermittently (300 particles at phi_J - 0.015 did, docs/validation.md); "
                     f"use {key_as_read(case, 'particles.count')} >= {_NEAR_JAMMING_COUNT} "
                     "and a strain of 3 or more")
    out.update(hardness_figures(out, case.contact.stiffness, case.lubrication.h_min, d, plan))
    return _finished(out, notes)


def extrusion_regime(case, plan) -> dict:
    """The regime entry of an extrusion case at the die's estimated wall shear rate.

    Ram drive: the billet's volume fraction phi_0 and the rate from
    continuity. A billet at or above phi_J must dilate to flow: its regime is
    quasistatic, ``static_pressure_estimate`` is the stress at phi_0 and fixed
    volume, and ``pressure_estimate`` the stress at phi_J, where it can flow
    (the seed's extruded pastes sit just below phi_J, section 6.3.2). Force
    drive: the pressure is the drive's, ``F n_box / (W0 depth)``; the volume
    fraction is the one at which the model carries it at the estimated rate
    (:func:`pastex.rheology.flowing_volume_fraction`), itself an estimate.

    Parameters
    ----------
    case : ExtrusionCase
    plan : TimeStepPlan
        Supplies the rate [1/time], the density [mass/d^3] and the limits [time].

    Returns
    -------
    dict
        As :func:`rheometer_regime`, with ``drive_pressure`` (force drive)
        or ``static_pressure_estimate`` (a billet above phi_J).
    """
    paste, contact, eta = case.paste, case.contact, case.lubrication.viscosity
    d = min(paste.diameters)
    phi_j = jamming_fraction(contact.friction, PASTEX_CONSTANTS)
    args = (plan.rate, eta, contact.stiffness, plan.density, d, contact.friction)
    extra = {}
    if case.drive.kind == "force":
        p_drive = drive_pressure(case)
        phi = flowing_volume_fraction(p_drive, plan.rate, eta, contact.stiffness, plan.density,
                                      d, phi_j, PASTEX_CONSTANTS)
        out = regime_summary(phi, *args)
        # imposed: hard particles would change the volume fraction, not the pressure
        out["hard_pressure_estimate"] = p_drive
        extra["drive_pressure"] = p_drive
        notes = ["force drive: the pressure is the drive's and the rate an estimate from "
                 "it (run.rate_estimate); volume_fraction is where the model carries that "
                 "pressure at that rate"]
        phi_0 = paste.fill_fraction
        if phi - phi_0 > LOOSE_BILLET_MARGIN:
            notes.append(f"the billet (phi_0 = {phi_0:g}) is below the {phi:.3g} at which it "
                         "carries the drive's pressure: it compacts before it flows, which "
                         "the uncoupled model does freely by destroying liquid "
                         "(fluid_created_total < 0) and a coupled billet only as fast as the "
                         "liquid drains; at small Pi the two give different die velocities "
                         "and extrudates (docs/coupling.md, 'Which model')"
                         + ("" if case.coupling.enabled else
                            ": couple if the extrudate's composition matters"))
    else:
        phi_0 = paste.fill_fraction
        out = regime_summary(phi_0, *args)
        notes = []
        if phi_0 >= phi_j:
            flowing = regime_summary(phi_j, *args)
            extra["static_pressure_estimate"] = out["pressure_estimate"]
            for key in ("pressure_estimate", "shear_stress_estimate",
                        "relative_viscosity_estimate", "viscous_number", "inertial_number"):
                out[key] = flowing[key]
            notes.append(f"the billet (phi_0 = {phi_0:g}) is at or above phi_J = {phi_j:.3g}: "
                         "it must dilate to flow; pressure_estimate is the stress at phi_J, "
                         "static_pressure_estimate that at phi_0 and fixed volume; a coupled "
                         "billet holds the dilation back by suction (docs/phase-migration.md)")
    cohesion_notes = _cohesion_notes(contact)
    if case.drive.kind == "ram" and contact.cohesion > 0:
        # a yield stress of its own that the rate terms leave out
        p_coh = cohesive_pressure(paste.fill_fraction, contact.cohesion, paste.diameters)
        extra["cohesive_pressure_estimate"] = p_coh
        out["pressure_estimate"] += p_coh
        cohesion_notes = [f"contact.cohesion = {contact.cohesion:g}: pressure_estimate adds "
                          f"the cohesive billet's rate-free part, {p_coh:.3g} "
                          f"({COHESIVE_PRESSURE_FACTOR:g} phi_0 F_a / d_mean^2, calibrated on "
                          "one cohesive paste and die, docs/phase-migration.md); the other "
                          "estimates are those of the paste without cohesion"]
    notes += _regime_notes(out) + cohesion_notes + _critical_load_notes(contact)
    out.update(finite_or_none(extra))
    out.update(hardness_figures(out, contact.stiffness, case.lubrication.h_min, d, plan))
    return _finished(out, notes)


def cohesive_pressure(volume_fraction: float, pull_off: float, diameters) -> float:
    """The rate-free ram pressure of a cohesive billet [force/d^2].

    ``COHESIVE_PRESSURE_FACTOR * phi_0 * F_a / d_mean^2``, ``d_mean`` the
    mean of the paste's two diameters [d]: the scaling of a cohesive
    network's strength (Rumpf), with one factor calibrated on the migration
    study's cohesive paste (:data:`COHESIVE_PRESSURE_FACTOR`). An estimate
    for advice, within 1.6x of that paste's coupled ram pressure at ram
    speeds spanning 100x; other dies, cohesion ranges and volume fractions
    are extrapolations.
    """
    d_mean = 0.5 * (diameters[0] + diameters[1])
    return COHESIVE_PRESSURE_FACTOR * volume_fraction * pull_off / d_mean ** 2


def drive_pressure(case) -> float:
    """Pressure of the force drive, ``F n_box / (W0 depth)`` [force/d^2].

    The figure :func:`pastex.scenes.extrusion.characteristic_rate` divides by
    its assumed paste viscosity: n_box particles at ``paste.fill_fraction``
    in the insertion box each pushed by ``drive.force``.
    """
    from pastex.engine.packing import bidisperse_counts

    paste, g = case.paste, case.die.geometry()
    n1, n2 = bidisperse_counts(1000, paste.diameters, paste.small_share, paste.basis)
    volume = math.pi / 6 * (n1 * paste.diameters[0] ** 3 + n2 * paste.diameters[1] ** 3) \
        / (n1 + n2)
    n_box = paste.fill_fraction * case.insertion_length * g.barrel_width * g.depth / volume
    return case.drive.force * n_box / (g.barrel_width * g.depth)


def hardness_figures(regime: dict, stiffness: float, h_min: float, d_small: float,
                     plan) -> dict:
    """Overlap at the estimated pressure, and the stiffness and cost of hard particles.

    ``overlap_over_h_min_estimate`` is ``P d^2 / kn`` over the lubrication
    floor ``h_min d/2`` of two small spheres (:func:`pastex.engine.timestep.hardness`),
    P the estimated pressure. Below phi_J the hard-particle pressure (eq. 2.8)
    does not depend on kn, so ``stiffness_for_hard_particles`` is the kn that
    keeps its overlap at 0.1 h_min (where ``pastex run`` warns), given when
    it is above the case's kn, and ``hard_particle_cost_factor`` what that kn
    multiplies the wall time by: 1 while the step stays lubrication-limited
    (up to ``stiffness_free_up_to``), then sqrt(kn'/kn_free) (the contact
    step ~ kn^-1/2). At or above phi_J the overlap is set by the volume
    fraction, not by kn (quasistatic P d / kn = a_QS dphi^(2/3)): neither is given.

    Parameters
    ----------
    regime : dict
        From :func:`pastex.rheology.regime_summary`.
    stiffness : float
        kn [force/d].
    h_min : float
        Lubrication floor [d_ij].
    d_small : float
        Small diameter [d].
    plan : TimeStepPlan

    Returns
    -------
    dict
        ``overlap_over_h_min_estimate`` [-], and ``stiffness_for_hard_particles``
        [force/d] and ``hard_particle_cost_factor`` [-] or None, with
        ``null_reasons`` saying why (by key).
    """
    from pastex.engine.timestep import hardness

    p = regime.get("pressure_estimate")
    figures = hardness(d_small, stiffness, h_min, plan, p if p is not None else math.nan)
    out = {"overlap_over_h_min_estimate": figures["overlap_over_h_min"],
           "stiffness_for_hard_particles": None, "hard_particle_cost_factor": None}
    p_hard = regime.get("hard_pressure_estimate")
    needed = (p_hard * d_small * d_small / (_SOFT_OVERLAP * h_min * 0.5 * d_small)
              if p_hard is not None else math.nan)
    if p_hard is None:
        why = ("at or above phi_J the overlap is set by the volume fraction, not by kn: a "
               "stiffer contact does not make these particles hard")
    elif not needed > stiffness:
        why = f"the particles are hard already (overlap below {_SOFT_OVERLAP:g} h_min)"
    else:
        free = figures["stiffness_free_up_to"]
        out["stiffness_for_hard_particles"] = needed
        out["hard_particle_cost_factor"] = max(1.0, math.sqrt(needed / free))
        why = None
    out = finite_or_none(out)
    out["null_reasons"] = {k: why or "not a finite number" for k, v in out.items() if v is None}
    return out


def _finished(regime: dict, notes: list) -> dict:
    """The entry with its notes, and ``null_reasons`` last, naming every None figure."""
    reasons = regime.pop("null_reasons", {})
    reasons.update({k: "not a finite number" for k, v in regime.items()
                    if v is None and k not in reasons})
    return {**regime, "notes": list(notes), "null_reasons": reasons}


def _cohesion_notes(contact) -> list[str]:
    """What the estimates leave out for sticky particles (docs/cohesion.md)."""
    if not contact.cohesion > 0:
        return []
    return [f"contact.cohesion = {contact.cohesion:g}: the seed's regime model has no "
            "cohesion; the estimates are those of the same paste without it, and a "
            "cohesive paste is stronger (it holds a yield stress below phi_J; "
            "docs/cohesion.md)"]


def _critical_load_notes(contact) -> list[str]:
    """What the estimates assume with critical-load friction (docs/critical-load.md)."""
    if not getattr(contact, "critical_load", 0.0) > 0:
        return []
    return [f"contact.critical_load = {contact.critical_load:g}: the estimates take mu_p on "
            "every contact (the frictional branch); contacts pressed less than F_CL are "
            "frictionless, so well below the onset stress ~ F_CL/d^2 the paste is on the "
            "frictionless branch, less viscous and jamming at a higher phi "
            "(docs/critical-load.md)"]


def _regime_notes(regime: dict) -> list[str]:
    notes = []
    if regime["regime"] != regime["dominant_term"]:
        notes.append(f"the seed's thresholds (St = 1, reduced rate 1e-2) put the flow in the "
                     f"{regime['regime']} regime; the model's largest pressure term is "
                     f"{regime['dominant_term']} (docs/rheology.md)")
    return notes
