"""The particle force field: contact springs and pairwise lubrication.

One place turns the physical model (DESIGN section 2, seed eqs. 2.2-2.3,
3.8-3.12) into LAMMPS ``pair_style`` commands, so that every scene (rheometer,
channel, die) runs the same physics.

Contacts (h < 0): Hookean normal spring ``F_n = kn delta n``, tangential
spring ``kt = 2/7 kn`` with a Coulomb cap ``|F_t| <= mu |F_n|``, no contact
damping. Particle-wall pairs use their own friction ``mu_w``. With a
critical load F_CL > 0 (seed eq. 3.12) the friction acts only on contacts
pressed harder than F_CL, and the contacts are the plugin's pair style
``contact/clm/pastex`` (docs/critical-load.md).

Lubrication (0 < h < h_max d_ij, with h_eff = max(h, h_min d_ij)):

``full``
    Kim & Karrila squeeze, shear and pump resistances (seed eq. 3.9) in the
    symmetric gap ``xi = 2 h / (a_i + a_j)``, pastex plugin pair style.
``simple``
    The chapter-2 variant (seed eq. 2.2): squeeze 1/h plus tangential log
    term, pastex plugin pair style.
``jeffrey``
    ``full`` with the rotational couplings made to match Jeffrey & Onishi's
    log terms (lever arms and a symmetric pump; docs/lubrication.md).
``lammps_poly``
    LAMMPS's own ``lubricate/poly`` (flaglog = 1), for comparison only: its
    forces are not equal and opposite for unequal radii.
``none``
    Contacts only.
"""

from __future__ import annotations

from dataclasses import dataclass

from pastex.errors import InputError

LUBRICATION_KINDS = ("full", "simple", "jeffrey", "lammps_poly", "none")

#: lubrication kinds computed by the pastex plugin pair style
PLUGIN_KINDS = ("full", "simple", "jeffrey")
#: relative velocity of the shear term (``LubricationModel.velocity``)
VELOCITY_KINDS = ("surface", "centre")
#: how the normal squeeze term is integrated in time (plugin kinds): explicit
#: with the rest (velocity Verlet, ``fix nve/sphere``) or backward in time
#: (``fix nve/implicit/pastex``, docs/time-step.md)
SQUEEZE_KINDS = ("explicit", "implicit")
#: relative residual of the implicit squeeze solve
IMPLICIT_TOLERANCE = 1e-10

#: LAMMPS pair styles that can carry the contact model
CONTACT_STYLES = ("auto", "granular", "gran/hooke/history")

#: name of the pastex plugin pair style
PLUGIN_PAIR_STYLE = "lubricate/pastex"
#: the plugin's pair style of the short-range cohesion
COHESION_PAIR_STYLE = "cohesion/pastex"
#: the plugin's contact pair style with critical-load friction
CLM_PAIR_STYLE = "contact/clm/pastex"


@dataclass(frozen=True)
class ContactModel:
    """Linear spring contacts with Coulomb friction.

    Parameters
    ----------
    stiffness : float
        Normal spring constant kn [force/length].
    friction : float
        Particle-particle Coulomb friction coefficient mu_p [-].
    wall_friction : float or None
        Particle-wall friction coefficient mu_w [-]; None means mu_p.
    tangential_ratio : float
        kt / kn [-]; 2/7 by default (seed section 2.2).
    style : str
        LAMMPS pair style of the contacts: ``granular`` (per type-pair
        coefficients), ``gran/hooke/history`` (one coefficient set for all
        pairs; the same Hookean spring, tangential spring and Coulomb cap,
        about twice as fast) or ``auto``: ``gran/hooke/history`` when every
        pair has the same friction, else ``granular``. The two differ in
        the lever arm of the tangential force (``gran/hooke/history`` the
        radius a_i, as seed eq. 4.3c; ``granular`` the contact point
        a_i - delta/2) and in how the tangential spring is turned with the
        contact plane (``granular`` keeps its length, ``gran/hooke/history``
        projects it, second order in the rotation per step). With a
        ``critical_load`` the contacts are computed by the plugin's
        ``contact/clm/pastex`` in the variant that reproduces this style.
    cohesion : float
        Pull-off force F_a between two particles in contact [force]; 0 (the
        default) means none. It falls linearly to zero over a gap of
        ``cohesion_range`` d_ij (pair style ``cohesion/pastex`` of the
        plugin); walls and the ram do not stick.
    cohesion_range : float
        Range of the cohesion as a gap in units of d_ij [-], in (0, 1).
    critical_load : float
        Critical normal force F_CL [force] of the critical-load friction
        model (seed eq. 3.12): a contact whose normal force kn delta is at
        or below F_CL is frictionless (its tangential spring released), one
        pressed harder has the Coulomb friction above. 0 (the default):
        friction on every contact, with LAMMPS's own pair styles. The same
        F_CL applies to particle-wall pairs (with ``mu_w``). One MPI rank
        only (docs/critical-load.md).
    """

    stiffness: float
    friction: float
    wall_friction: float | None = None
    tangential_ratio: float = 2.0 / 7.0
    style: str = "auto"
    cohesion: float = 0.0
    cohesion_range: float = 0.05
    critical_load: float = 0.0

    def __post_init__(self):
        if self.style not in CONTACT_STYLES:
            raise ValueError(f"contact style {self.style!r} not in {CONTACT_STYLES}")
        if not 0.0 <= self.critical_load < float("inf"):
            raise ValueError(f"critical load {self.critical_load!r} must be finite and >= 0")
        if self.cohesion < 0.0 or not 0.0 < self.cohesion_range < 1.0:
            raise ValueError(f"cohesion {self.cohesion!r} must be >= 0 and its range "
                             f"{self.cohesion_range!r} in (0, 1) d_ij")

    @property
    def tangential_stiffness(self) -> float:
        """kt [force/length]."""
        return self.tangential_ratio * self.stiffness

    def lammps_style(self, wall_types: tuple[int, ...] = ()) -> str:
        """The LAMMPS pair style of these contacts without a critical load (see ``style``)."""
        if self.style != "auto":
            return self.style
        uniform = (not wall_types or self.wall_friction is None
                   or self.wall_friction == self.friction)
        return "gran/hooke/history" if uniform else "granular"

    def pair_style(self, wall_types: tuple[int, ...] = ()) -> str:
        """The pair style that carries the contacts: ``contact/clm/pastex``
        with a critical load, else :meth:`lammps_style`."""
        return CLM_PAIR_STYLE if self.critical_load_friction else self.lammps_style(wall_types)

    @property
    def cohesive(self) -> bool:
        """Whether the particles stick (``cohesion`` > 0): the plugin is then needed."""
        return self.cohesion > 0.0

    @property
    def critical_load_friction(self) -> bool:
        """Whether friction needs a normal force above ``critical_load`` (> 0)."""
        return self.critical_load > 0.0

    @property
    def needs_plugin(self) -> bool:
        """Whether the contacts use a pair style of the pastex plugin."""
        return self.cohesive or self.critical_load_friction

    def clm_args(self, wall_types: tuple[int, ...] = ()) -> str:
        """Arguments of ``pair_style contact/clm/pastex``: kn kt mu F_CL lever L turn T.

        ``lever radius turn project`` where :meth:`lammps_style` is
        ``gran/hooke/history`` (lever arm a_i, spring projected), else
        ``lever contact turn rotate`` as ``granular`` (lever arm to the
        contact point, spring turned): with a vanishing critical load the
        style then gives the forces of the LAMMPS style it replaces.
        """
        hooke = self.lammps_style(wall_types) == "gran/hooke/history"
        variant = "lever radius turn project" if hooke else "lever contact turn rotate"
        return (f"{self.stiffness:.17g} {self.tangential_stiffness:.17g} "
                f"{self.friction:.17g} {self.critical_load:.17g} {variant}")

    def cohesion_args(self) -> str:
        """Arguments of ``pair_style cohesion/pastex``: F_a h_a."""
        return f"{self.cohesion:.17g} {self.cohesion_range:.17g}"

    def hooke_history_args(self) -> str:
        """Arguments of ``pair_style gran/hooke/history``: kn kt gamma_n gamma_t mu dampflag."""
        return (f"{self.stiffness:.17g} {self.tangential_stiffness:.17g} 0.0 0.0 "
                f"{self.friction:.17g} 0")

    def granular_coeff(self, mu: float) -> str:
        """Coefficients of LAMMPS ``pair_style granular`` for one type pair."""
        kn = self.stiffness
        kt = self.tangential_stiffness
        # zero normal and tangential damping: lubrication dissipates (seed 2.2)
        return (f"hooke {kn:.17g} 0.0 tangential linear_history {kt:.17g} 0.0 "
                f"{mu:.17g} damping mass_velocity")


@dataclass(frozen=True)
class LubricationModel:
    """Pairwise lubrication between neighbouring particles.

    Parameters
    ----------
    viscosity : float
        Fluid viscosity eta_f [force time / length^2].
    h_min : float
        Inner cutoff h_min in units of d_ij = d_i d_j / (d_i + d_j) [-].
    h_max : float
        Outer cutoff h_max in units of d_ij [-]; below 1 for the plugin kinds.
    kind : str
        One of ``full``, ``simple``, ``jeffrey``, ``lammps_poly``, ``none``.
    velocity : str
        Relative velocity that drives the shear term: ``surface`` (at the
        points of closest approach, spins included; frame invariant) or
        ``centre`` (v_i - v_j, as printed in seed eqs. 2.2b and 4.1a). Plugin
        kinds only.
    squeeze : str
        ``explicit`` (with the other forces) or ``implicit`` (backward in
        time by ``fix nve/implicit/pastex``: no lubrication limit on the
        step from the squeeze). Plugin kinds only.
    """

    viscosity: float
    h_min: float = 1e-3
    h_max: float = 0.05
    kind: str = "full"
    velocity: str = "surface"
    squeeze: str = "explicit"

    def __post_init__(self):
        if self.kind not in LUBRICATION_KINDS:
            raise ValueError(f"lubrication kind {self.kind!r} not in {LUBRICATION_KINDS}")
        if self.velocity not in VELOCITY_KINDS:
            raise ValueError(f"lubrication velocity {self.velocity!r} not in {VELOCITY_KINDS}")
        if self.velocity != "surface" and self.kind not in PLUGIN_KINDS:
            raise ValueError(f"lubrication velocity {self.velocity!r} needs one of {PLUGIN_KINDS}")
        if self.squeeze not in SQUEEZE_KINDS:
            raise ValueError(f"lubrication squeeze {self.squeeze!r} not in {SQUEEZE_KINDS}")
        if self.squeeze != "explicit" and self.kind not in PLUGIN_KINDS:
            raise ValueError(f"lubrication squeeze {self.squeeze!r} needs one of {PLUGIN_KINDS}")
        if self.kind in PLUGIN_KINDS and not self.h_max < 1.0:
            # the pair style's log(1/xi) terms need the gap ratio xi < h_max < 1; it
            # refuses h_max >= 1 once LAMMPS is running: refuse it here, by the key
            raise InputError(f"lubrication.h_max = {self.h_max:g} must be below 1 (units of "
                             f"d_ij) for lubrication.model = {self.kind!r}: the pair style's "
                             "expansions hold for gaps below one reduced diameter")


def integrator_command(fix_id: str, group: str, lubrication: LubricationModel | None) -> str:
    """The ``fix`` that integrates ``group`` under this lubrication.

    ``nve/sphere`` (velocity Verlet), or ``nve/implicit/pastex`` when the
    squeeze is implicit (the plugin must be loaded; the pair style then leaves
    the squeeze to this fix).
    """
    if lubrication is not None and lubrication.squeeze == "implicit":
        return f"fix {fix_id} {group} nve/implicit/pastex tol {IMPLICIT_TOLERANCE:g}"
    return f"fix {fix_id} {group} nve/sphere"


def reduced_diameter(d_i: float, d_j: float) -> float:
    """d_ij = d_i d_j / (d_i + d_j) [length]."""
    return d_i * d_j / (d_i + d_j)


def pair_commands(contact: ContactModel, lubrication: LubricationModel,
                  type_diameters: dict[int, float],
                  wall_types: tuple[int, ...] = ()) -> list[str]:
    """LAMMPS commands that define the pair interactions.

    Parameters
    ----------
    contact, lubrication
        The physical model.
    type_diameters : dict
        Atom type -> largest particle diameter of that type [length]; every
        type of the simulation must be listed.
    wall_types : tuple of int
        Types of frozen wall particles: pairs with them use ``mu_w``; wall-wall
        pairs are excluded from the neighbour list.

    Returns
    -------
    list of str
        ``pair_style``, ``pair_coeff`` and ``neigh_modify`` commands, and
        for ``lammps_poly`` a leading ``newton off on`` (pair off, bond
        unchanged), which lubricate/poly requires. For the plugin kinds,
        and for a cohesive contact, the plugin must already be loaded (see
        :func:`pastex.engine.plugin.load_commands`); so for a critical load
        (pair style ``contact/clm/pastex``).

    Raises
    ------
    InputError
        A critical load with ``lammps_poly``: that style needs newton pair
        off, the contact history of ``contact/clm/pastex`` newton pair on.
    """
    types = sorted(type_diameters)
    mu_w = contact.friction if contact.wall_friction is None else contact.wall_friction
    kind = lubrication.kind
    style = contact.pair_style(wall_types)
    if style == CLM_PAIR_STYLE and kind == "lammps_poly":
        raise InputError("contact.critical_load > 0 cannot run with lubrication.model = "
                         "'lammps_poly': LAMMPS's lubricate/poly needs newton pair off and the "
                         "contact history of contact/clm/pastex needs it on; use 'full'")
    # the contact sub-style with its global arguments
    head = style + {"gran/hooke/history": f" {contact.hooke_history_args()}",
                    CLM_PAIR_STYLE: f" {contact.clm_args(tuple(wall_types))}"}.get(style, "")
    # the cohesion, a third (or second) overlaid sub-style
    cohesion = f" {COHESION_PAIR_STYLE} {contact.cohesion_args()}" if contact.cohesive else ""
    if kind == "none" and not cohesion:
        cmds = [f"pair_style {head}"]
        prefix = ""
    elif kind == "none":
        cmds = [f"pair_style hybrid/overlay {head}{cohesion}"]
        prefix = f"{style} "
    elif kind == "lammps_poly":
        # flaglog=1, flagfld=0; cutoffs set per type pair below; lubricate/poly
        # refuses to run with newton pair on
        cmds = ["newton off on",
                f"pair_style hybrid/overlay {head} lubricate/poly "
                f"{lubrication.viscosity:.17g} 1 0 0.0 0.0 1 0{cohesion}"]
        prefix = f"{style} "
    else:
        cmds = [f"pair_style hybrid/overlay {head} {PLUGIN_PAIR_STYLE} "
                f"{lubrication.viscosity:.17g} {lubrication.h_min:.17g} "
                f"{lubrication.h_max:.17g} {kind}"
                + ("" if lubrication.velocity == "surface" else f" velocity {lubrication.velocity}")
                + ("" if lubrication.squeeze == "explicit" else " squeeze implicit")
                + cohesion]
        prefix = f"{style} "
    if style == "gran/hooke/history":
        cmds.append(f"pair_coeff * * {prefix}".rstrip())
    else:
        for a, ti in enumerate(types):
            for tj in types[a:]:
                wall_pair = (ti in wall_types) != (tj in wall_types)
                mu = mu_w if wall_pair else contact.friction
                coeff = f"{mu:.17g}" if style == CLM_PAIR_STYLE else contact.granular_coeff(mu)
                cmds.append(f"pair_coeff {ti} {tj} {prefix}{coeff}")
    if kind in PLUGIN_KINDS:
        cmds.append(f"pair_coeff * * {PLUGIN_PAIR_STYLE}")
    elif kind == "lammps_poly":
        for a, ti in enumerate(types):
            for tj in types[a:]:
                di, dj = type_diameters[ti], type_diameters[tj]
                dij = reduced_diameter(di, dj)
                contact_r = 0.5 * (di + dj)
                inner = contact_r + lubrication.h_min * dij
                outer = contact_r + lubrication.h_max * dij
                cmds.append(f"pair_coeff {ti} {tj} lubricate/poly {inner:.17g} {outer:.17g}")
    if contact.cohesive:
        cmds.append(f"pair_coeff * * {COHESION_PAIR_STYLE}")
        # walls and the ram do not stick to the paste
        for ti in wall_types:
            for tj in types:
                if tj not in wall_types:
                    a, b = sorted((ti, tj))
                    cmds.append(f"pair_coeff {a} {b} {COHESION_PAIR_STYLE} 0")
    for a, ti in enumerate(wall_types):
        for tj in wall_types[a:]:
            cmds.append(f"neigh_modify exclude type {ti} {tj}")
    return cmds
