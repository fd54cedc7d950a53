"""The ``[coupling]`` case section: pore pressure on or off, and how."""

from __future__ import annotations

from dataclasses import dataclass

from pastex.case import param
from pastex.errors import InputError

SCHEMES = ("implicit", "lagged")
PERMEABILITY_MODELS = ("kozeny_carman", "constant")
OUTLETS = ("seepage", "reservoir")
#: keys only the pore-pressure solve reads: an uncoupled run (``enabled = false``,
#: with or without ``track_fluid``) is the same run whatever their values
SOLVE_ONLY_KEYS = ("scheme", "bulk_modulus", "cavitation_pressure", "permeability",
                   "permeability_scale", "permeability_value", "mobility_factor",
                   "unfelt_filter")


@dataclass(frozen=True)
class CouplingSection:
    """Two-way coupling of the particles with a Darcy pore pressure (docs/coupling.md); off by default: the uncoupled baseline."""

    enabled: bool = param(False, "-", "solve the pore pressure and apply its drag to the particles")
    scheme: str = param("implicit", "-", "implicit: pressure correction against the skeleton's "
                        "inertial mobility (stable at any interval); lagged: solve p, hold the "
                        "force for `interval` steps (the naive reference)", choices=SCHEMES)
    interval: int = param(20, "-", "DEM steps per pressure solve (coupling interval N)", lo=1)
    cell_size: float | None = param(2.0, "d", "edge of the pressure cells", lo=0,
                                    lo_open=True, optional=True)
    kernel_width: float | None = param(None, "d", "support of the hat kernel that maps particles "
                                       "to cells, per axis; at least the largest particle "
                                       "diameter (default: max(2 cell_size, largest diameter))",
                                       lo=0, lo_open=True, optional=True)
    bulk_modulus: float | None = param(None, "force/d^2", "fluid bulk modulus K_f: storage "
                                       "S = (1 - phi)/K_f (default: incompressible fluid, S = 0)",
                                       lo=0, lo_open=True, optional=True)
    cavitation_pressure: float | None = param(None, "force/d^2", "lowest pore pressure (gauge, "
                                              "<= 0): suction is capped there (default: no cap)",
                                              hi=0, optional=True)
    permeability: str = param("kozeny_carman", "-", "kozeny_carman: k = d_s^2 (1-phi)^3/(180 "
                              "phi^2) with the Sauter diameter d_s; constant: permeability_value "
                              "everywhere", choices=PERMEABILITY_MODELS)
    permeability_scale: float = param(1.0, "-", "multiplier on k (sets the migration number Pi = "
                                      "k P/(mu V L) without changing the particles)", lo=0,
                                      lo_open=True)
    permeability_value: float | None = param(None, "d^2", "k of the constant model", lo=0,
                                             lo_open=True, optional=True)
    outlet: str = param("reservoir", "-", "extrusion: the die exit, reservoir (p = 0 fixed: a "
                        "liquid bath, which also feeds a paste in suction; the validated "
                        "default) or seepage (a surface to air: fluid seeps out at p = 0, none "
                        "is drawn in; suction inside closes the face)", choices=OUTLETS)
    ram_drained: bool = param(False, "-", "ram (or piston) face drained (p = 0) instead of "
                              "impermeable (the force drive's feed face is always drained: "
                              "docs/coupling.md)")
    mobility_factor: float = param(1.0, "-", "implicit scheme: multiplier on the estimated "
                                   "skeleton mobility T/(2 rho_p phi); 0 gives the lagged scheme",
                                   lo=0)
    unfelt_filter: int = param(0, "-", "implicit scheme: power m of the filter (r^m, r = the "
                               "share of the two-point mobility the drag does not transmit) "
                               "that damps pressure modes the particles cannot feel; 0 off, "
                               "1 strongest: use 1 at very small k, where cell-scale noise "
                               "piles up on long runs (docs/coupling.md)", lo=0)

    track_fluid: bool = param(False, "-", "extrusion, with enabled = false: map the particles every "
                              "interval and account for the fluid that moves with them (no "
                              "pore pressure, no drag): the baseline's extrudate composition "
                              "and the fluid it does not conserve (docs/phase-migration.md)")

    def validate(self, prefix):
        if self.cavitation_pressure is not None and self.cavitation_pressure > 0:
            raise InputError(f"{prefix}.cavitation_pressure = {self.cavitation_pressure:g} is "
                             "above zero: a cavitation pressure is a suction (gauge pressure "
                             "<= 0)")
        if self.permeability == "constant" and self.permeability_value is None:
            raise InputError(f"{prefix}.permeability_value must be given with "
                             f"{prefix}.permeability = 'constant'")

    @property
    def maps_fluid(self) -> bool:
        """Whether the coupler maps the paste and its fluid (coupled, or the
        uncoupled baseline with ``track_fluid``)."""
        return self.enabled or self.track_fluid

    def resolved_cell_size(self, scene_cell_size: float) -> float:
        """Pressure cell edge [d]."""
        return self.cell_size if self.cell_size is not None else scene_cell_size

    def resolved_kernel_width(self, scene_cell_size: float, largest: float) -> float:
        """Kernel support [d]; InputError if it is narrower than the largest particle."""
        h = self.resolved_cell_size(scene_cell_size)
        if self.kernel_width is None:
            return max(2.0 * h, largest)
        if self.kernel_width < largest:
            key = "coupling.kernel_width"
            raise InputError(f"{key} = {self.kernel_width:g} d is below the largest particle "
                             f"diameter ({largest:g} d): cells would show volume fractions "
                             "above 1; widen the kernel")
        return self.kernel_width
