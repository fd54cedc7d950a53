"""Extrusion scene: paste flowing through a planar square-entry die (seed ch. 6).

The uncoupled baseline of the thesis: contacts + lubrication, no pore
pressure. Two drives:

force
    the seed's: a constant body force F on every particle inside an
    insertion box at the upstream end of the barrel; the box is refilled
    towards ``paste.fill_fraction`` as particles leave it; continuous feed.
ram
    a rigid plate of wall spheres advancing at constant velocity into a
    finite billet (filled at ``paste.fill_fraction``); the ram force is
    measured (the industrial protocol that Benbow-Bridgwater data need).

The outlet is open: particles past the die exit are removed and counted as
extrudate.

Each step: velocity-Verlet on the paste -> drive (body force or ram motion)
-> pair forces (contacts + lubrication, walls frozen). Every ``samples_per_interval``
snapshots within an interval: particles are binned into the mesh cells (centre
binning, as the seed's d x d x depth bins) for volume fraction, velocity and
stress; every interval: outlet removal, insertion refill, a time-series row,
and (every few intervals) a field file.

Regions used for the pressure drops (seed section 6.3.2, scaled by W0, W):
barrel start ``[x_start, x_start + W0/4]`` with ``x_start`` the end of the
insertion box (force) or the ram face (ram); barrel end
``[L_b - 3/4 W0, L_b - W0/2]``; die start ``[L_b + W/2, L_b + W]``; exit
pressure 0. Pressures are means over the centreline band |y| < W/2 of the mean
normal stress ``P = -tr(sigma)/3`` (the seed's "pressure"); the axial stress
``-sigma_xx`` is reported alongside (what a ram or transducer feels).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from pastex.case import param, read_as_field
from pastex.coupling.section import CouplingSection
from pastex.engine.forcefield import integrator_command
from pastex.errors import InputError
from pastex.geometries.die import PRESETS, SquareEntryDie
from pastex.scenes.common import (ContactSection, DumpOutput, LubricationSection, TimeSection,
                                  dump_commands, dump_stress_compute, finished_advice,
                                  half_drift, lammps_log_path, thermo_commands,
                                  window_stderr)
from pastex.units import UnitsSection, add_si
from pastex.watchdog import WatchdogSection

#: random close packing of the bidisperse paste: no billet can start denser
RANDOM_CLOSE_PACKING = 0.64
#: volume fraction the random initial fill reaches reliably (random addition: 0.38)
_RANDOM_FILL = 0.27


@dataclass(frozen=True)
class DieSection:
    """Die geometry: a preset, any dimension overridden (lengths in d)."""

    preset: str = param("small", "-", "small (W0 24, L_b 36, W 8, L 8, depth 3), medium, or seed (W0 100, L_b 300, W 20, L 160, depth 5)", choices=tuple(PRESETS))
    barrel_width: float | None = param(None, "d", "W0 (default: preset)", optional=True)
    barrel_length: float | None = param(None, "d", "inlet to die entry (default: preset)", optional=True)
    die_width: float | None = param(None, "d", "W (default: preset)", optional=True)
    die_length: float | None = param(None, "d", "die land length L (default: preset)", optional=True)
    depth: float | None = param(None, "d", "periodic depth in z (default: preset)", optional=True)
    wall_diameter: float = param(0.5, "d", "diameter of the frozen wall spheres", lo=0.1, hi=1.0)
    wall_friction: float = param(0.0, "-", "particle-wall Coulomb friction mu_w", lo=0)
    cell_size: float = param(1.0, "d", "edge of the measurement cells (seed: d)", lo=0.25)

    def geometry(self) -> SquareEntryDie:
        dims = dict(PRESETS[self.preset])
        for k in dims:
            if getattr(self, k) is not None:
                dims[k] = getattr(self, k)
        return SquareEntryDie(wall_diameter=self.wall_diameter, **dims)

    def validate(self, prefix):
        for k in ("barrel_width", "barrel_length", "die_width", "die_length", "depth"):
            v = getattr(self, k)
            if v is not None and not v > 0:
                raise InputError(f"{prefix}.{k} = {v} must be a positive length")
        self.geometry().validate(prefix)


@dataclass(frozen=True)
class PasteSection:
    """The paste: bidisperse spheres (seed section 6.2.1: d and 1.5d, 1:1 by number)."""

    diameters: tuple[float, float] = param((1.0, 1.5), "d", "small and large diameters", lo=0, lo_open=True)
    basis: str = param("number", "-", "whether small_share counts number or volume", choices=("number", "volume"))
    small_share: float = param(0.5, "-", "share of small particles (by basis)", lo=0, hi=1)
    fill_fraction: float = param(0.5, "-", "volume fraction of the insertion box (force "
                                 "drive) or of the billet phi_0 (ram), below random close "
                                 "packing", lo=0, lo_open=True, hi=RANDOM_CLOSE_PACKING,
                                 hi_open=True, why="random close packing: no billet can be "
                                 "that dense")

    def validate(self, prefix):
        if self.diameters[0] > self.diameters[1]:
            raise InputError(f"{prefix}.diameters must list the small diameter first")


@dataclass(frozen=True)
class DriveSection:
    """What pushes the paste."""

    kind: str = param("force", "-", "force: the seed's body force in an insertion box; ram: a plate at constant velocity", choices=("force", "ram"))
    force: float = param(1.0, "force", "force drive: body force F on each particle in the "
                         "insertion box (positive; the ram drive does not read it)", lo=0,
                         allowed="(0, inf); [0, inf) with the ram drive")
    insertion_length: float | None = param(None, "d", "force drive: length of the insertion box from the back wall (x = 0, or 1.5 pressure cells in where the fluid is mapped; default W0/4); coupled, the feed face a kernel half-width past it must leave two pressure cells of barrel", lo=0, lo_open=True, optional=True)
    refill_period: float | None = param(None, "time", "force drive: time between refills of the insertion box (the seed refills every step; default 0.02 over the die shear-rate estimate, a strain of 0.02, at most a sampling snapshot)", lo=0, lo_open=True, optional=True)
    ram_velocity: float = param(0.01, "d/time", "ram drive: ram speed", lo=0, lo_open=True)
    ram_stroke: float | None = param(None, "d", "ram drive: distance the ram travels (default: half of barrel_length - W0)", lo=0, lo_open=True, optional=True)

    def validate(self, prefix):
        if self.kind == "force" and not self.force > 0:
            raise InputError(f"{prefix}.force = {self.force} must be positive for the force drive")


@dataclass(frozen=True)
class RunSection:
    """Run length and sampling."""

    duration: float | None = param(None, "time", "simulated time (default: the paste crosses the barrel twice at the estimated rate; ram: the stroke)", lo=0, lo_open=True, optional=True)
    intervals: int = param(40, "-", "sampling intervals (time-series rows)", lo=4)
    samples_per_interval: int = param(5, "-", "snapshots binned per interval", lo=1)
    average_from: float = param(0.5, "-", "mean fields and summary use intervals after this fraction of the run", lo=0, hi=1, hi_open=True)
    field_frames: int = param(10, "-", "field files (VTU) written over the run", lo=0)
    rate_estimate: float | None = param(None, "1/time", "characteristic die shear rate used to choose the particle mass (default: from the drive)", lo=0, lo_open=True, optional=True)
    compaction_steps: int = param(20000, "-", "steps of the damped frictionless growth that makes the billet (shrunk spheres grown to full size in barrel and die land; about 800 contact times)", lo=100)


@dataclass(frozen=True)
class ExtrusionTimeSection(TimeSection):
    """Time step and particle mass (DESIGN section 2); St is measured at the die wall."""

    stokes_max: float = param(0.1, "-", "upper bound on St = rho gdot d^2/eta_f at the "
                              "estimated die shear rate; sets the particle density when "
                              "density is not given", lo=0, lo_open=True)


@dataclass(frozen=True)
class ExtrusionOutput(DumpOutput):
    """What a run writes besides summary.json, timeseries.csv, fields/ and profiles.csv."""

    dump_frames: int = param(0, "-", "LAMMPS dump frames over the run (OVITO); 0: none", lo=0)
    checkpoint_minutes: float = param(10.0, "min", "wall time between checkpoints (LAMMPS "
                                      "restart + the run's state, beside the output "
                                      "directory; pastex run --resume continues from the "
                                      "latest; docs/checkpoint.md), turned into output "
                                      "intervals from the cost estimate before the run; "
                                      "0 (and checkpoint_every 0): none", lo=0)
    checkpoint_every: int = param(0, "-", "output intervals (run.intervals) between "
                                  "checkpoints, instead of checkpoint_minutes; 0: from "
                                  "checkpoint_minutes", lo=0)


@dataclass(frozen=True)
class ExtrusionCase:
    """An extrusion case (``scene = "extrusion"``)."""

    scene_name: ClassVar[str] = "extrusion"
    scene: str = param("extrusion", "-", "scene to run", choices=("extrusion",))
    seed: int = param(1, "-", "random seed of the initial fill and of insertions", lo=0)
    title: str = param("", "-", "free text copied to summary.json")
    die: DieSection = field(default_factory=DieSection)
    paste: PasteSection = field(default_factory=PasteSection)
    contact: ContactSection = field(default_factory=ContactSection)
    lubrication: LubricationSection = field(default_factory=LubricationSection)
    drive: DriveSection = field(default_factory=DriveSection)
    run: RunSection = field(default_factory=RunSection)
    time: ExtrusionTimeSection = field(default_factory=ExtrusionTimeSection)
    output: ExtrusionOutput = field(default_factory=ExtrusionOutput)
    coupling: CouplingSection = field(default_factory=CouplingSection)
    watchdog: WatchdogSection = field(default_factory=WatchdogSection)
    units: UnitsSection = field(default_factory=UnitsSection)
    read_as: dict | None = read_as_field()

    def validate(self):
        g = self.die.geometry()
        g.validate("die", largest=self.paste.diameters[1])
        if self.coupling.maps_fluid:
            self.coupling.resolved_kernel_width(self.die.cell_size, self.paste.diameters[1])
            h = self.coupling.resolved_cell_size(self.die.cell_size)
            if h > 0.5 * g.die_width:
                raise InputError(f"coupling.cell_size = {h:g} d leaves fewer than two pressure "
                                 f"cells across the die (die_width = {g.die_width:g} d)")
        if self.drive.kind == "force":
            ins = self.insertion_length
            if ins >= g.barrel_length - 0.75 * g.barrel_width:
                raise InputError(f"drive.insertion_length = {ins:g} leaves no barrel between "
                                 "the insertion box and the entry region: shorten it or "
                                 "lengthen die.barrel_length")
            if self.coupling.maps_fluid:
                self.feed_face_x()
        elif self.stroke >= g.barrel_length - g.barrel_width:
            raise InputError(f"drive.ram_stroke = {self.stroke:g} would bring the ram into "
                             f"the entry region (within W0 = {g.barrel_width:g} of the die "
                             "entry): shorten it or lengthen die.barrel_length")

    @property
    def insertion_length(self) -> float:
        g = self.die.geometry()
        return self.drive.insertion_length or 0.25 * g.barrel_width

    @property
    def back_wall_x(self) -> float:
        """The back wall's (or the ram's starting) x [d]: 1.5 pressure cells in
        where the fluid is mapped, else 0."""
        cpl = self.coupling
        return 1.5 * cpl.resolved_cell_size(self.die.cell_size) if cpl.maps_fluid else 0.0

    def migration_length(self) -> float:
        """L of the migration number Pi = k P/(mu V L) [d]: the paste's length
        along which its liquid drains at the start, from where the pressure
        domain begins (the ram face, or the coupled force drive's feed face)
        to the die entry."""
        start = (self.feed_face_x() if self.drive.kind != "ram" and self.coupling.maps_fluid
                 else self.back_wall_x)
        return self.die.geometry().x_entry - start

    def feed_face_x(self) -> float:
        """The coupled force drive's feed face [d] (docs/coupling.md).

        The first pressure-mesh node line a kernel half-width past the
        insertion box, so that the paste a refill inserts lies wholly in the
        feed zone behind it. InputError if it leaves less than two pressure
        cells of barrel before the die entry.
        """
        from pastex.geometries.die_mesh import segment_cells

        g, cpl = self.die.geometry(), self.coupling
        h = cpl.resolved_cell_size(self.die.cell_size)
        b = 0.5 * cpl.resolved_kernel_width(self.die.cell_size, self.paste.diameters[1])
        # the barrel's node lines are uniform (the die's mesh is not graded)
        spacing = g.x_entry / segment_cells(g.x_entry, h)
        need = self.back_wall_x + self.insertion_length + b
        face = math.ceil(need / spacing - 1e-9) * spacing
        if face > g.x_entry - 2.0 * h + 1e-9:
            raise InputError(
                f"drive.insertion_length = {self.insertion_length:g} d: the coupled force "
                f"drive's feed face (a kernel half-width, {b:g} d, past the insertion box, "
                f"on a pressure-cell face) must leave at least two pressure cells "
                f"({2 * h:g} d) of barrel before the die entry at x = {g.x_entry:g} d: "
                "shorten drive.insertion_length, lengthen die.barrel_length or use smaller "
                "coupling.cell_size")
        return float(face)

    @property
    def stroke(self) -> float:
        g = self.die.geometry()
        return self.drive.ram_stroke or 0.5 * max(0.0, g.barrel_length - g.barrel_width)


# ---------------------------------------------------------------------------
# physics estimates used before the run

#: relative viscosity assumed for the a priori rate estimate of the force drive
_ETA_R_GUESS = 600.0


def _mean_particle_volume(paste: PasteSection) -> float:
    from pastex.engine.packing import bidisperse_counts

    n1, n2 = bidisperse_counts(1000, paste.diameters, paste.small_share, paste.basis)
    return math.pi / 6 * (n1 * paste.diameters[0] ** 3 + n2 * paste.diameters[1] ** 3) / (n1 + n2)


def _number_share(paste: PasteSection) -> float:
    """Share of small particles by number [-]."""
    from pastex.engine.packing import number_share

    return number_share(paste.diameters, paste.small_share, paste.basis)


def refill_chunks(case: ExtrusionCase, sub: int, dt: float) -> list[int]:
    """DEM steps of each piece a snapshot's ``sub`` steps are run in, with a
    refill of the insertion box after each (force drive; the ram drive: one).

    Refilled once per interval, the box emptied by the paste's travel and
    the refill dropped a layer of loose spheres behind it, which the drive
    accelerated in free flight onto the paste: the kinetic energy rose from
    0.02 to 58 after the first refill on the model-choice reference. The seed
    refills every step; ``drive.refill_period`` (default a strain of 0.02 at
    the die shear-rate estimate) keeps each refill to a few spheres.
    """
    if case.drive.kind != "force":
        return [sub]
    period = case.drive.refill_period or 0.02 / characteristic_rate(case)
    m = max(1, min(sub, int(round(sub * dt / period))))
    return [len(piece) for piece in np.array_split(np.arange(sub), m)]


def characteristic_rate(case: ExtrusionCase) -> float:
    """Die wall shear-rate estimate ``2 V_die / W`` [1/time] used to choose the mass.

    Ram drive: exact from continuity, ``V_die = V_ram W0/W``. Force drive: the
    drive pressure ``P_d = F n_box / (W0 depth)`` over an assumed paste
    viscosity ``600 eta_f`` (calibrated on the small die at phi ~ 0.57); it
    scales as F/eta_f,
    so runs that differ only by F or eta_f get the same St.
    """
    if case.run.rate_estimate is not None:
        return case.run.rate_estimate
    g = case.die.geometry()
    if case.drive.kind == "ram":
        return 2.0 * case.drive.ram_velocity * g.contraction_ratio / g.die_width
    n_box = case.paste.fill_fraction * case.insertion_length * g.barrel_width * g.depth \
        / _mean_particle_volume(case.paste)
    p_drive = case.drive.force * n_box / (g.barrel_width * g.depth)
    return p_drive / (_ETA_R_GUESS * case.lubrication.viscosity)


def time_step_plan(case: ExtrusionCase):
    """Time step, density and control numbers of an extrusion case."""
    from pastex.engine.timestep import plan_time_step

    t = case.time
    return plan_time_step(case.paste.diameters, case.contact.model(case.die.wall_friction),
                          case.lubrication.as_model(), characteristic_rate(case), t.stokes_max,
                          density=t.density, dt=t.dt, contact_resolution=t.contact_resolution,
                          lubrication_safety=t.lubrication_safety,
                          frozen_diameters=(case.die.wall_diameter,))


def run_duration(case: ExtrusionCase) -> float:
    """Simulated time of the run [time]."""
    if case.run.duration is not None:
        return case.run.duration
    g = case.die.geometry()
    if case.drive.kind == "ram":
        return case.stroke / case.drive.ram_velocity
    v_die = 0.5 * characteristic_rate(case) * g.die_width
    v_barrel = v_die / g.contraction_ratio
    return 2.0 * g.barrel_length / v_barrel


_SPEED_ESTIMATE = 2.0e6  # particle-steps/s of the full model on one core


def _size(case: ExtrusionCase, plan) -> tuple[int, int]:
    """Estimated paste particles and the production's steps [-, -]."""
    g = case.die.geometry()
    # the billet fills barrel (behind the back wall's 1.5 pressure cells
    # where the fluid is mapped) and die land at the fill fraction
    x_back = case.back_wall_x
    n = round(((g.barrel_length - x_back) * g.barrel_width + g.die_length * g.die_width)
              * g.depth * case.paste.fill_fraction / _mean_particle_volume(case.paste))
    return n, math.ceil(run_duration(case) / plan.dt)


def advise_cost(case: ExtrusionCase) -> float:
    """A machine-independent cost figure [s]: particle-steps at a fixed speed.

    What the checkpoints' ``minutes`` are turned into intervals with (so that
    they depend on the case alone, docs/checkpoint.md); the wall-time
    estimate of :func:`advise` is :func:`wall_time_estimate`.
    """
    n, steps = _size(case, time_step_plan(case))
    return steps * n / _SPEED_ESTIMATE


#: production speed of a die over the probe's periodic box's, and the same for
#: the billet's preparation (walls, the stress averages, refills and the
#: Python between intervals; fitted on dies that are not shipped examples,
#: docs/scaling.md "Cost estimates")
DIE_PRODUCTION_FACTOR = 0.48
DIE_PREPARATION_FACTOR = 0.55
#: cost of one coupling step in paste particle-steps of the uncoupled die:
#: COUPLING_PARTICLE_STEPS per paste sphere (mapping, drag) and
#: COUPLING_CELL_STEPS per pressure cell (the solves, cavitation's rounds
#: included); fitted on six coupled/uncoupled pairs measured side by side
#: (docs/scaling.md "Cost estimates": 138-960 cells, 580-1700 spheres, the
#: coupled speed over the uncoupled one within 0.04 of each measured ratio,
#: 0.45-0.81)
COUPLING_PARTICLE_STEPS = 3.0
COUPLING_CELL_STEPS = 11.5


def speed_inputs(case: ExtrusionCase, plan) -> tuple:
    """What the cost probe times for a die case: the production force field
    and the paste's box, as :func:`pastex.cost.measured_speed` takes them
    (contact, lubrication, diameters, number share, volume fraction, density,
    time step, rate)."""
    from pastex.rheology import jamming_fraction

    # uncoupled, a billet looser than its jamming point compacts in the barrel
    # under the drive (the seed's Case A paste on the small die: phi 0.5 ->
    # 0.58, phi_J(mu_p = 1) = 0.585), and a denser paste costs more per step;
    # coupled, its liquid holds the volume
    phi = case.paste.fill_fraction
    if not case.coupling.enabled:
        phi = max(phi, float(jamming_fraction(case.contact.friction)))
    return (case.contact.model(case.die.wall_friction), case.lubrication.as_model(),
            case.paste.diameters, _number_share(case.paste), phi, plan.density, plan.dt,
            characteristic_rate(case))


def wall_time_estimate(case: ExtrusionCase, plan=None, probe: bool | None = None) -> dict:
    """Wall time of a run of ``case`` on this machine [s], and what it rests on.

    The preparation's and the production's particle-steps over the speeds of
    their force fields measured on this machine (:func:`pastex.cost.measured_speed`)
    and the die's factors; a ram-driven run loses the extruded paste, so its
    mean particle count is used.

    Returns
    -------
    dict
        As :func:`pastex.cost.estimate`.
    """
    from pastex.cost import estimate, measured_speed

    plan = plan or time_step_plan(case)
    g = case.die.geometry()
    n, steps = _size(case, plan)
    speed = measured_speed(*speed_inputs(case, plan), static=_SPEED_ESTIMATE, probe=probe)
    n_mean = n
    if case.drive.kind == "ram":
        swept = case.stroke * g.barrel_width * g.depth * case.paste.fill_fraction
        n_mean = max(0.5 * n, n - 0.5 * swept / _mean_particle_volume(case.paste))
    production_steps = n_mean * steps
    if case.coupling.enabled:
        production_steps += coupling_particle_steps(case, n_mean, steps)
    return estimate(speed, n * (case.run.compaction_steps + _SETTLE_STEPS), production_steps,
                    DIE_PREPARATION_FACTOR, DIE_PRODUCTION_FACTOR)


def pressure_cell_count(case: ExtrusionCase) -> int:
    """Cells of the case's pressure mesh [-] (the whole die, at the coupling's cell size).

    Counted as :func:`pastex.geometries.die_mesh.square_entry_die_mesh` lays
    them out (each straight segment ceil(length / h) cells), without building
    the mesh: advise prices a case before its size is refused.
    """
    from pastex.geometries.die_mesh import segment_cells

    h = case.coupling.resolved_cell_size(case.die.cell_size)
    g = case.die.geometry()

    def n(length):
        return segment_cells(length, h) if length > 0 else 0

    across = 2 * n(0.5 * (g.barrel_width - g.die_width)) + n(g.die_width)
    return int(n(g.barrel_length) * across + n(g.die_length) * n(g.die_width))


def coupling_particle_steps(case: ExtrusionCase, particles: float, steps: int) -> float:
    """The pressure coupling's cost over a run, in the die's paste particle-steps [-].

    One coupling step every ``coupling.interval`` steps, each costing
    :data:`COUPLING_PARTICLE_STEPS` per paste sphere and
    :data:`COUPLING_CELL_STEPS` per pressure cell: the solve grows with the
    mesh, not with the paste, so finer cells cost in proportion (1 d cells
    on the migration billet run at 0.45-0.47 of the uncoupled speed, 2 d
    cells at 0.74).
    """
    per_step = (COUPLING_PARTICLE_STEPS * particles
                + COUPLING_CELL_STEPS * pressure_cell_count(case))
    return steps / case.coupling.interval * per_step


def advise(case: ExtrusionCase) -> dict:
    """What a run of ``case`` would use and cost, without running it."""
    from pastex.scenes.regime_advice import extrusion_regime

    plan = time_step_plan(case)
    g = case.die.geometry()
    n, steps = _size(case, plan)
    warnings = list(plan.warnings)
    regime = extrusion_regime(case, plan)
    coupling = {"coupling": case.coupling.enabled}
    if case.coupling.enabled:
        from pastex.coupling.coupler import lagged_interval_limit, paste_sauter_diameter

        cpl = case.coupling
        # the paste compacts at the die entry: judge at phi_0 + 0.04 (k is
        # ~2/3 of its billet value there); the test die's lagged runs are
        # stable at N = 10 and not at N = 20 against this estimate of 16
        phi = min(case.paste.fill_fraction + 0.04, RANDOM_CLOSE_PACKING)
        limit = lagged_interval_limit(cpl, density=plan.density, volume_fraction=phi,
                                      viscosity=case.lubrication.viscosity, dt=plan.dt,
                                      sauter=paste_sauter_diameter(case.paste.diameters,
                                                                   case.paste.small_share,
                                                                   case.paste.basis))
        coupling.update(coupling_scheme=cpl.scheme, coupling_interval=cpl.interval,
                        pressure_cell_size=cpl.resolved_cell_size(case.die.cell_size),
                        lagged_interval_limit=limit)
        if cpl.scheme == "lagged" and cpl.interval > limit:
            warnings.append(f"coupling.interval = {cpl.interval} is above the lagged scheme's "
                            f"stability limit (~{limit:.3g} steps, N dt < 2 rho_p phi k/mu at "
                            f"phi = {phi:.2f}; "
                            "docs/coupling.md): use coupling.scheme = 'implicit' or a shorter "
                            "interval")
        if cpl.scheme == "implicit" and limit < 1.0 and cpl.unfelt_filter == 0:
            # the long small-k billet: noise in the modes the drag cannot
            # transmit grew 40-fold and the run lost atoms without the filter
            warnings.append(f"the permeability is very small (lagged limit {limit:.2g} steps): "
                            "on long runs cell-scale pressure noise can pile up in the "
                            "implicit scheme; set coupling.unfelt_filter = 1 "
                            "(docs/coupling.md)")
    # Pi before the run (coupled or not: it says whether to couple): P from
    # the regime model at the rate estimate (the force drive's own pressure);
    # 600 eta_f gdot if the model has none
    rate = characteristic_rate(case)
    p_est = regime["pressure_estimate"] or _ETA_R_GUESS * case.lubrication.viscosity * rate
    v = (case.drive.ram_velocity if case.drive.kind == "ram"
         else 0.5 * rate * g.die_width / g.contraction_ratio)     # the barrel's
    mig = _migration_inputs(case, p_est, v, case.migration_length(),
                            case.paste.fill_fraction)
    coupling.update({f"{k}_estimate": x for k, x in mig.items()})
    coupling["model_advice"] = coupling_advice(mig["migration_number"], case.coupling.enabled)
    warning = coupling["model_advice"].pop("warning")
    if warning:
        warnings.append(warning)
    return finished_advice({
        **coupling,
        "scene": "extrusion", "drive": case.drive.kind,
        "characteristic_rate": characteristic_rate(case),
        "stokes_number": plan.stokes_number, "reduced_shear_rate": plan.reduced_shear_rate,
        "density": plan.density, "time_step": plan.dt, "time_step_limited_by": plan.limited_by,
        "dt_contact": plan.dt_contact, "dt_lubrication": plan.dt_lubrication,
        "time_step_with_implicit_squeeze": plan.dt_implicit,
        "duration": run_duration(case), "steps": steps, "particles_estimate": n,
        "particle_steps": steps * n, **wall_time_estimate(case, plan),
        "regime": regime,
        **_model_choice(case),
    }, warnings)


def _model_choice(case: ExtrusionCase) -> dict:
    """``model_choice``: the model-choice chart's verdicts for this case
    (:mod:`pastex.model_choice`), when the chart is shipped."""
    from pastex.model_choice import advice

    found = advice(case)
    return {} if found is None else {"model_choice": found}


# ---------------------------------------------------------------------------
# initial fill


def _sphere_count(volume: float, diameters, small_share: float) -> float:
    """Spheres of ``volume`` [d^3] in all at number share ``small_share`` [-]."""
    v_small, v_large = (np.pi / 6 * x ** 3 for x in diameters)
    return volume / (small_share * v_small + (1.0 - small_share) * v_large)


def _share_to_draw(small_share: float, total: float, have) -> tuple[float, np.ndarray]:
    """Number share of small spheres to draw next, and what is missing of each size [-].

    ``total`` spheres at ``small_share``, of which ``have`` (small, large)
    are placed: the draw makes up what is missing of each, so that a size
    rejected more often still reaches its count (``small_share`` once
    nothing is missing).
    """
    missing = np.maximum(np.array([small_share, 1.0 - small_share]) * total
                         - np.asarray(have, float), 0.0)
    share = missing[0] / missing.sum() if missing.sum() > 0 else small_share
    return share, missing


def random_fill(lo, hi, diameters, small_share, rng, target_fraction, depth,
                existing=None, existing_radius=None, gap=0.02, batches=400):
    """Random sequential addition of non-overlapping spheres in a box.

    Vectorised in batches: candidates overlapping placed spheres are rejected
    with a k-d tree, and overlaps among the accepted candidates of one batch
    are resolved by dropping the later sphere of each pair. Periodic in z
    (images at +-depth). Reaches phi ~ 0.3 (the random-addition limit is 0.38).

    Parameters
    ----------
    lo, hi : (3,) arrays
        Box corners of the sphere centres [d].
    diameters : (float, float)
        Small and large diameters [d].
    small_share : float
        Number share of small spheres [-].
    rng : numpy Generator
    target_fraction : float
        Stop when the placed volume reaches this fraction of the box [-].
    depth : float
        Periodic z length [d].
    existing, existing_radius : arrays, optional
        Spheres already present (positions (m, 3), radii (m,)) to avoid.
    gap : float
        Minimum surface gap [d].
    batches : int
        Most batches of candidates; each draws its sizes in proportion to
        what is still missing of each (near the random-addition limit the
        large ones need a few hundred batches to reach their count).

    Returns
    -------
    (positions (n, 3), diameters (n,))
    """
    from scipy.spatial import cKDTree

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    box_vol = float(np.prod(hi - lo))
    pos = np.zeros((0, 3)) if existing is None else np.asarray(existing, float)
    rad = np.zeros(0) if existing_radius is None else np.asarray(existing_radius, float)
    n_old = len(pos)
    r_max = 0.5 * max(diameters)
    # (existing spheres, walls' among them, may be larger than the candidates)
    cut = r_max + max(r_max, float(rad.max()) if n_old else 0.0) + gap
    # periodic only in z: x and y boxes far larger than any coordinate
    origin = np.array([min(lo[0], pos[:, 0].min() if n_old else lo[0]) - 1.0,
                       min(lo[1], pos[:, 1].min() if n_old else lo[1]) - 1.0, 0.0])
    span = max(hi[0], pos[:, 0].max() if n_old else hi[0]) - origin[0]
    span_y = max(hi[1], pos[:, 1].max() if n_old else hi[1]) - origin[1]
    boxsize = np.array([4 * span + 10, 4 * span_y + 10, depth])
    placed = 0.0
    # the numbers of small and large spheres the target volume holds at the
    # share asked for; large candidates are rejected more often (a larger
    # excluded volume), so each batch draws its sizes in proportion to what
    # is still missing of each, or the fill ends up rich in small spheres
    # (0.73 small by number for 0.5 asked, on the small die at phi = 0.62)
    n_target = _sphere_count(target_fraction * box_vol, diameters, small_share)
    have = np.zeros(2)
    batch = max(64, int(target_fraction * box_vol / (np.pi / 6 * np.mean(np.power(diameters, 3))) / 4))
    tree = None
    for _ in range(batches):
        if placed >= target_fraction * box_vol:
            break
        share, missing = _share_to_draw(small_share, n_target, have)
        cand = lo + rng.random((batch, 3)) * (hi - lo)
        rc = 0.5 * np.where(rng.random(batch) < share, diameters[0], diameters[1])
        cp = cand - origin
        cp[:, 2] = np.mod(cp[:, 2], depth)
        keep = np.ones(batch, bool)
        # candidates against the spheres present (their tree kept while none
        # is added: the pairs among those are never listed), then among
        # themselves, the later of two overlapping ones dropped
        if len(pos) and (tree is None or tree.n != len(pos)):
            pp = pos - origin
            pp[:, 2] = np.mod(pp[:, 2], depth)
            tree = cKDTree(pp, boxsize=boxsize)
        ctree = cKDTree(cp, boxsize=boxsize)
        if len(pos):
            near = ctree.sparse_distance_matrix(tree, cut, output_type="ndarray")
            keep[near["i"][near["v"] < rc[near["i"]] + rad[near["j"]] + gap]] = False
        pairs = ctree.query_pairs(2 * r_max + gap, output_type="ndarray")
        if len(pairs):
            d = cp[pairs[:, 0]] - cp[pairs[:, 1]]
            d[:, 2] -= depth * np.round(d[:, 2] / depth)
            hit = np.linalg.norm(d, axis=1) < rc[pairs[:, 0]] + rc[pairs[:, 1]] + gap
            keep[np.max(pairs[hit], axis=1)] = False
        # no size beyond its count (a batch is large against the last few missing)
        small = np.isclose(rc, 0.5 * diameters[0])
        rank = np.where(small, np.cumsum(small & keep), np.cumsum(~small & keep))
        keep &= rank <= np.ceil(np.where(small, missing[0], missing[1]))
        cand, rc = cand[keep], rc[keep]
        need = target_fraction * box_vol - placed
        vols = 4.0 / 3.0 * np.pi * rc**3
        take = min(len(cand), int(np.searchsorted(np.cumsum(vols), need)) + 1)
        pos = np.concatenate([pos, cand[:take]])
        rad = np.concatenate([rad, rc[:take]])
        placed += vols[:take].sum()
        small = np.isclose(rc[:take], 0.5 * diameters[0])
        have += [small.sum(), (~small).sum()]
    return pos[n_old:], 2.0 * rad[n_old:]


class _Binner:
    """Accumulates per-cell sums of particle data between resets."""

    FIELDS = ("volume", "vx", "vy", "vz", "sxx", "syy", "szz", "sxy", "hxx", "hyy", "hzz", "count",
              "pore")

    def __init__(self, n_cells):
        self.n = n_cells
        self.reset()

    def reset(self):
        self.sums = np.zeros((len(self.FIELDS), self.n))
        self.snapshots = 0

    def add(self, weights, vol, v, stress, hydro, pore=None):
        """Add one snapshot: particle data spread with the kernel ``weights``.

        ``pore`` is the pore pressure per cell [force/d^2] (None: uncoupled).
        """
        cols = np.column_stack([vol, vol * v[:, 0], vol * v[:, 1], vol * v[:, 2], stress[:, 0],
                                stress[:, 1], stress[:, 2], stress[:, 3], hydro[:, 0],
                                hydro[:, 1], hydro[:, 2], np.ones_like(vol)])
        self.sums[:12] += weights.spread(cols).T
        if pore is not None:
            self.sums[12] += pore
        self.snapshots += 1

    def fields(self, cell_volume) -> dict:
        """Cell fields: volume fraction, velocity, stresses [stress units]."""
        s = self.sums / max(1, self.snapshots)
        vol = s[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            occupied = vol > 0
            vel = np.where(occupied, s[1:4] / vol, np.nan).T
            # per-atom stress (LAMMPS stress/atom, pressure x volume) -> sigma = sum / V
            sig = s[4:8] / cell_volume
            hyd = s[8:11] / cell_volume
        nan = np.where(occupied, 1.0, np.nan)
        p_particle = -(sig[0] + sig[1] + sig[2]) / 3.0 * nan
        p_hydro = -(hyd[0] + hyd[1] + hyd[2]) / 3.0 * nan
        pore = s[12] * nan
        # total stress = particle stress - p I (DESIGN section 4)
        return {
            "volume_fraction": vol / cell_volume,
            "velocity": vel,
            "speed": np.linalg.norm(vel, axis=1),
            "pressure": p_particle + pore,
            "axial_stress": -sig[0] * nan + pore,
            "shear_stress": sig[3] * nan,
            "particle_pressure": p_particle,
            "pore_pressure": pore,
            "hydrodynamic_pressure": p_hydro,
            "contact_pressure": p_particle - p_hydro,
        }


# ---------------------------------------------------------------------------
# the run

#: summary figures with a standard error (``KEY_stderr``) from their window's
#: time-series rows, by the row column the error is taken over
WINDOW_STDERR = {"die_velocity": "die_velocity", "barrel_velocity": "barrel_velocity",
                 "pressure_drop_total": "pressure_drop_total",
                 "extrudate_flow_rate": "flow_rate"}
#: ... and with the ram drive
RAM_WINDOW_STDERR = {"ram_pressure": "ram_pressure", "ram_force": "ram_force"}
_PASTE_TYPES = (1, 2)
_WALL, _RAM = 3, 4
#: steps of the grown billet settling at rest after the growth
_SETTLE_STEPS = 5000
#: steps between load-balance checks on several MPI ranks
_BALANCE_EVERY = 1000


class ExtrusionRun:
    """One extrusion simulation (build with the case, then :meth:`execute`)."""

    def __init__(self, case: ExtrusionCase, out_dir: Path, quiet: bool = False):
        from pastex.coupling.mapping import KernelMap

        self.case = case
        self.out = Path(out_dir)
        self.quiet = quiet
        self.geom = case.die.geometry()
        self.mesh = self.geom.fluid_mesh(case.die.cell_size)
        g, largest = self.geom, case.paste.diameters[1]
        # the measurement fields use the coupler's kind of mapping: smooth
        # kernel weights, never phi > 1
        self.locator = KernelMap(self.mesh, max(2.0 * case.die.cell_size, largest),
                                 depth=g.depth, open_region=lambda x, y: x > g.x_exit)
        half = 0.5 * self.locator.kernel_width
        if case.coupling.maps_fluid:
            half = max(half, 0.5 * case.coupling.resolved_kernel_width(case.die.cell_size,
                                                                       largest))
        #: particles are removed once their kernel has left the die exit
        self.reach = max(0.5, half)
        self.x_remove = g.x_exit + self.reach
        self.cell_volume = self.locator.cell_volumes
        self.plan = time_step_plan(case)
        self.duration = run_duration(case)
        self.rng = np.random.default_rng(case.seed)
        self.diam = case.paste.diameters
        self.extruded_volume = 0.0
        self.next_id = 1
        self._ran = False
        self.x_back = 0.0
        self.tracks = False
        self._frames: dict[str, list] = {}
        #: small and large spheres the refill has inserted so far [-]
        self.refilled = [0, 0]

    # -- regions -------------------------------------------------------------
    def _regions(self):
        g = self.geom
        c = self.locator.centers
        band = np.abs(c[:, 1]) < 0.5 * g.die_width
        w0, w, xe = g.barrel_width, g.die_width, g.x_entry
        self.x_start0 = self.x_back + (self.case.insertion_length if self.case.drive.kind == "force" else 0.0)

        def xband(a, b):
            return band & (c[:, 0] >= a) & (c[:, 0] <= b)

        self.band = band
        self.xband = xband
        self.reg_barrel_end = xband(max(self.x_start0, xe - 0.75 * w0), xe - 0.5 * w0)
        self.reg_die_start = xband(xe + 0.5 * w, min(g.x_exit, xe + w))
        self.reg_extrudate = (c[:, 0] > max(xe, g.x_exit - w)) & (c[:, 0] <= g.x_exit)
        self.reg_die = (c[:, 0] > xe + 0.5 * w) & (c[:, 0] <= g.x_exit)
        self.reg_corner = (c[:, 0] > xe - 0.5 * w0) & (c[:, 0] < xe) & ~band

    # -- setup -------------------------------------------------------------
    def _create(self, pos, types, diam):
        """Add particles with their diameters and the run's density."""
        n = len(pos)
        if n == 0:
            return
        bulk = self.eng.lmp.extract_global("ntimestep") == 0 and not self._ran
        if not bulk:
            # create_atoms numbers new atoms from the largest ID present (removed
            # extrudate leaves gaps: IDs are kept so that the coupler can follow
            # each particle over a coupling interval)
            present = self.eng.atoms("id")["id"]
            self.next_id = int(present.max()) + 1 if len(present) else 1
        first, last = self.next_id, self.next_id + n - 1
        self.next_id += n
        if bulk:
            self.eng.lmp.create_atoms(n, list(range(first, last + 1)), list(map(int, types)),
                                      np.ravel(pos).tolist())
        else:
            # the library's bulk create_atoms does not grow the per-atom arrays of
            # fixes defined by then (granular history, ave/atom) and crashes:
            # insert with the create_atoms command (a few dozen per interval)
            self.eng.commands(f"create_atoms {int(t)} single {p[0]:.17g} {p[1]:.17g} "
                              f"{p[2]:.17g} units box" for t, p in zip(types, pos))
        self._set_diameters(first, np.asarray(diam, float))

    def _set_diameters(self, first: int, diam: np.ndarray) -> None:
        """Give atoms ``first`` ... ``first + len(diam) - 1`` the diameters
        ``diam`` [d] (found by ID: atoms are re-sorted between runs) and the
        mass of the run's density."""
        last = first + len(diam) - 1
        self.eng.set_atoms("radius", np.arange(first, last + 1), 0.5 * diam)
        # mass from the radius just set
        self.eng.command(f"set atom {first}*{last} density {self.plan.density:.17g}")

    def setup(self):
        """Walls, a billet (or barrel fill), then the production model.

        The paste is placed by random addition with shrunk diameters in the
        barrel [0, L_b] and the die land (closed by a temporary plug across
        the exit) and grown to full size with damped contacts only, so that
        both hold it uniformly at ``paste.fill_fraction``. The plug is removed
        and the production force field (contacts + lubrication) switched on.
        The ram plate starts at x = 0 (1.5 pressure cells in where the pore
        fluid is mapped); for the force drive it stays there as the back wall.
        """
        from pastex.engine.engine import ParticleEngine

        case, g = self.case, self.geom
        self.eng = eng = ParticleEngine(log=lammps_log_path(self.out, case.output))
        phi0 = case.paste.fill_fraction
        #: the billet (or barrel fill) spans [x_back, x_entry] and the die land;
        #: where the coupler maps the paste the ram starts 1.5 pressure cells
        #: in, so that the cells behind it stand for the ram's side
        self.x_back = case.back_wall_x
        (xlo, xhi), (ylo, yhi), (zlo, zhi) = g.box(self.x_back - 1.0)
        self.xlo = xlo
        eng.commands([
            # x and y shrink-wrapped with the die's box as their minimum:
            # extrudate that drifts sideways past the exit or runs ahead of the
            # box between two snapshots (nothing confines it there) is removed
            # at the next snapshot instead of being lost by LAMMPS
            "boundary m m p",
            f"region pastex_box block {xlo:.17g} {xhi:.17g} {ylo:.17g} {yhi:.17g} {zlo:.17g} {zhi:.17g} units box",
            "create_box 4 pastex_box",
            # and thermo lines over compaction and production (the
            # production's step count as the run's duration gives it)
            *self._neighbor_commands(),
        ])
        walls = g.wall_sites(back_wall=False, x_back=self.x_back)
        self._create(walls, np.full(len(walls), _WALL), np.full(len(walls), g.wall_diameter))
        ram = g.ram_sites(self.x_back)
        self._create(ram, np.full(len(ram), _RAM), np.full(len(ram), g.wall_diameter))
        first_plug = self.next_id
        # the plug closes the die exit: the die land is filled too, so
        # extrusion starts at once instead of after a long filling transient
        plug = g._layer(-0.5 * g.die_width, 0.5 * g.die_width, 0, g.x_exit + 0.5 * g.wall_diameter, 1)
        self._create(plug, np.full(len(plug), _WALL), np.full(len(plug), g.wall_diameter))
        last_plug = self.next_id - 1
        pos, full, shrink = self._fill(phi0)
        first_paste = self.next_id
        self._create(pos, np.where(np.isclose(full, self.diam[0]), 1, 2), shrink * full)
        self._placed = (first_paste, full, shrink)
        eng.commands([
            "group pastex_paste type 1 2",
            f"group pastex_walls type {_WALL} {_RAM}",
            f"group pastex_ram type {_RAM}",
            f"group pastex_plug id {first_plug}:{last_plug}",
            "velocity all set 0 0 0",
            "set group all omega 0 0 0",
        ])
        solid = float((np.pi / 6 * full**3).sum())
        die_vol = g.die_length * g.die_width * g.depth
        self.billet_volume_fraction = solid / ((g.x_entry - self.x_back) * g.barrel_width
                                               * g.depth + die_vol)
        self._compact()
        self._regions()
        # IDs kept (compress no): LAMMPS renumbers a compressed system rank by
        # rank, so the same run on 1 and on N ranks would name its atoms apart
        eng.commands(["delete_atoms group pastex_plug compress no", "group pastex_plug delete"])
        self.next_id = int(eng.atoms("id")["id"].max()) + 1
        self.particle_volume_initial = self._particle_volume()
        eng.commands(["velocity all set 0 0 0", "set group all omega 0 0 0",
                      "reset_timestep 0"])
        self._production_model()

    def _production_model(self):
        """The production force field, integrator, computes, coupler, watchdog and drive.

        Issued on a fresh start after the compaction, and after
        ``read_restart`` on a resume (LAMMPS keeps atoms, groups and contact
        history in its restart files, not pair styles' settings, fixes or
        computes); the commands are the same.
        """
        from pastex.coupling.coupler import PoreCoupler

        case, g, eng = self.case, self.geom, self.eng
        xlo = self.xlo
        eng.set_force_field(case.contact.model(case.die.wall_friction), case.lubrication.as_model(),
                            {1: self.diam[0], 2: self.diam[1], _WALL: g.wall_diameter,
                             _RAM: g.wall_diameter}, wall_types=(_WALL, _RAM))
        eng.commands([
            f"timestep {self.plan.dt:.17g}",
            integrator_command("pastex_nve", "pastex_paste", case.lubrication.as_model()),
            "compute pastex_sa pastex_paste stress/atom NULL pair",
        ])
        self.has_hydro = case.lubrication.model in ("full", "simple", "jeffrey")
        if self.has_hydro:
            from pastex.engine.plugin import HYDRO_STRESS_COMPUTE

            eng.command(f"compute pastex_sh pastex_paste {HYDRO_STRESS_COMPUTE}")
        self.coupler = self._coupler()
        self.watchdog = self._watchdog()
        #: the coupler maps the paste and accounts for its fluid (coupled or tracked)
        self.tracks = isinstance(self.coupler, PoreCoupler)
        if self.tracks:
            self.barrel_cells = self.coupler.map.centers[:, 0] < g.x_entry
        if case.drive.kind == "force":
            eng.commands([
                f"region pastex_ins block {xlo:.17g} {self.x_back + self.case.insertion_length:.17g} "
                "INF INF INF INF units box",
                f"fix pastex_drive pastex_paste addforce {case.drive.force:.17g} 0.0 0.0 region pastex_ins",
            ])
        else:
            eng.commands([
                f"fix pastex_move pastex_ram move linear {case.drive.ram_velocity:.17g} 0 0",
                "compute pastex_ramf pastex_ram reduce sum fx",
            ])
        if eng.nprocs > 1:
            eng.command(self._balance_command())

    def _balance_command(self) -> str:
        """Dynamic load balance on several MPI ranks (``fix balance``).

        The paste fills the barrel and the die land unevenly along x (and the
        ram drive empties the barrel as it goes), so equal sub-domains hold
        unequal work. The cuts between sub-domains are shifted at the start
        of every run and every ``_BALANCE_EVERY`` steps after, when the
        imbalance exceeds 5%; the work of an atom is weighted by its
        neighbour count (the frozen wall spheres have few pairs and are not
        integrated).
        """
        return (f"fix pastex_balance all balance {_BALANCE_EVERY} 1.05 shift xyz 10 1.05 "
                "weight neigh 1.0")

    # -- checkpoints ------------------------------------------------------------
    #: the run's attributes a checkpoint keeps (set by the setup and the loop)
    _SAVED = ("x_back", "xlo", "billet_volume_fraction", "particle_volume_initial",
              "extruded_volume", "next_id", "_ran", "_frames", "refilled")

    def _neighbor_commands(self) -> list[str]:
        """Neighbour settings and thermo lines (not in LAMMPS's restart files)."""
        run = self.case.run
        steps = run.compaction_steps + _SETTLE_STEPS + round(self.duration / self.plan.dt)
        return ["neighbor 0.3 bin", "neigh_modify delay 0 every 1 check yes",
                *thermo_commands(self.case.output, steps)]

    def _restore(self, ckpt) -> dict:
        """Continue from checkpoint ``ckpt`` (:class:`pastex.checkpoint.Checkpoints`).

        LAMMPS reads its restart file (atoms, velocities, radii, masses,
        groups, box, contact history of the granular styles, the ram's
        ``fix move`` origin); the production model is defined again with the
        commands of a fresh start; the Python state is set back.

        Returns
        -------
        dict
            The main loop's state at the checkpoint.
        """
        from pastex.engine.engine import ParticleEngine
        from pastex.engine.plugin import load_commands

        case = self.case
        self.eng = eng = ParticleEngine()
        log = lammps_log_path(self.out, case.output)
        if log is not None:
            eng.command(f"log {_quoted(log)} append")
        lub = case.lubrication.as_model()
        contact = case.contact.model(case.die.wall_friction)
        from pastex.engine.forcefield import CLM_PAIR_STYLE, PLUGIN_KINDS

        if lub.kind in PLUGIN_KINDS or contact.needs_plugin:
            eng.commands(load_commands())   # the restart file names the plugin's pair styles
        eng.command(f"read_restart {_quoted(ckpt.resume_from / 'restart.lammps')}")
        if contact.pair_style((_WALL, _RAM)) == CLM_PAIR_STYLE:
            from pastex.checkpoint import warn

            warn("--resume: contact.critical_load > 0: contact/clm/pastex keeps its tangential "
                 "history out of LAMMPS's restart files, so the resumed run starts the contact "
                 "springs afresh: statistically the same run, not exactly (docs/checkpoint.md)")
        state = ckpt.state()
        for k in self._SAVED:
            # (checkpoints written before the refill counted its sizes lack "refilled")
            if k in state["scene"]:
                setattr(self, k, state["scene"][k])
        self.rng.bit_generator.state = state["rng"]
        eng.commands(self._neighbor_commands())
        self._regions()
        self._production_model()
        self.watchdog.restore(state["watchdog"])
        if self.tracks:
            self.coupler.restore(state["coupler"])
            self.coupler._needs_setup = True
        return state["loop"]

    def _checkpoint(self, ckpt, loop: dict) -> None:
        """Write a checkpoint of the healthy state at the end of an interval."""
        steps = loop["steps"]
        if not self.watchdog.healthy_at(steps):
            return
        state = {"scene": {k: getattr(self, k) for k in self._SAVED},
                 "rng": self.rng.bit_generator.state, "watchdog": self.watchdog.saved(),
                 "loop": loop}
        if self.tracks:
            # the next sub-run sets LAMMPS up in full, as the resumed one must
            self.coupler._needs_setup = True
            state["coupler"] = self.coupler.saved()
        ckpt.write(steps, state,
                   lambda path: self.eng.command(f"write_restart {_quoted(path)}"))

    def _coupler(self):
        """The pore-pressure coupler (or the uncoupled baseline's stand-in)."""
        from pastex.coupling.coupler import (MovingBoundary, NullCoupler, PoreCoupler,
                                             paste_sauter_diameter)
        from pastex.solvers.darcy import FixedPressure, SeepageFace

        case, g = self.case, self.geom
        cpl = case.coupling
        if not cpl.maps_fluid:
            return NullCoupler(self.eng)
        h = cpl.resolved_cell_size(case.die.cell_size)
        width = cpl.resolved_kernel_width(case.die.cell_size, self.diam[1])
        mesh = g.fluid_mesh(h)
        area = g.barrel_width * g.depth
        if case.drive.kind == "ram":
            v = case.drive.ram_velocity
            x0 = self.x_back
            position = lambda: x0 + v * self._time()  # noqa: E731 - the ram face
            moving = MovingBoundary(0, +1, position, drained=cpl.ram_drained, area=area)
        else:
            x_feed = case.feed_face_x()
            moving = MovingBoundary(0, +1, lambda: x_feed, area=area, feed=True)
        return PoreCoupler(
            self.eng, mesh, cpl, viscosity=case.lubrication.viscosity,
            density=self.plan.density, dt=self.plan.dt, depth=g.depth, kernel_width=width,
            sauter=paste_sauter_diameter(self.diam, case.paste.small_share, case.paste.basis),
            boundaries={"outlet": SeepageFace(0.0) if cpl.outlet == "seepage"
                        else FixedPressure(0.0)},
            open_boundaries=("outlet",), open_region=lambda x, y: x > g.x_exit, moving=moving,
            passive=not cpl.enabled)

    def _watchdog(self):
        """The run's health checks (:mod:`pastex.watchdog`), with the die's walls."""
        from pastex.watchdog import Watchdog

        case, g = self.case, self.geom
        share = _number_share(self.case.paste)
        mean_d = share * self.diam[0] + (1.0 - share) * self.diam[1]
        if case.drive.kind == "ram":
            v_die, drive = case.drive.ram_velocity * g.contraction_ratio, "drive.ram_velocity"
        else:
            v_die, drive = 0.5 * characteristic_rate(case) * g.die_width, "drive.force"
        coupled = ("shorten coupling.interval or use coupling.scheme = 'implicit'"
                   if case.coupling.enabled else "")
        fixes = {"non_finite": coupled, "unstable": coupled,
                 "kinetic": f"lower {drive}" + (f"; or {coupled}" if coupled else ""),
                 "overlap": f"lower {drive}", "lost": f"lower {drive}"}
        return Watchdog("die", self.plan.dt, mean_d, v_die,
                        overlap_bound=case.watchdog.max_overlap, fixes=fixes,
                        escaped=self._escaped, engine=self.eng, moving_types=_PASTE_TYPES)

    def _escaped(self, x, previous) -> dict:
        """Paste outside the die's walls, by wall (see :class:`pastex.watchdog.Watchdog`).

        Through the ram (or back wall): behind the plate's centre plane.
        Through a barrel wall: upstream of the die entry and beyond the
        wall spheres' centre plane (nothing else reaches there). Through the
        die land walls or the entry face: inside barrel or die land at the
        last check and now outside the die land's walls, upstream of its last
        diameter (extrudate that leaves through the exit is free, and is
        removed, once past the exit or round the walls' end).
        """
        g = self.geom
        rw = 0.5 * g.wall_diameter
        h0, h = 0.5 * g.barrel_width, 0.5 * g.die_width
        face = self.x_back + (self.case.drive.ram_velocity * self._time()
                              if self.case.drive.kind == "ram" else 0.0)
        px, py = previous[:, 0], np.abs(previous[:, 1])
        x0, y = x[:, 0], np.abs(x[:, 1])
        was_inside = (px < g.x_exit) & (((px <= g.x_entry + rw) & (py <= h0 + rw))
                                        | (py <= h + rw))
        outside_die = (x0 > g.x_entry + rw) & (x0 < g.x_exit - 1.0) & (y > h + rw)
        plate = "ram plate" if self.case.drive.kind == "ram" else "back wall"
        return {plate: (x0 < face - rw) & (y < h0),
                "barrel wall": (x0 < g.x_entry) & (y > h0 + rw),
                "die land wall or entry face": was_inside & outside_die}

    def _time(self) -> float:
        """Production time so far [time]."""
        return (self.eng.lmp.extract_global("ntimestep")) * self.plan.dt

    def _fill(self, phi0: float):
        """Paste placed shrunk by random addition in the barrel and the die land.

        Random addition reaches only ~0.3, so the spheres are placed with
        their diameters scaled by ``shrink`` (in number enough to fill barrel
        and die land at ``phi0`` at full size) and grown afterwards.

        Returns
        -------
        (positions (n, 3) [d], full diameters (n,) [d], shrink [-])
        """
        g = self.geom
        h0, h = 0.5 * g.barrel_width, 0.5 * g.die_width
        boxes = [((self.x_back, -h0), (g.x_entry, h0)), ((g.x_entry, -h), (g.x_exit, h))]
        shrink = 1.0
        for _ in range(3):       # the margins depend on the shrink
            m = 0.5 * shrink * max(self.diam) + 0.02
            ratio = max((x1 - x0) * (y1 - y0) / ((x1 - x0 - 2 * m) * (y1 - y0 - 2 * m))
                        for (x0, y0), (x1, y1) in boxes)
            shrink = min(1.0, (_RANDOM_FILL / (phi0 * ratio)) ** (1.0 / 3.0))
        m = 0.5 * shrink * max(self.diam) + 0.02
        pos, full = [], []
        for (x0, y0), (x1, y1) in boxes:
            nominal = (x1 - x0) * (y1 - y0)
            inner = (x1 - x0 - 2 * m) * (y1 - y0 - 2 * m)
            p, d = random_fill([x0 + m, y0 + m, 0.0], [x1 - m, y1 - m, g.depth],
                               tuple(shrink * d for d in self.diam), _number_share(self.case.paste),
                               self.rng, shrink ** 3 * phi0 * nominal / inner, g.depth,
                               existing=np.concatenate(pos) if pos else None,
                               existing_radius=0.5 * shrink * np.concatenate(full) if full else None)
            pos.append(p)
            full.append(d / shrink)
        return np.concatenate(pos), np.concatenate(full), shrink

    def _compact(self) -> None:
        """Grow the placed paste to full size with damped frictionless contacts.

        The ram plate stands at ``x_back`` and a plug closes the die exit;
        the diameters grow in equal steps over ``run.compaction_steps``, so
        the billet fills barrel and die land uniformly at any fill fraction
        below random close packing (a plate compacting a column of loose
        paste left a frictionless billet below jamming dense at the plate and
        loose at the die, and the die land at the random fill). Frictionless,
        so the billet can reach any fill fraction below random close packing;
        friction (and lubrication) switch on for production.
        """
        case, eng = self.case, self.eng
        kn = case.contact.stiffness
        m = self.plan.density * math.pi * self.diam[0] ** 3 / 6.0
        t_c = math.pi * math.sqrt(0.5 * m / kn)
        dt = t_c / 25.0
        damp = 2.0 * math.sqrt(kn / (0.5 * m)) * 0.5 * m
        eng.commands([
            "pair_style granular",
            f"pair_coeff * * hooke {kn:.17g} {damp:.17g} tangential linear_nohistory "
            "0.0 0.0 damping viscoelastic",
            f"pair_coeff {_WALL} {_WALL} hooke {kn:.17g} 0.0 tangential linear_nohistory 0.0 0.0",
            f"neigh_modify exclude type {_WALL} {_WALL}",
            f"neigh_modify exclude type {_WALL} {_RAM}",
            f"neigh_modify exclude type {_RAM} {_RAM}",
            f"timestep {dt:.17g}",
            "fix pastex_prep_nve pastex_paste nve/sphere",
            f"fix pastex_prep_drag pastex_paste viscous {m / (20.0 * t_c):.17g}",
        ])
        first, full, shrink = self._placed
        stages = 20 if shrink < 1.0 else 1
        for k in range(1, stages + 1):
            self._set_diameters(first, full * (shrink + (1.0 - shrink) * k / stages))
            eng.run(max(1, case.run.compaction_steps // stages))
        eng.command("velocity pastex_paste set 0 0 0")
        eng.run(_SETTLE_STEPS)
        eng.commands(["unfix pastex_prep_drag", "unfix pastex_prep_nve"])

    # -- per-interval operations ----------------------------------------------
    def _paste_arrays(self):
        a = self.eng.atoms("x", "v", "radius", "type", "id")
        paste = (a["type"] == 1) | (a["type"] == 2)
        return {k: v[paste] for k, v in a.items()}, paste

    def _particle_volume(self) -> float:
        """Total volume of the paste particles present [d^3]."""
        a, _ = self._paste_arrays()
        return float((4.0 / 3.0 * np.pi * a["radius"] ** 3).sum())

    def _remove_extrudate(self) -> int:
        """Remove the paste that has left: past ``x_remove``, or level with the
        die land or beyond and sideways out of the mesh's reach (extrudate
        that drifted round the end of the die walls: its kernel touches no
        cell)."""
        a, _ = self._paste_arrays()
        g = self.geom
        x, y = a["x"][:, 0], a["x"][:, 1]
        gone = (x > self.x_remove) | ((x > g.x_entry + 0.5) &
                                      (np.abs(y) > 0.5 * g.die_width + self.reach))
        if not gone.any():
            return 0
        self.extruded_volume += float((4.0 / 3.0 * np.pi * a["radius"][gone] ** 3).sum())
        ids = a["id"][gone]
        self.eng.command("group pastex_gone id " + " ".join(map(str, ids.tolist())))
        # IDs are not compressed: the coupler follows particles by ID
        self.eng.command("delete_atoms group pastex_gone compress no")
        self.eng.command("group pastex_gone delete")
        return int(gone.sum())

    def _refill(self) -> int:
        """Top the insertion box up towards the fill fraction (force drive)."""
        g, L = self.geom, self.case.insertion_length
        every = self.eng.atoms("x", "v", "radius", "type")
        paste = (every["type"] == 1) | (every["type"] == 2)
        x, radius = every["x"], every["radius"]
        h0 = 0.5 * g.barrel_width
        x0 = self.x_back
        in_box, held = self._box_content(x, radius, paste)
        box_vol = L * g.barrel_width * g.depth
        deficit = self.case.paste.fill_fraction * box_vol - held
        if deficit < np.pi / 6 * min(self.diam) ** 3:
            return 0            # not one sphere short (most refills of a steady run)
        # the walls' and back plate's spheres are avoided too: a large sphere
        # centred half a small diameter from a wall overlapped it by a
        # quarter of d, and the spring released that energy at every refill
        # (kinetic energy 10-40 against ~1 between refills on the small die)
        near = x[:, 0] < x0 + L + 2.0
        frac = deficit / box_vol
        cand, dcand = random_fill([x0 + 0.5, -h0 + 0.5, 0.0], [x0 + L, h0 - 0.5, g.depth], self.diam,
                                  self._refill_share(deficit), self.rng, frac, g.depth,
                                  existing=x[near], existing_radius=radius[near], batches=8)
        if len(cand) == 0:
            return 0
        n_small = int((dcand == self.diam[0]).sum())
        self.refilled = [self.refilled[0] + n_small, self.refilled[1] + len(cand) - n_small]
        vbox = every["v"][in_box].mean(axis=0) if in_box.any() else np.zeros(3)
        self._create(cand, np.where(dcand == self.diam[0], 1, 2), dcand)
        first = self.next_id - len(cand)
        self.coupler.inserted(np.arange(first, self.next_id))
        self.eng.command(f"group pastex_new id {first}:{self.next_id - 1}")
        self.eng.command(f"velocity pastex_new set {vbox[0]:.17g} {vbox[1]:.17g} 0 sum no units box")
        self.eng.command("group pastex_paste type 1 2")
        self.eng.command("group pastex_new delete")
        return len(cand)

    def _box_content(self, x, radius, paste=True):
        """Which of the spheres ``paste`` selects have their centre in the
        insertion box, and their volume [d^3]."""
        in_box = paste & (x[:, 0] < self.x_back + self.case.insertion_length)
        return in_box, float((4.0 / 3.0 * np.pi * radius[in_box] ** 3).sum())

    def _refill_between(self) -> int:
        """A refill within an interval (force drive): the box topped up, the
        new paste given its drag; the number inserted."""
        if self.case.drive.kind != "force":
            return 0
        n = self._refill()
        if n:
            self.coupler.refresh()
        return n

    def _refill_share(self, deficit: float) -> float:
        """Number share of small spheres to draw for a refill of ``deficit`` [d^3].

        Into the packed box a large candidate is rejected more often than a
        small one, so drawing at the paste's share would enrich the refill in
        small spheres interval by interval: the draw makes up what the refill
        so far lacks of each size, counting this refill's expected spheres.
        """
        share = _number_share(self.case.paste)
        total = sum(self.refilled) + _sphere_count(deficit, self.diam, share)
        return float(_share_to_draw(share, total, self.refilled)[0])

    # -- measurements ---------------------------------------------------------
    def _snapshot(self, binners, step):
        a, mask = self._paste_arrays()
        self.watchdog.check_finite(step, step * self.plan.dt, a["x"], a["v"], a["id"])
        stress, hydro = self._stress_atom(mask)
        weights = self.locator.weights(a["x"])
        vol = 4.0 / 3.0 * np.pi * a["radius"] ** 3
        pore = (self.coupler.pore_pressure_at(self.locator.centers)
                if self.coupler.enabled else None)
        for b in binners:
            b.add(weights, vol, a["v"], stress, hydro, pore)
        return a

    def _stress_atom(self, mask):
        """Per-atom stresses averaged over the last sub-interval [pressure x volume].

        Returns the pair stress (xx, yy, zz, xy) and the hydrodynamic stress
        (xx, yy, zz; zeros without lubrication) of the paste ``mask``, from
        one read of the average (one gather on several ranks).
        """
        avg = self.eng.fix_atoms("pastex_saavg")[mask]
        hydro = avg[:, 4:7] if self.has_hydro else np.zeros((len(avg), 3))
        return avg[:, :4], hydro

    def _band_mean(self, f, region):
        vals = f[region]
        vals = vals[np.isfinite(vals)]
        return float(vals.mean()) if vals.size else math.nan

    def pressure_drops(self, fields, x_start) -> dict:
        """Pressure drops (barrel, entry, die, total) from cell fields."""
        w0 = self.geom.barrel_width
        out = {}
        for name, key in (("pressure", "pressure"), ("axial", "axial_stress"),
                          ("particle", "particle_pressure"), ("pore", "pore_pressure")):
            f = fields[key]
            p_start = self._band_mean(f, self.xband(x_start, x_start + 0.25 * w0))
            p_end = self._band_mean(f, self.reg_barrel_end)
            p_die = self._band_mean(f, self.reg_die_start)
            pre = {"pressure": "pressure_drop", "axial": "axial_stress_drop",
                   "particle": "particle_pressure_drop", "pore": "pore_pressure_drop"}[name]
            out[f"{pre}_barrel"] = p_start - p_end
            out[f"{pre}_entry"] = p_end - p_die
            out[f"{pre}_die"] = p_die
            out[f"{pre}_total"] = p_start
        return out

    def pressure_drop_windows(self, x_start) -> dict:
        """x-ranges [d] whose mean stresses :meth:`pressure_drops` differences.

        Cells with centres inside a range and |y| < W/2 are averaged: ``start``
        (the band of ``pressure_drops``), ``barrel_end`` (``reg_barrel_end``) and
        ``die_start`` (``reg_die_start``); the plots mark them on the profiles.
        """
        g, w0, w = self.geom, self.geom.barrel_width, self.geom.die_width
        return {"start": [x_start, x_start + 0.25 * w0],
                "barrel_end": [max(self.x_start0, g.x_entry - 0.75 * w0), g.x_entry - 0.5 * w0],
                "die_start": [g.x_entry + 0.5 * w, min(g.x_exit, g.x_entry + w)]}

    def velocities(self, fields, x_start) -> dict:
        """Barrel and die velocities and volume fractions (volume-weighted) [d/time, -]."""
        g = self.geom
        c = self.locator.centers
        phi = np.nan_to_num(fields["volume_fraction"])
        vx = np.nan_to_num(fields["velocity"][:, 0])
        w = phi * self.locator.areas
        out = {}
        barrel = (c[:, 0] > x_start) & (c[:, 0] < g.x_entry - 0.5 * g.barrel_width)
        for name, reg in (("barrel", barrel), ("die", self.reg_die)):
            ws = w[reg].sum()
            out[f"{name}_velocity"] = float((w * vx)[reg].sum() / ws) if ws > 0 else math.nan
            area = self.locator.areas[reg].sum()
            out[f"{name}_volume_fraction"] = float(ws / area) if area > 0 else math.nan
        return out

    # -- main loop ------------------------------------------------------------
    def execute(self, checkpoints=None) -> dict:
        """Run (or, with ``checkpoints.resume_from``, continue) the extrusion; the summary."""
        from pastex.coupling.coupler import interval_totals
        from pastex.output import Progress, write_csv, write_json

        t0 = time.perf_counter()
        ckpt = checkpoints
        resume = ckpt is not None and ckpt.resume_from is not None
        case, g, plan = self.case, self.geom, self.plan
        if not self.quiet:
            print(f"pastex extrusion: {plan.describe().replace('per unit strain', 'per unit die strain')}",
                  flush=True)
            for w in plan.warnings:
                print(f"pastex extrusion: warning: {w}", flush=True)
        loop = self._restore(ckpt) if resume else None
        if not resume:
            self.setup()
        t_production = time.perf_counter()
        (self.out / "fields").mkdir(exist_ok=True)
        n_int = case.run.intervals
        steps_per_interval = max(case.run.samples_per_interval,
                                 int(round(self.duration / plan.dt / n_int)))
        sub = max(1, steps_per_interval // case.run.samples_per_interval)
        steps_per_interval = sub * case.run.samples_per_interval
        # per-atom stress averaged over each sub-interval (10 samples: the
        # per-atom virial costs a pair-loop surcharge on the steps it is tallied);
        # runs are whole sub-intervals, so each ends on an averaging step
        every = max(1, sub // 10)
        sub = every * max(1, sub // every)
        steps_per_interval = sub * case.run.samples_per_interval
        hydro = " c_pastex_sh[1] c_pastex_sh[2] c_pastex_sh[3]" if self.has_hydro else ""
        self.eng.command(f"fix pastex_saavg pastex_paste ave/atom {every} {sub // every} {sub} "
                         "c_pastex_sa[1] c_pastex_sa[2] c_pastex_sa[3] c_pastex_sa[4]" + hydro)
        chunks = refill_chunks(case, sub, plan.dt)
        if ckpt is not None:
            ckpt.plan(n_int, advise_cost(case))
        dt = plan.dt
        avg_start = int(math.floor(case.run.average_from * n_int))
        frame_every = max(1, n_int // case.run.field_frames) if case.run.field_frames else 0
        if case.output.dump_frames:
            every = max(1, n_int * steps_per_interval // case.output.dump_frames)
            if case.output.dump_stress:
                self.eng.command(dump_stress_compute())
            self.eng.commands(dump_commands(every, self.out / "particles.lammpstrj",
                                            case.output.dump_stress))
            if resume:      # the checkpoint's frames are in the file copied back
                self.eng.command(f"dump_modify pastex_dump append yes delay "
                                 f"{loop['steps'] + 1}")
        mean = _Binner(self.locator.n_cells)
        interval = _Binner(self.locator.n_cells)
        prog = Progress(n_int, "extrusion", quiet=self.quiet)
        rows, frames = [], 0
        steps = 0
        n_coupled = 0
        k0, wall_before = 0, 0.0
        if resume:
            rows, frames, steps, k0 = loop["rows"], loop["frames"], loop["steps"], loop["k"]
            n_coupled = loop["n_coupled"]
            mean.sums, mean.snapshots = loop["mean_sums"], loop["mean_snapshots"]
            wall_before = loop["wall_time_s"]
            t0 -= wall_before
        ram_area = g.barrel_width * g.depth
        for k in range(k0, n_int):
            interval.reset()
            vol_before = self.extruded_volume
            inserted = 0
            for j in range(case.run.samples_per_interval):
                for c, n in enumerate(chunks):
                    with self.watchdog.guard(steps, steps * dt):
                        self.coupler.advance(n)
                    self._ran = True
                    steps += n
                    if c < len(chunks) - 1:
                        inserted += self._refill_between()
                binners = (interval, mean) if k >= avg_start else (interval,)
                a = self._snapshot(binners, steps)
                if j < case.run.samples_per_interval - 1:
                    inserted += self._refill_between()
            t = steps * dt
            # before the removal: paste through a wall must not leave as extrudate
            self.watchdog.check_engine(steps, t)
            removed = self._remove_extrudate()
            last = self._refill() if case.drive.kind == "force" else 0
            inserted += last
            if removed or last:
                self.coupler.refresh()
            f = interval.fields(self.cell_volume)
            x_start = self._x_start(t)
            row = {"time": t, "particles": int(len(a["x"]) - removed + last),
                   "removed": removed, "inserted": inserted,
                   "flow_rate": (self.extruded_volume - vol_before) / (steps_per_interval * dt)}
            if case.drive.kind == "force":
                box, held = self._box_content(a["x"], a["radius"])
                row["drive_force"] = case.drive.force * int(box.sum())
                # what the refills hold the box at (the seed: the fill fraction)
                row["insertion_box_volume_fraction"] = held / (case.insertion_length * ram_area)
            else:
                contact = -float(self.eng.lmp.extract_compute("pastex_ramf", 0, 0))
                pore = self.coupler.ram_pore_force() if self.coupler.enabled else 0.0
                ram_force = contact + pore      # total = contact + integral of p on the face
                row.update(ram_displacement=case.drive.ram_velocity * t, ram_force=ram_force,
                           ram_force_particle=contact, ram_force_pore=pore,
                           ram_pressure=ram_force / ram_area)
            if self.tracks:
                row.update(interval_totals(self.coupler.rows[n_coupled:]))
                n_coupled = len(self.coupler.rows)
                row.update(self._extruded_row(row))
            row.update(self.velocities(f, x_start))
            row.update(self.pressure_drops(f, x_start))
            rows.append(row)
            if frame_every and (k + 1) % frame_every == 0:
                frames += 1
                self._write_frame(frames, t, f)
            prog.update(k + 1, f"t {t:.4g}  particles {row['particles']}")
            if ckpt is not None and ckpt.enabled and k + 1 < n_int and ckpt.due(k + 1):
                self._checkpoint(ckpt, {"k": k + 1, "steps": steps, "rows": rows,
                                        "frames": frames, "mean_sums": mean.sums,
                                        "mean_snapshots": mean.snapshots,
                                        "n_coupled": n_coupled,
                                        "wall_time_s": time.perf_counter() - t0})
        prog.close()
        fields = mean.fields(self.cell_volume)
        self._write_fields(self.out / "fields" / "mean.vtu", fields)
        profile = self._profile(fields)
        write_csv(self.out / "profiles.csv", profile)
        summary = self._summary(fields, rows, avg_start, steps)
        summary.update(self.eng.squeeze_solver("pastex_nve", self.case.lubrication.as_model()))
        summary["wall_time_s"] = time.perf_counter() - t0
        # the same keys whether or not the run wrote checkpoints (a sweep's
        # points and library calls without them have the CLI run's summary)
        summary["checkpoints"] = {"written": 0, "wall_time_s": 0.0, "resumed_from_step": None}
        if checkpoints is not None:
            summary["checkpoints"] = {
                "written": checkpoints.written, "wall_time_s": checkpoints.seconds,
                "resumed_from_step": (checkpoints.step_of(checkpoints.resume_from)
                                      if resume else None)}
        summary["production_wall_time_s"] = time.perf_counter() - t_production
        summary["paste_particle_steps"] = float(sum(r["particles"] for r in rows)
                                                * steps_per_interval)
        write_csv(self.out / "timeseries.csv", rows)
        if self.tracks:
            write_csv(self.out / "coupling.csv", self.coupler.rows)
        if self.coupler.enabled:
            self.coupler.solver.write(self.out / "fields" / "pore_pressure.vtu")
        self._write_collections()
        add_si(case, summary)       # the si block, with [units] only
        write_json(self.out / "summary.json", summary)
        self.eng.close()
        return summary

    def _migration(self, out) -> dict:
        """Pi = k P/(mu V L) of the run: k at the mapped billet phi, P the ram (or
        drive) pressure, V the ram (or barrel) velocity, L the billet's length
        (:meth:`ExtrusionCase.migration_length`)."""
        case, g = self.case, self.geom
        if case.drive.kind == "ram":
            pressure, velocity = out["ram_pressure"], case.drive.ram_velocity
        else:
            pressure = out["drive_force"] / (g.barrel_width * g.depth)
            velocity = out["barrel_velocity"]
        return _migration_inputs(case, pressure, velocity, case.migration_length(),
                                 out["billet_volume_fraction_mapped"])

    def _x_start(self, t):
        if self.case.drive.kind == "force":
            return self.x_back + self.case.insertion_length
        return self.x_back + self.case.drive.ram_velocity * t + 0.5

    def _extruded_row(self, row) -> dict:
        """Cumulative extrudate and what remains of the billet (tracked runs).

        The volumes are the coupler's discrete balance: solid that left the
        mesh through the outlet (its kernel share), liquid through the
        outlet (carried with the solid, plus Darcy flow when coupled) and
        gas carried out with the solid (cavitation) [d^3]; the extruded
        length is solid + liquid over the die's cross-section [d].
        """
        c, g = self.coupler, self.geom
        e = c.extruded["outlet"]
        solid, fluid = e["solid"], e["fluid"]
        ds, df = row.get("pore_solid_out", 0.0), row.get("pore_fluid_out_outlet", 0.0)
        initial = float(c.initial["solid"].sum()) if c.initial is not None else math.nan
        liquid = (c._avail - c._vs - c._last_gas)[c.solver.active]
        return {"extruded_solid": solid, "extruded_fluid": fluid, "extruded_gas": e["gas"],
                "extruded_length": (solid + fluid) / (g.die_width * g.depth),
                "extruded_fraction": solid / initial if initial > 0 else math.nan,
                "extrudate_volume_fraction_interval": ds / (ds + df) if ds + df > 0 else math.nan,
                "billet_volume_fraction_mapped": c.current_volume_fraction(self.barrel_cells),
                "solid_remaining": float(c._vs.sum()), "fluid_remaining": float(liquid.sum()),
                "gas_remaining": float(c._last_gas.sum())}

    def _write_frame(self, number, t, fields):
        """One field frame: measurement fields and (coupled) the pore pressure."""
        name = f"fields_{number:04d}.vtu"
        self._write_fields(self.out / "fields" / name, fields)
        self._frames.setdefault("fields", []).append((t, name))
        if self.coupler.enabled and self.coupler.rows:
            name = f"pore_pressure_{number:04d}.vtu"
            self.coupler.solver.write(self.out / "fields" / name)
            self._frames.setdefault("pore_pressure", []).append((t, name))

    def _write_collections(self):
        """ParaView collections (.pvd) of the frames with their times."""
        from pastex.output import write_pvd

        for kind, frames in self._frames.items():
            write_pvd(self.out / "fields" / f"{kind}.pvd", frames)

    def _write_fields(self, path, fields):
        import meshio

        quads = self.mesh.cells[0].data
        m = meshio.Mesh(self.mesh.points, [("quad", quads)],
                        cell_data={k: [np.asarray(v, float)] for k, v in fields.items()})
        m.write(path)

    def _profile(self, fields) -> list[dict]:
        c = self.locator.centers
        xs = np.unique(np.round(c[self.band, 0], 9))
        rows = []
        for x in xs:
            sel = self.band & (np.abs(c[:, 0] - x) < 1e-6)
            rows.append({"x": float(x),
                         "pressure": self._band_mean(fields["pressure"], sel),
                         "axial_stress": self._band_mean(fields["axial_stress"], sel),
                         "volume_fraction": self._band_mean(fields["volume_fraction"], sel),
                         "velocity_x": self._band_mean(fields["velocity"][:, 0], sel)})
        return rows

    def _summary(self, fields, rows, avg_start, steps) -> dict:
        case, g, plan = self.case, self.geom, self.plan
        win = rows[avg_start:]
        x_start = self._x_start(rows[-1]["time"])
        out = {"scene": "extrusion", "drive": case.drive.kind, "title": case.title,
               "barrel_width": g.barrel_width, "barrel_length": g.barrel_length,
               "die_width": g.die_width, "die_length": g.die_length, "depth": g.depth}
        out.update(self.velocities(fields, x_start))
        out.update(self.pressure_drops(fields, x_start))
        out["pressure_drop_windows"] = self.pressure_drop_windows(x_start)
        if case.drive.kind == "force":
            out["insertion_box"] = [self.x_back, self.x_back + case.insertion_length]
        vb = out["barrel_velocity"]
        speed = fields["speed"]
        out["static_zone_cells"] = int((self.reg_corner & np.isfinite(speed)
                                        & (speed < 0.25 * abs(vb))).sum())
        phi = fields["volume_fraction"]
        occupied = g.inside(self.locator.centers) & (self.locator.centers[:, 0] > x_start)
        out["mean_volume_fraction"] = float(np.nanmean(phi[occupied]))
        out["extrudate_volume_fraction"] = float(np.nanmean(phi[self.reg_extrudate]))
        flow = np.array([r["flow_rate"] for r in win])
        parts = np.array([r["particles"] for r in win], float)
        out["extrudate_flow_rate"] = float(flow.mean())
        # the window means' standard errors from its intervals (blocks of two)
        columns = {**WINDOW_STDERR, **(RAM_WINDOW_STDERR if case.drive.kind == "ram" else {})}
        for key, column in columns.items():
            out[f"{key}_stderr"] = window_stderr([r.get(column, math.nan) for r in win])
        out["steady"], out["steady_detail"] = _steady(parts, flow)
        # a window through which (almost) no paste left measured nothing
        times = np.array([r["time"] for r in rows], float)
        span = float(times[-1] - times[avg_start - 1]) if avg_start > 0 else float(times[-1])
        out["averaged_time"] = [float(times[avg_start - 1]) if avg_start > 0 else 0.0,
                                float(times[-1])]
        left = float(flow.mean()) * span if len(flow) else 0.0
        need = 8.0 * math.pi / 6.0 * float(np.mean(np.asarray(case.paste.diameters) ** 3))
        out["window_extruded_volume"] = left
        nothing = not left >= need
        out["window_too_short"] = bool(len(win) < 8 or nothing)
        if nothing:
            out["steady"] = False
            out["steady_detail"] = (f"window too short: {left:.3g} d^3 of paste out of the die "
                                    f"in its {len(win)} intervals (need {need:.3g} d^3, eight "
                                    "particles): the averages measure nothing")
        elif out["window_too_short"]:
            out["steady_detail"] = (f"window too short: {len(win)} intervals, too few for the "
                                    "steadiness test (need 8); raise run.intervals")
        gdot = 2.0 * out["die_velocity"] / g.die_width
        eta = case.lubrication.viscosity
        out["die_shear_rate"] = gdot
        out["stokes_number"] = plan.density * abs(gdot) / eta
        warnings = list(plan.warnings)
        if out["stokes_number"] > case.time.stokes_max:
            warnings.append(f"measured St = {out['stokes_number']:.3g} above "
                            f"time.stokes_max = {case.time.stokes_max:g} (the rate estimate was "
                            "low): set run.rate_estimate to the measured die_shear_rate "
                            f"{gdot:.4g} to rerun at the bound")
            if not self.quiet:
                print(f"pastex extrusion: warning: {warnings[-1]}", flush=True)
        out["reduced_shear_rate"] = abs(gdot) / math.sqrt(case.contact.stiffness / plan.density)
        from pastex.engine.timestep import hardness, soft_warning

        p_top = out["pressure_drop_total"]
        out.update(hardness(min(case.paste.diameters), case.contact.stiffness,
                            case.lubrication.h_min, plan,
                            p_top if math.isfinite(p_top) else 0.0))
        soft = soft_warning(out)
        if soft:
            warnings.append(soft)
            if not self.quiet:
                print(f"pastex extrusion: warning: {soft}", flush=True)
        if out["window_too_short"]:
            advice = "; run longer (run.duration, or drive.ram_stroke for the ram)"
            warnings.append(out["steady_detail"] + (advice if nothing else ""))
            print(f"pastex extrusion: warning: {warnings[-1]}", file=sys.stderr, flush=True)
        out["warnings"] = warnings
        p_die = out["pressure_drop_die"]
        out["viscous_number"] = eta * abs(gdot) / p_die if p_die and p_die > 0 else math.nan
        out.update(self.coupler.summary())
        if self.tracks:
            # the billet as the coupling maps it (barrel cells), the reference
            # for extrudate_volume_fraction_outlet, and what is left of it
            out["billet_volume_fraction_mapped"] = self.coupler.initial_volume_fraction(
                self.barrel_cells)
            # the die land's initial content: the first extrudate (start-up)
            out["die_volume_fraction_mapped"] = self.coupler.initial_volume_fraction(
                ~self.barrel_cells)
            last = self._extruded_row(rows[-1])
            out["billet_volume_fraction_final"] = last["billet_volume_fraction_mapped"]
            initial = self.coupler.initial
            out["solid_initial"] = float(initial["solid"].sum())
            out["fluid_initial"] = float((initial["available"] - initial["solid"]).sum())
            for k in ("extruded_solid", "extruded_fluid", "extruded_gas", "extruded_length",
                      "extruded_fraction", "solid_remaining", "fluid_remaining", "gas_remaining"):
                out[k] = last[k]
        if case.drive.kind == "ram":
            out["ram_pressure"] = float(np.mean([r["ram_pressure"] for r in win]))
            out["ram_force"] = float(np.mean([r["ram_force"] for r in win]))
            out["ram_force_particle"] = float(np.mean([r["ram_force_particle"] for r in win]))
            out["ram_force_pore"] = float(np.mean([r["ram_force_pore"] for r in win]))
            out["ram_velocity"] = case.drive.ram_velocity
        else:
            out["drive_force"] = float(np.mean([r["drive_force"] for r in win]))
            # (rows of a checkpoint written before the box's fill was kept have none)
            held = [r["insertion_box_volume_fraction"] for r in win
                    if "insertion_box_volume_fraction" in r]
            out["insertion_box_volume_fraction"] = box_fill = (float(np.mean(held)) if held
                                                               else math.nan)
            if math.isfinite(box_fill) and box_fill < 0.8 * case.paste.fill_fraction:
                # the drive is F x the spheres in the box: a box the refills do
                # not keep full drives the paste less than the case says
                out["warnings"].append(
                    f"the insertion box held phi = {box_fill:.3g} on average against "
                    f"paste.fill_fraction = {case.paste.fill_fraction:g}: the drive (F x "
                    "spheres in the box) was short of a full box's; a billet still "
                    "compacting outruns the refill (run longer), and a shorter "
                    "drive.refill_period fills the box closer")
                print(f"pastex extrusion: warning: {out['warnings'][-1]}", file=sys.stderr,
                      flush=True)
        if self.coupler.enabled:
            out.update(self._migration(out))
        # every particle is in the barrel or was removed as extrudate (ram
        # drive; the force drive also inserts)
        out["particle_volume_initial"] = self.particle_volume_initial
        out["particle_volume_remaining"] = self._particle_volume()
        out["particle_volume_removed"] = self.extruded_volume
        out.update({"n_particles": int(rows[-1]["particles"]), "steps": steps,
                    "time_step": plan.dt, "density": plan.density, "duration": rows[-1]["time"],
                    "characteristic_rate_estimate": characteristic_rate(case),
                    "hydrodynamic_split": self.has_hydro,
                    "billet_volume_fraction": self.billet_volume_fraction,
                    "back_wall_x": self.x_back,
                    "lubrication_model": case.lubrication.model,
                    "lubrication_velocity": case.lubrication.velocity,
                    "h_min": case.lubrication.h_min})
        return out


#: below this migration number the liquid stays with the solid: uncoupled
PI_UNCOUPLED = 1.0e-3
#: above it the liquid migrates: coupled
PI_COUPLED = 0.1


def coupling_advice(pi: float, enabled: bool) -> dict:
    """Whether a die case needs the pore fluid coupled, from its migration number.

    Pi < :data:`PI_UNCOUPLED`: uncoupled (the liquid moves with the solid);
    Pi > :data:`PI_COUPLED`: coupled (it migrates; the uncoupled model cannot
    show it); between: coupled when the extrudate's composition matters (the
    migration study's pastes depart from the billet by 0.01 in phi from Pi ~
    0.006-0.02, docs/phase-migration.md), else either. Pi measures drainage
    only: a dense paste that must dilate to flow (phi_0 above its jamming
    point) is held by pore suction at any Pi, which only the coupled model
    has (the regime's notes say when).

    Returns
    -------
    dict
        ``recommended`` ("uncoupled", "coupled" or "either"), ``reason``, and
        ``warning`` (a string when the case's own choice goes against a clear
        recommendation, else None).
    """
    if not math.isfinite(pi):
        return {"recommended": "either", "reason": "no migration number (no velocity or "
                "length to judge by)", "warning": None}
    if pi < PI_UNCOUPLED:
        rec, reason = "uncoupled", (f"Pi ~ {pi:.2g} < {PI_UNCOUPLED:g}: the liquid moves with "
                                    "the solid; the coupling would cost a pressure solve per "
                                    "coupling step for no drainage")
    elif pi > PI_COUPLED:
        rec, reason = "coupled", (f"Pi ~ {pi:.2g} > {PI_COUPLED:g}: the liquid migrates "
                                  "through the paste; only the coupled model shows it")
    else:
        rec, reason = "either", (f"Pi ~ {pi:.2g} between {PI_UNCOUPLED:g} and {PI_COUPLED:g}: "
                                 "couple if the extrudate's composition matters (drainage "
                                 "reaches 0.01 in phi from Pi ~ 0.006-0.02, "
                                 "docs/phase-migration.md)")
    warning = None
    if rec == "coupled" and not enabled:
        warning = (f"migration number Pi ~ {pi:.2g} > {PI_COUPLED:g}: the liquid will migrate, "
                   "which the uncoupled model cannot show; set coupling.enabled = true")
    return {"recommended": rec, "reason": reason, "warning": warning}


def _migration_inputs(case: ExtrusionCase, pressure, velocity, length, phi) -> dict:
    from pastex.coupling.coupler import migration_number, paste_sauter_diameter

    p = case.paste
    return migration_number(case.coupling, volume_fraction=phi,
                            sauter=paste_sauter_diameter(p.diameters, p.small_share, p.basis),
                            pressure=pressure, viscosity=case.lubrication.viscosity,
                            velocity=velocity, length=length)


def _steady(particles: np.ndarray, flow: np.ndarray, blocks: int = 8):
    """Stationarity of particle count and flow rate over the averaging window.

    Steady means no drift between the window's two halves: the particle
    count (the seed's mass-balance check, section 6.3.1) changes by less
    than 2%, and the extrudate flow rate changes by less than 10% or by less
    than twice the standard error of that change. The flow rate counts
    whole particles leaving, a few per interval, so its interval values
    scatter by tens of percent (counting noise alone is ~1/sqrt(particles
    per interval)); a fixed 10% bound on the halves would call a stationary
    but noisy flow unsteady about half the time (docs/extrusion.md).

    Returns
    -------
    steady : bool
    detail : str
        The measured changes, for the summary.
    """
    particles = np.asarray(particles, float)
    flow = np.asarray(flow, float)
    if len(particles) < 8:
        return False, f"window too short ({len(particles)} intervals, need 8)"
    dp, _ = half_drift(particles, blocks)
    dp /= max(1.0, abs(particles.mean()))
    scale = max(abs(flow.mean()), 1e-300)
    df, se = half_drift(flow, blocks)
    df, se = df / scale, se / scale
    steady = abs(dp) < 0.02 and abs(df) < max(0.10, 2.0 * se)
    return bool(steady), (f"particles {abs(dp):.3f}, flow rate {abs(df):.3f} +- {se:.3f} "
                          "(relative change between halves +- standard error)")


#: this scene writes checkpoints and resumes from them (pastex.api)
CHECKPOINTS = True


def _quoted(path) -> str:
    """A path as one LAMMPS command word."""
    text = str(path)
    return f'"{text}"' if any(c.isspace() for c in text) else text


def run(case: ExtrusionCase, out_dir: Path, quiet: bool = False, checkpoints=None) -> dict:
    """Run an extrusion case, writing its outputs into ``out_dir``.

    ``checkpoints`` (:class:`pastex.checkpoint.Checkpoints`): write
    checkpoints as it says, and start from its ``resume_from`` if set.
    """
    r = ExtrusionRun(case, out_dir, quiet=quiet)
    try:
        return r.execute(checkpoints)
    finally:
        if getattr(r, "eng", None) is not None:
            r.eng.close()
