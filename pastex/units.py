"""SI units: the ``[units]`` section and the map between SI and pastex's reduced system.

pastex computes in LAMMPS ``units lj`` with the small particle diameter d = 1
and the contact stiffness kn and fluid viscosity eta_f at the numbers the case
gives (``contact.stiffness``, ``lubrication.viscosity``). A ``[units]`` section
says what those are in SI: the diameter d [m], the viscosity [Pa s] and the
stiffness [N/m] (or a Young's modulus [Pa], kn = E d). Three SI values against
three reduced numbers fix the three base units of the reduced system:

    length  L* = d                                   [m]
    stress  S* = kn_SI / (kn d)                      [Pa]   (kn the reduced number)
    time    T* = eta_SI / (eta_f S*)                 [s]    (eta_f the reduced number)
    mass    M* = S* L* T*^2                          [kg]

and every other unit follows (force S* L*^2, velocity L*/T*, density M*/L*^3...).
The map is exact: the model has no other dimensional constant (no gravity, no
thermal energy), so a case and its SI twin are the same run in two unit systems
(docs/units.md). The particle density the run uses stays a numerical device
chosen for the Stokes number (``[time]``); ``units.density``, the physical one,
only gives the physical Stokes number in the summary.

With ``[units]`` a dimensional case key may be written as a quantity in SI,
``ram_velocity = "0.5 mm/s"``: :class:`QuantityReader` turns it into the
reduced number the run uses (``case.json`` holds that number and the
``[units]`` table). :func:`si_block` gives a summary's dimensional quantities
in SI (the summary's ``si`` block).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import ClassVar

from pastex.case import key_as_read, param
from pastex.errors import InputError

#: a dimension: exponents of (length, mass, time)
Dimension = tuple

#: the kinds of quantity pastex reports, their dimension and SI unit
KINDS = {
    "length": ((1, 0, 0), "m"),
    "area": ((2, 0, 0), "m^2"),
    "volume": ((3, 0, 0), "m^3"),
    "time": ((0, 0, 1), "s"),
    "rate": ((0, 0, -1), "1/s"),
    "velocity": ((1, 0, -1), "m/s"),
    "volume_rate": ((3, 0, -1), "m^3/s"),
    "diffusivity": ((2, 0, -1), "m^2/s"),
    "mass": ((0, 1, 0), "kg"),
    "density": ((-3, 1, 0), "kg/m^3"),
    "force": ((1, 1, -2), "N"),
    "stress": ((-1, 1, -2), "Pa"),
    "stiffness": ((0, 1, -2), "N/m"),
    "viscosity": ((-1, 1, -1), "Pa s"),
    "mass_rate": ((0, 1, -1), "kg/s"),
    "stress_gradient": ((-2, 1, -2), "Pa/m"),
}
_KIND_OF = {dims: kind for kind, (dims, _) in KINDS.items()}

#: SI symbols a case quantity may use: symbol -> (size in SI, dimension)
_SI_SYMBOLS = {
    "m": (1.0, (1, 0, 0)), "g": (1e-3, (0, 1, 0)), "s": (1.0, (0, 0, 1)),
    "min": (60.0, (0, 0, 1)), "N": (1.0, (1, 1, -2)), "Pa": (1.0, (-1, 1, -2)),
    "bar": (1e5, (-1, 1, -2)), "P": (0.1, (-1, 1, -1)), "Hz": (1.0, (0, 0, -1)),
}
_PREFIXES = {"G": 1e9, "M": 1e6, "k": 1e3, "c": 1e-2, "m": 1e-3, "u": 1e-6, "\u00b5": 1e-6,
             "\u03bc": 1e-6, "n": 1e-9, "p": 1e-12}
#: symbols that take no prefix
_UNPREFIXED = ("min",)
#: the words pastex's own unit strings (param metadata) are written in
_REDUCED_SYMBOLS = {"d": (1, 0, 0), "length": (1, 0, 0), "time": (0, 0, 1),
                    "mass": (0, 1, 0), "force": (1, 1, -2), "1": (0, 0, 0), "-": (0, 0, 0)}
_KNOWN_UNITS = ("m, g, s, min, N, Pa, bar, P (poise), Hz, each with a prefix p n u (or \u00b5) "
                "m c k M G; products by spaces, one '/', powers by '^' (e.g. 0.5 mm/s, "
                "1e-3 Pa s, 2.5 g/cm^3, 100 1/s)")
#: a plain decimal number followed by a unit
_QUANTITY = re.compile(r"\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*(\S.*?)\s*",
                       re.ASCII)
_NUMBER_ONLY = re.compile(r"\s*[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?\s*", re.ASCII)
_POWER = re.compile(r"(.+?)(?:\^([+-]?\d+)|([\u00b2\u00b3]))?")

#: case keys that define the reduced units and so take no SI quantity: key -> the [units] key
DEFINING_KEYS = {"contact.stiffness": "units.stiffness (or units.youngs_modulus)",
                 "lubrication.viscosity": "units.viscosity",
                 "paste.diameters": "units.diameter", "particles.diameters": "units.diameter"}
#: the sections built before the others when a case has [units]: they fix the map
DEFINING_SECTIONS = ("units", "contact", "lubrication")


@dataclass(frozen=True)
class UnitsSection:
    """SI units of the case (docs/units.md): with them every dimensional key may be given as
    an SI quantity (ram_velocity = "0.5 mm/s") and summary.json adds an `si` block; absent,
    the case is in reduced units only."""

    omit_when_unset: ClassVar[bool] = True
    diameter: float | None = param(None, "m", "the small particle diameter d, the length unit "
                                   "(paste diameters stay in d, the small one 1)", lo=0,
                                   lo_open=True, optional=True)
    viscosity: float | None = param(None, "Pa s", "the fluid viscosity eta_f; with "
                                    "lubrication.viscosity (its reduced number) it fixes the "
                                    "time unit", lo=0, lo_open=True, optional=True)
    stiffness: float | None = param(None, "N/m", "the contact stiffness kn; with "
                                    "contact.stiffness (its reduced number) it fixes the stress "
                                    "unit", lo=0, lo_open=True, optional=True)
    youngs_modulus: float | None = param(None, "Pa", "instead of stiffness: the particles' "
                                         "Young's modulus E, taken as kn = E d (a convention: "
                                         "docs/units.md)", lo=0, lo_open=True, optional=True)
    density: float | None = param(None, "kg/m^3", "the particles' physical density (optional): "
                                  "the summary then gives the physical Stokes number; the run's "
                                  "density stays the Stokes-number choice of [time]", lo=0,
                                  lo_open=True, optional=True)

    @property
    def given(self) -> bool:
        """Whether the case has SI units (any key set)."""
        return any(getattr(self, f.name) is not None for f in dataclasses.fields(self))

    def validate(self, prefix):
        if not self.given:
            return
        for key in ("diameter", "viscosity"):
            if getattr(self, key) is None:
                raise InputError(f"missing key {prefix}.{key}: [{prefix}] needs diameter [m], "
                                 "viscosity [Pa s] and stiffness [N/m] (or youngs_modulus [Pa])")
        if self.stiffness is not None and self.youngs_modulus is not None:
            raise InputError(f"{prefix}.stiffness and {prefix}.youngs_modulus are both given: "
                             f"give one (youngs_modulus E means kn = E d, here "
                             f"{self.youngs_modulus * self.diameter:g} N/m against "
                             f"{prefix}.stiffness = {self.stiffness:g} N/m)")
        if self.stiffness is None and self.youngs_modulus is None:
            raise InputError(f"missing key {prefix}.stiffness (or {prefix}.youngs_modulus): "
                             "the SI stiffness fixes the stress unit")

    @property
    def stiffness_si(self) -> float:
        """kn in SI [N/m]: the given stiffness, or E d."""
        if self.stiffness is not None:
            return self.stiffness
        return self.youngs_modulus * self.diameter


@dataclass(frozen=True)
class UnitSystem:
    """The SI size of pastex's reduced base units.

    Held as length, stress and time (the units the ``[units]`` inputs fix
    directly, so that a stress or a viscosity converts by one product);
    the mass unit is ``stress length time^2``.

    Attributes
    ----------
    length : float
        L* = d [m].
    stress : float
        S* [Pa].
    time : float
        T* [s].
    """

    length: float
    stress: float
    time: float

    @property
    def mass(self) -> float:
        """M* = S* L* T*^2 [kg]."""
        return self.stress * self.length * self.time ** 2

    def size(self, dims: Dimension) -> float:
        """SI size of the reduced unit of dimension ``dims`` (exponents of L, M, T)."""
        a, b, c = dims
        # mass = stress length time^2: L^a M^b T^c = L^(a+b) S^b T^(c+2b)
        return self.length ** (a + b) * self.stress ** b * self.time ** (c + 2 * b)

    def kind_size(self, kind: str) -> float:
        """SI size of the reduced unit of a kind of :data:`KINDS` (``"stress"``: S* [Pa])."""
        return self.size(KINDS[kind][0])

    def to_si(self, value, kind: str):
        """A reduced value (or None, or a nested dict or list of them) in SI."""
        if value is None or isinstance(value, bool):
            return value
        if isinstance(value, dict):
            return {k: self.to_si(v, kind) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [self.to_si(v, kind) for v in value]
        return float(value) * self.kind_size(kind)

    def scales(self) -> dict:
        """SI size of the reduced unit of every kind of :data:`KINDS`."""
        return {kind: self.kind_size(kind) for kind in KINDS}


def unit_system(units: UnitsSection, stiffness: float, viscosity: float) -> UnitSystem:
    """The reduced system of a case: ``[units]`` against the reduced kn and eta_f.

    Parameters
    ----------
    units : UnitsSection
        The SI values (validated: complete).
    stiffness : float
        kn as the case gives it, ``contact.stiffness`` [force/length].
    viscosity : float
        eta_f as the case gives it, ``lubrication.viscosity`` [force time/length^2].

    Raises
    ------
    InputError
        A unit (or a unit derived from them, up to a density) outside double
        precision, naming the [units] keys.
    """
    d = units.diameter
    try:        # products of extreme inputs may leave double precision
        # kn_SI / (kn d); with E given that is E / kn, one rounding fewer
        stress = (units.youngs_modulus / stiffness if units.stiffness is None
                  else units.stiffness / (stiffness * d))
        time = units.viscosity / (viscosity * stress)
    except ZeroDivisionError:
        stress, time = math.inf, math.inf
    system = UnitSystem(length=d, stress=stress, time=time)
    with_err = {}
    for kind in KINDS:
        try:
            size = system.kind_size(kind)
        except (OverflowError, ZeroDivisionError):
            size = math.inf
        if not (math.isfinite(size) and size > 0):
            with_err[kind] = size
    if with_err or not all(math.isfinite(x) and x > 0 for x in (stress, time)):
        kind, size = next(iter(with_err.items()), ("time", time))
        raise InputError(f"units.diameter = {d:g} m, units.viscosity = {units.viscosity:g} Pa s "
                         f"and the stiffness {units.stiffness_si:g} N/m against contact."
                         f"stiffness = {stiffness:g} and lubrication.viscosity = {viscosity:g} "
                         f"give a {kind} unit of {size:g} {KINDS[kind][1]}, outside double "
                         "precision: check the [units] values")
    return system


def case_system(case) -> UnitSystem | None:
    """The :class:`UnitSystem` of a case object, None without ``[units]``."""
    units = getattr(case, "units", None)
    if units is None or not units.given:
        return None
    return unit_system(units, case.contact.stiffness, case.lubrication.viscosity)


# ---------------------------------------------------------------------------
# quantities in case files

def _parse_units(text: str, symbols, prefixed: bool) -> tuple[float, Dimension] | None:
    """Size and dimension of a unit expression, None if a symbol is not known."""
    top, _, bottom = text.partition("/")
    if "/" in bottom:
        return None
    if not top.strip():
        if not bottom.strip():
            return None
        top = "1"           # "5 /s" is 5 1/s
    size, dims = 1.0, [0, 0, 0]
    for sign, part in ((1, top), (-1, bottom.strip().strip("()") if bottom else "")):
        if sign == -1 and not bottom:
            continue
        tokens = [t for t in re.split(r"[\s*\u00b7]+", part.strip()) if t]
        if not tokens:
            return None
        for token in tokens:
            m = _POWER.fullmatch(token)
            symbol = m.group(1)
            power = int(m.group(2)) if m.group(2) else {"\u00b2": 2, "\u00b3": 3}.get(
                m.group(3), 1)
            found = _symbol(symbol, symbols, prefixed)
            if found is None:
                return None
            s, d = found
            size *= s ** (sign * power)
            for i in range(3):
                dims[i] += sign * power * d[i]
    return size, tuple(dims)


def _symbol(symbol: str, symbols, prefixed: bool):
    if symbol == "1":
        return 1.0, (0, 0, 0)
    if symbol in symbols:
        return symbols[symbol] if prefixed else (1.0, symbols[symbol])
    if prefixed and len(symbol) > 1 and symbol[0] in _PREFIXES:
        base = symbol[1:]
        if base in symbols and base not in _UNPREFIXED:
            size, dims = symbols[base]
            return _PREFIXES[symbol[0]] * size, dims
    return None


def parse_quantity(text: str):
    """An SI quantity written as text (``"0.5 mm/s"``): (value in SI, dimension).

    Returns
    -------
    tuple or None
        ``(value, dims)`` with ``value`` in SI base units and ``dims`` the
        exponents of (length, mass, time); None when the text is not a
        number followed by a unit.

    Raises
    ------
    ValueError
        A number followed by something that is not a known unit.
    """
    m = _QUANTITY.fullmatch(text)
    if m is None or _NUMBER_ONLY.fullmatch(text):
        return None
    parsed = _parse_units(m.group(2), _SI_SYMBOLS, prefixed=True)
    if parsed is None:
        raise ValueError(f"unknown unit {m.group(2)!r}; known: {_KNOWN_UNITS}")
    size, dims = parsed
    return float(m.group(1)) * size, dims


def reduced_dimension(unit: str) -> Dimension | None:
    """Dimension of a case key from its documented unit (``"d/time"``), None if not convertible.

    ``d_ij`` (a multiple of each pair's reduced diameter) and units that are
    not pastex's reduced words have no single SI size.
    """
    parsed = _parse_units(unit, _REDUCED_SYMBOLS, prefixed=False)
    return None if parsed is None else parsed[1]


def describe(dims: Dimension) -> str:
    """A dimension in words with its SI unit: ``"velocity (m/s)"``."""
    kind = _KIND_OF.get(tuple(dims))
    if kind is not None:
        return f"{kind.replace('_', ' ')} ({KINDS[kind][1]})"
    if tuple(dims) == (0, 0, 0):
        return "dimensionless number"
    parts = [f"{s}^{p}" if p != 1 else s for s, p in zip(("m", "kg", "s"), dims) if p]
    return "quantity in " + " ".join(parts)


class QuantityReader:
    """Turns SI quantities in a case into reduced numbers (see :meth:`convert`).

    Until :meth:`set_system` is called (a case without ``[units]``, or the
    sections that define the units) a quantity is refused with the reason.
    """

    def __init__(self):
        self.system: UnitSystem | None = None
        self.units_given = False

    def set_system(self, system: UnitSystem | None) -> None:
        self.system = system
        self.units_given = system is not None

    def convert(self, key: str, text: str, unit: str):
        """The reduced number of ``text`` for case key ``key`` of unit ``unit``.

        Returns None when ``text`` is not a quantity at all (the caller then
        reports the wrong type).

        Raises
        ------
        InputError
            Naming the key: an unknown unit, a quantity without ``[units]``,
            for a key that defines the units or is dimensionless or relative,
            or of the wrong dimension.
        """
        try:
            parsed = parse_quantity(text)
        except ValueError as exc:
            raise InputError(f"{key} = {text!r}: {exc}") from None
        if parsed is None:
            return None
        value, dims = parsed
        if key in DEFINING_KEYS:
            raise InputError(f"{key} = {text!r}: {key} is the reduced number that, with "
                             f"{DEFINING_KEYS[key]}, defines pastex's units; give it as a "
                             f"number [{unit}] and the SI value as {DEFINING_KEYS[key]}")
        wanted = reduced_dimension(unit)
        if wanted is None:
            raise InputError(f"{key} = {text!r}: {key} is in {unit}, which has no single SI "
                             "size; give it as a number")
        if wanted == (0, 0, 0):
            raise InputError(f"{key} = {text!r}: {key} is a dimensionless number; give it "
                             "without a unit")
        if self.system is None:
            raise InputError(f"{key} = {text!r} is an SI quantity, but the case has no "
                             "[units] section to map it to pastex's reduced units: add "
                             "[units] (diameter, viscosity, stiffness; docs/units.md) or give "
                             f"{key} as a number in {unit}")
        if tuple(dims) != tuple(wanted):
            raise InputError(f"{key} = {text!r} is a {describe(dims)}, but {key} is a "
                             f"{describe(wanted)}")
        return snapped(value / self.system.size(wanted))


def snapped(x: float) -> float:
    """``x`` rounded to 15 significant digits: an SI input's reduced number.

    The SI sizes (1e-6 m, 1e-5 m) are not exact in binary, so ``40 um`` over
    d = 10 um comes out as 3.9999999999999996; 15 digits (double precision
    holds 15 to 17) give back 4, so a reduced twin written by hand is the
    same number. Any other value moves by at most 5e-16 of itself.
    """
    if not math.isfinite(x) or x == 0.0:
        return x
    return float(f"{x:.15g}")


def check_case(case) -> None:
    """Case-level [units] checks: the small diameter is the length unit.

    Raises
    ------
    InputError
        ``[units]`` with a small diameter other than 1, naming the key.
    """
    if case_system(case) is None:
        return
    for section in ("paste", "particles"):
        sec = getattr(case, section, None)
        if sec is not None and getattr(sec, "diameters", None) is not None:
            if sec.diameters[0] != 1.0:
                key = key_as_read(case, f"{section}.diameters[0]")
                raise InputError(f"{key} = {sec.diameters[0]:g}: with [units] "
                                 "the small diameter is the length unit d (units.diameter in "
                                 f"metres), so it must be 1; scale the diameters by "
                                 f"1/{sec.diameters[0]:g} and units.diameter by "
                                 f"{sec.diameters[0]:g}")


# ---------------------------------------------------------------------------
# summaries in SI

#: summary key -> kind of quantity (:data:`KINDS`); keys not here and not in
#: :data:`DIMENSIONLESS` are listed as ``unclassified`` in the si block
SUMMARY_KINDS = {
    # shared
    "time_step": "time", "duration": "time", "density": "density",
    "overlap_estimate": "length", "stiffness_free_up_to": "stiffness",
    "time_step_limits": "time",
    # rheometer
    "shear_rate": "rate", "shear_stress": "stress", "contact_shear_stress": "stress",
    "hydrodynamic_shear_stress": "stress", "particle_pressure": "stress",
    "max_pair_virial_residual": "stress", "reversal_contact_stress_initial": "stress",
    # extrusion: geometry, velocities, pressures, forces
    "barrel_width": "length", "barrel_length": "length", "die_width": "length",
    "die_length": "length", "depth": "length", "back_wall_x": "length",
    "pressure_drop_windows": "length", "insertion_box": "length", "averaged_time": "time",
    "barrel_velocity": "velocity", "die_velocity": "velocity", "ram_velocity": "velocity",
    "barrel_velocity_stderr": "velocity", "die_velocity_stderr": "velocity",
    "pressure_drop_total_stderr": "stress", "extrudate_flow_rate_stderr": "volume_rate",
    "ram_pressure_stderr": "stress", "ram_force_stderr": "force",
    "die_shear_rate": "rate", "characteristic_rate_estimate": "rate",
    "extrudate_flow_rate": "volume_rate", "window_extruded_volume": "volume",
    "ram_pressure": "stress", "ram_force": "force", "ram_force_particle": "force",
    "ram_force_pore": "force", "drive_force": "force",
    "particle_volume_initial": "volume", "particle_volume_remaining": "volume",
    "particle_volume_removed": "volume",
    # coupling and the tracked fluid
    "kernel_width": "length", "fluid_balance_error_cumulative": "volume",
    "fluid_out_total": "volume", "fluid_injected_total": "volume",
    "cavitated_volume_total": "volume", "gas_out_total": "volume",
    "seepage_fallback_inflow_total": "volume", "gas_volume_final": "volume",
    "solid_out_total": "volume", "fluid_created_total": "volume",
    "solid_fed_total": "volume", "fluid_out_feed_total": "volume", "feed_face_x": "length",
    "solid_initial": "volume", "fluid_initial": "volume", "extruded_solid": "volume",
    "extruded_fluid": "volume", "extruded_gas": "volume", "extruded_length": "length",
    "solid_remaining": "volume", "fluid_remaining": "volume", "gas_remaining": "volume",
    "migration_permeability": "area", "migration_pressure": "stress",
    "migration_viscosity": "viscosity", "migration_velocity": "velocity",
    "migration_length": "length",
    # pastex advise
    "dt_contact": "time", "dt_lubrication": "time", "characteristic_rate": "rate",
    "time_step_with_implicit_squeeze": "time",
    "lubrication_viscosity": "viscosity", "crossing_time": "time",
    "pressure_cell_size": "length",
    # column
    "layer_height": "length", "load": "stress", "preload": "stress",
    "final_settlement": "length", "final_piston_settlement": "length",
    "oedometric_modulus_apparent": "stress", "permeability": "area",
    "permeability_effective": "area", "viscosity": "viscosity", "contact_time": "time",
    "damping_time": "time", "interface_compression": "length", "c_v": "diffusivity",
    "consolidation_time": "time", "settlement_final": "length",
    # channel
    "length": "length", "height": "length", "width": "length", "clearance": "length",
    "applied_force": "force", "pressure_drop": "stress", "ram_velocity_stderr": "velocity",
    "ram_travel": "length", "solid_flow_rate": "volume_rate",
    "solid_flow_rate_stderr": "volume_rate", "mass_flow_rate": "mass_rate",
    "mean_velocity": "velocity", "wall_force": "force", "wall_force_stderr": "force",
    "ram_contact_force": "force", "ram_contact_force_stderr": "force",
    "wall_shear_stress": "stress", "wall_shear_stress_expected": "stress",
    "paste_momentum_rate": "force", "axial_stress_gradient": "stress_gradient",
    "wall_shear_stress_from_gradient": "stress", "wall_shear_stress_from_profile": "stress",
    "centreline_velocity": "velocity", "band_width_lower": "length",
    "band_width_upper": "length", "band_width": "length", "wall_shear_rate": "rate",
    "profile_window": "length",
}
for _measure in ("pressure", "axial_stress", "particle_pressure", "pore_pressure"):
    for _where in ("barrel", "entry", "die", "total"):
        SUMMARY_KINDS[f"{_measure}_drop_{_where}"] = "stress"

#: summary numbers that are the same in both systems: ratios, fractions, counts,
#: control numbers, strains, and wall-clock seconds (measured, not simulated)
DIMENSIONLESS = (
    "volume_fraction", "stokes_number", "reduced_shear_rate", "viscous_number",
    "relative_viscosity", "relative_viscosity_stderr", "contact_shear_fraction", "stress_ratio",
    "averaged_strain", "averaged_samples", "n_particles", "steps", "h_min", "h_max",
    "overlap_over_h_min", "wall_time_s", "production_wall_time_s", "paste_particle_steps",
    "squeeze_iterations_per_step", "squeeze_solves_at_maxiter",
    "checkpoints", "contacts_per_particle", "frictional_contact_share",
    "force_balance", "force_balance_with_inertia", "velocity_asymmetry",
    "wall_volume_fraction", "centre_volume_fraction", "band_fraction", "fill_fraction",
    "wall_packing_fraction", "paste_particles_initial", "paste_particles_final",
    "recycled_particles", "wall_particles", "ram_particles", "stokes_number_measured",
    "barrel_volume_fraction", "die_volume_fraction", "static_zone_cells",
    "mean_volume_fraction", "extrudate_volume_fraction", "coupling_interval", "coupling_steps",
    "pressure_cells", "fluid_balance_error_max_relative", "pressure_solver_time_s",
    "pressure_solver_iterations", "billet_volume_fraction_mapped", "die_volume_fraction_mapped",
    "billet_volume_fraction_final", "extruded_fraction", "migration_number",
    "billet_volume_fraction", "T50", "T50_series", "T50_error", "T90", "T90_series",
    "T90_error", "settlement_error_max", "pore_pressure_deviation_max",
    "pore_pressure_deviation_after_0.1", "time_factor_end",
)
_DIMENSIONLESS_PATTERNS = (re.compile(r"extrudate_(volume_fraction|gas_share)_\w+"),
                           re.compile(r"reversal_hydrodynamic_\w+"),
                           re.compile(r"reversal_first_sample_ratio"))


def kind_of(key: str) -> str | None:
    """Kind of a summary key (:data:`KINDS`), ``"-"`` if dimensionless, None if not known."""
    if key in SUMMARY_KINDS:
        return SUMMARY_KINDS[key]
    if key in DIMENSIONLESS or any(p.fullmatch(key) for p in _DIMENSIONLESS_PATTERNS):
        return "-"
    return None


def _numeric(value) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float)) or value is None:
        return True
    if isinstance(value, dict):
        return bool(value) and all(_numeric(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return bool(value) and all(_numeric(v) for v in value)
    return hasattr(value, "item")   # numpy scalar


def si_block(case, summary: dict) -> dict | None:
    """The ``si`` block of a summary: each dimensional quantity in SI, and the units.

    Parameters
    ----------
    case : case object
        With its ``[units]`` section.
    summary : dict
        The run's summary in reduced units.

    Returns
    -------
    dict or None
        None without ``[units]``. Else ``reduced_units`` (the SI size of
        each reduced unit, by kind of quantity: ``stress`` is S* [Pa]) with
        ``reduced_unit_names`` (their SI units), ``values`` (every
        dimensional summary quantity in SI) with ``value_units``,
        ``same_in_both`` (the summary's dimensionless numbers, listed, not
        repeated), ``unclassified`` (numbers of unknown dimension: none
        expected) and, with ``units.density``, ``physical`` (the physical
        density, the run's density in SI, their ratio and the physical
        Stokes number).
    """
    system = case_system(case)
    if system is None:
        return None
    values, value_units, same, unknown = {}, {}, [], []
    for key, value in summary.items():
        if not _numeric(value) or value is None:
            continue
        kind = kind_of(key)
        if kind is None:
            unknown.append(key)
        elif kind == "-":
            same.append(key)
        else:
            values[key] = system.to_si(value, kind)
            value_units[key] = KINDS[kind][1]
    block = {"reduced_units": system.scales(),
             "reduced_unit_names": {kind: unit for kind, (_, unit) in KINDS.items()},
             "values": values, "value_units": value_units,
             "same_in_both": same, "unclassified": unknown}
    rho = case.units.density
    if rho is not None:
        simulated = summary.get("density")
        if simulated is None:
            simulated = getattr(getattr(case, "paste", None), "density", None)
        if simulated is not None:
            simulated_si = system.to_si(simulated, "density")
            st = summary.get("stokes_number")
            block["physical"] = {
                "density": rho, "simulated_density": simulated_si,
                "simulated_over_physical_density": simulated_si / rho,
                "stokes_number": (None if st is None or not math.isfinite(st)
                                  else st * rho / simulated_si)}
    return block


def advice_si(case, advice: dict) -> dict | None:
    """The ``si`` entry of ``pastex advise``: the units and each dimensional figure in SI.

    A flat table (the text output shows it as ``si.KEY [UNIT]`` lines):
    the SI size of the length, time and stress units, then every figure of
    ``advice`` of known dimension (``time_step [s]``, ``duration [s]``...;
    an ``_estimate`` figure as its quantity). Non-finite values are None
    (strict JSON). None without ``[units]``.
    """
    system = case_system(case)
    if system is None:
        return None
    out = {f"{kind} unit [{KINDS[kind][1]}]": system.kind_size(kind)
           for kind in ("length", "time", "stress", "velocity")}
    for key, value in advice.items():
        kind = kind_of(key[:-len("_estimate")] if key.endswith("_estimate") else key)
        if kind in (None, "-") or isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        out[f"{key} [{KINDS[kind][1]}]"] = system.to_si(value, kind)
    return {k: (v if math.isfinite(v) else None) for k, v in out.items()}


def add_si(case, summary: dict) -> dict:
    """``summary`` with its ``si`` block when the case has ``[units]`` (in place; returned)."""
    block = si_block(case, summary)
    if block is not None:
        summary["si"] = block
    return summary
