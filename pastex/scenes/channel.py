"""Channel scene: pressure-driven flow between parallel bumpy walls (seed chapter 5, fig. 5.1).

Geometry (all lengths in d). The box is periodic in x (flow, ``channel.length``),
y (``channel.height``) and z (depth). A slab of frozen particles of thickness
``channel.wall_thickness`` centred on y = +-H/2 (one slab across the periodic
y boundary) forms both walls: the paste flows in |y| < W/2, W = H - wall
thickness, between the walls' inner faces (the planes that cut the wall
particles' centres out of the packing, seed: wall centres at +-12.5 d, faces
at +-10 d). A rigid ram of particles, a slab ``ram_thickness`` long spanning
|y| < W/2 - clearance, is pushed in +x by the constant force
``drive.force``; it translates in x only (every ram sphere has the same mass
and gets the same force, ``fix aveforce``, its y and z forces are zeroed,
``fix setforce``, and it is integrated without spin, ``fix nve``). Paste
passes the ram through the clearance between ram and walls (recycling).

Walls, ram and paste are cut from one packing: random addition of shrunk
spheres, grown with damped frictionless contacts to ``channel.packing_fraction``
(dense, so that the frozen slabs have no holes a particle could pass); paste
spheres are then deleted at random down to ``paste.fill_fraction`` of the
free volume. The fill is looser than the flowing paste: the ram compacts it
and a loose zone opens behind the ram, so the flowing volume fraction adopts
its own value (seed section 5.2.1).

Each step: velocity-Verlet on the paste (``fix nve/sphere``) and on the ram
(``fix nve``, no spin) -> pair forces (contacts + lubrication, the engine's
force field; walls frozen) -> ram force averaged and F_app added. Every
snapshot (``run.snapshots_per_sample`` per time-series row): the paste is
binned by centre into slabs d x L_window x depth across y inside the
measurement window (a stretch ahead of the ram, ``channel.profile_window``,
away from the ram and from the loose zone behind it; seed section 5.2.2) and
into slabs along x in the ram's frame; per-atom pair stresses come from
LAMMPS ``compute stress/atom`` averaged over the snapshot interval. Every row:
the forces on the walls and on the ram and the ram velocity averaged over the
row (``fix ave/time``).

Measures (docs/channel.md): u_x(y), phi(y), P(y) = -tr(sigma)/3, the shear
stress sigma_xy(y), their time averages after ``run.average_from``; the
solid volume flow rate Q = sum_i V_i v_x,i / L (exact for a periodic
channel) and the mass flow rate rho Q; the wall shear stress
tau_w = F_wall / (2 L depth); the centreline velocity; the sheared band width
(the distance from a wall face inside which u_x < ``channel.band_fraction`` x
the centreline velocity, mean of both walls).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from pastex.case import param, read_as_field
from pastex.engine.forcefield import integrator_command
from pastex.errors import InputError
from pastex.scenes.common import (ContactSection, LogOutput, LubricationSection, TimeSection,
                                  drift_against_noise, block_mean, finished_advice,
                                  lammps_log_path, thermo_commands)
from pastex.units import UnitsSection, add_si
from pastex.watchdog import WatchdogSection

_PASTE, _WALL, _RAM = (1, 2), 3, 4
#: volume fraction random addition of shrunk spheres reaches reliably
_RANDOM_FILL = 0.22
#: relative viscosity assumed for the a priori wall shear-rate estimate
_ETA_R_GUESS = 1000.0
#: particle-steps per second on one core, measured on the channel (1.1e6 with 2261
#: spheres, h_min 0.05, per-atom stresses every 10 steps; docs/channel.md)
_SPEED_ESTIMATE = 1.1e6
#: blocks of the window statistics, and the relative drift accepted whatever the noise
_BLOCKS, DRIFT_TOLERANCE = 8, 0.10
WINDOW_SAMPLES = 2 * _BLOCKS


@dataclass(frozen=True)
class ChannelGeometry:
    """The channel, its walls and the ram (lengths in d; seed: 200 x 25 x 5, clearance 2)."""

    length: float = param(40.0, "d", "periodic length along the flow x (seed: 200)",
                          lo=0, lo_open=True)
    height: float = param(16.0, "d", "distance H between the wall slabs' centre planes "
                          "y = +-H/2 (seed: 25)", lo=0, lo_open=True)
    depth: float = param(5.0, "d", "periodic depth in z (seed: 5)", lo=0, lo_open=True)
    wall_thickness: float = param(3.0, "d", "thickness of each frozen wall slab, centred on "
                                  "y = +-H/2; the paste flows between the inner faces, "
                                  "W = H - wall_thickness apart (seed: 5)", lo=0, lo_open=True)
    clearance: float = param(2.0, "d", "gap between the ram and each wall face, through "
                             "which the paste passes the ram (seed: 2)", lo=0, lo_open=True)
    ram_thickness: float = param(2.0, "d", "length of the ram slab along x", lo=0, lo_open=True)
    wall_friction: float | None = param(None, "-", "Coulomb friction mu_w between paste and "
                                        "walls or ram (default: contact.friction, the walls "
                                        "being made of the paste's spheres)", lo=0,
                                        optional=True)
    packing_fraction: float = param(0.62, "-", "volume fraction of the packing the walls "
                                    "and the ram are cut from (below jamming, dense enough "
                                    "that no particle passes through a frozen slab)",
                                    lo=0.5, hi=0.64)
    cell_size: float = param(1.0, "d", "width of the measurement slabs across y and "
                             "along x (seed: d)", lo=0.1)
    profile_window: tuple[float, float] = param((0.15, 0.65), "-", "stretch ahead of the "
                                                "ram's front face over which the y-profiles "
                                                "are averaged, as fractions of the free "
                                                "length L - ram_thickness", lo=0, hi=1)
    band_fraction: float = param(0.9, "-", "the sheared band is where u_x < band_fraction "
                                 "x the centreline velocity", lo=0, hi=1, lo_open=True,
                                 hi_open=True)

    @property
    def width(self) -> float:
        """W: distance between the wall faces [d]."""
        return self.height - self.wall_thickness

    @property
    def ram_width(self) -> float:
        """Extent of the ram across y [d]."""
        return self.width - 2.0 * self.clearance

    def validate(self, prefix, largest: float = 1.4):
        if self.wall_thickness < largest:
            raise InputError(f"{prefix}.wall_thickness = {self.wall_thickness:g} must be at "
                             f"least one large diameter ({largest:g} d): a thinner slab of "
                             "frozen spheres has holes")
        if self.width < 6 * largest:
            raise InputError(f"{prefix}.height = {self.height:g} leaves W = {self.width:g} d "
                             f"between the wall faces ({prefix}.wall_thickness = "
                             f"{self.wall_thickness:g}): at least {6 * largest:g} d "
                             "(six large diameters) are needed")
        if self.ram_width < 2 * largest:
            raise InputError(f"{prefix}.clearance = {self.clearance:g} is too big for "
                             f"{prefix}.height = {self.height:g}: the ram would span "
                             f"{self.ram_width:g} d of the W = {self.width:g} d between the "
                             f"walls; it needs at least {2 * largest:g} d (clearance < "
                             f"{0.5 * (self.width - 2 * largest):g})")
        if self.ram_thickness < largest:
            raise InputError(f"{prefix}.ram_thickness = {self.ram_thickness:g} must be at "
                             f"least one large diameter ({largest:g} d)")
        if self.length < self.ram_thickness + 10 * largest:
            raise InputError(f"{prefix}.length = {self.length:g} leaves less than ten large "
                             f"diameters ahead of the ram ({prefix}.ram_thickness = "
                             f"{self.ram_thickness:g})")
        if self.depth < largest:
            raise InputError(f"{prefix}.depth = {self.depth:g} must be at least one large "
                             f"diameter ({largest:g} d)")
        w0, w1 = self.profile_window
        if not w0 < w1:
            raise InputError(f"{prefix}.profile_window = {list(self.profile_window)} must be "
                             "[start, end] with start < end")
        if self.cell_size > 0.25 * self.width:
            raise InputError(f"{prefix}.cell_size = {self.cell_size:g} leaves fewer than four "
                             f"slabs across W = {self.width:g} d")


@dataclass(frozen=True)
class ChannelPaste:
    """The paste: bidisperse spheres (seed ch. 5: d and 1.4 d, 1:1 by volume)."""

    diameters: tuple[float, float] = param((1.0, 1.4), "d", "small and large diameters",
                                           lo=0, lo_open=True)
    basis: str = param("volume", "-", "whether small_share counts volume or number",
                       choices=("volume", "number"))
    small_share: float = param(0.5, "-", "share of small particles (by basis)", lo=0, hi=1)
    fill_fraction: float = param(0.55, "-", "volume fraction of the paste in the free "
                                 "volume (channel minus ram) at the start: below the "
                                 "flowing value, so that the flow sets its own", lo=0.2,
                                 hi=0.62)

    def validate(self, prefix):
        if self.diameters[0] > self.diameters[1]:
            raise InputError(f"{prefix}.diameters must list the small diameter first")


@dataclass(frozen=True)
class ChannelDrive:
    """The force on the ram."""

    force: float = param(500.0, "force", "applied ram force F_app along +x (the pressure "
                         "drop across the channel is F_app / (W depth))", lo=0, lo_open=True)


@dataclass(frozen=True)
class ChannelRun:
    """Run length and sampling."""

    duration: float | None = param(None, "time", "simulated time of the flow (default: "
                                   "run.strain over the estimated wall shear rate)", lo=0,
                                   lo_open=True, optional=True)
    strain: float = param(20.0, "-", "wall shear strain at the estimated rate that sets the "
                          "default duration", lo=0, lo_open=True)
    rate_estimate: float | None = param(None, "1/time", "wall shear rate used to choose the "
                                        "particle mass and the default duration (default: "
                                        "tau_w / (1000 eta_f), tau_w = F_app / (2 L depth))",
                                        lo=0, lo_open=True, optional=True)
    samples: int = param(40, "-", "time-series rows", lo=4)
    snapshots_per_sample: int = param(5, "-", "profile snapshots binned per row", lo=1)
    average_from: float = param(0.5, "-", "profiles and summary average the rows after this "
                                "fraction of the run", lo=0, hi=1, hi_open=True)
    compaction_steps: int = param(20000, "-", "steps of the damped frictionless growth that "
                                  "makes the packing", lo=100)


@dataclass(frozen=True)
class ChannelTime(TimeSection):
    """Time step and particle mass (DESIGN section 2); St at the estimated wall shear rate."""

    stokes_max: float = param(0.1, "-", "upper bound on St = rho gdot d^2/eta_f at the "
                              "estimated wall shear rate; sets the particle density when "
                              "density is not given", lo=0, lo_open=True)


@dataclass(frozen=True)
class ChannelCase:
    """A channel case (``scene = "channel"``): seed chapter 5, docs/channel.md."""

    scene_name: ClassVar[str] = "channel"
    scene: str = param("channel", "-", "scene to run", choices=("channel",))
    seed: int = param(1, "-", "random seed of the packing and of the thinning", lo=0)
    title: str = param("", "-", "free text copied to summary.json")
    channel: ChannelGeometry = field(default_factory=ChannelGeometry)
    paste: ChannelPaste = field(default_factory=ChannelPaste)
    contact: ContactSection = field(default_factory=ContactSection)
    lubrication: LubricationSection = field(default_factory=LubricationSection)
    drive: ChannelDrive = field(default_factory=ChannelDrive)
    run: ChannelRun = field(default_factory=ChannelRun)
    time: ChannelTime = field(default_factory=ChannelTime)
    output: LogOutput = field(default_factory=LogOutput)
    watchdog: WatchdogSection = field(default_factory=WatchdogSection)
    units: UnitsSection = field(default_factory=UnitsSection)
    read_as: dict | None = read_as_field()

    def validate(self):
        self.channel.validate("channel", largest=self.paste.diameters[1])
        if self.paste.fill_fraction >= self.channel.packing_fraction:
            raise InputError(f"paste.fill_fraction = {self.paste.fill_fraction:g} must be "
                             "below channel.packing_fraction = "
                             f"{self.channel.packing_fraction:g} (the paste is thinned from "
                             "that packing)")


# ---------------------------------------------------------------------------
# estimates before the run

def wall_stress_estimate(case: ChannelCase) -> float:
    """tau_w = F_app / (2 L depth): the wall shear stress a steady flow must have [force/d^2]."""
    c = case.channel
    return case.drive.force / (2.0 * c.length * c.depth)


def characteristic_rate(case: ChannelCase) -> float:
    """Wall shear-rate estimate [1/time]: ``run.rate_estimate`` or tau_w / (1000 eta_f)."""
    if case.run.rate_estimate is not None:
        return case.run.rate_estimate
    return wall_stress_estimate(case) / (_ETA_R_GUESS * case.lubrication.viscosity)


def time_step_plan(case: ChannelCase):
    """Time step, density and control numbers (walls as frozen spheres of both sizes)."""
    from pastex.engine.timestep import plan_time_step

    t = case.time
    return plan_time_step(case.paste.diameters, _contact(case), case.lubrication.as_model(),
                          characteristic_rate(case), t.stokes_max, density=t.density, dt=t.dt,
                          contact_resolution=t.contact_resolution,
                          lubrication_safety=t.lubrication_safety,
                          frozen_diameters=tuple(case.paste.diameters))


def _contact(case: ChannelCase):
    return case.contact.model(case.channel.wall_friction)


def run_duration(case: ChannelCase) -> float:
    """Simulated time of the flow [time]."""
    if case.run.duration is not None:
        return case.run.duration
    return case.run.strain / characteristic_rate(case)


def _mean_particle_volume(p: ChannelPaste) -> float:
    from pastex.engine.packing import bidisperse_counts

    n1, n2 = bidisperse_counts(10000, p.diameters, p.small_share, p.basis)
    return math.pi / 6 * (n1 * p.diameters[0] ** 3 + n2 * p.diameters[1] ** 3) / (n1 + n2)


def particle_count_estimate(case: ChannelCase, walls: bool = True) -> int:
    """Paste, wall and ram spheres [-] (``walls=False``: paste and ram only)."""
    c, p = case.channel, case.paste
    v = _mean_particle_volume(p)
    slab = c.packing_fraction * c.length * c.wall_thickness * c.depth if walls else 0.0
    ram = c.packing_fraction * c.ram_thickness * c.ram_width * c.depth
    paste = p.fill_fraction * (c.length * c.width * c.depth - c.ram_thickness * c.ram_width
                               * c.depth)
    return round((slab + ram + paste) / v)


def _steps(case: ChannelCase, plan) -> tuple[int, int, int]:
    """(rows, steps per row, steps per snapshot) of the production."""
    r = case.run
    total = max(1, round(run_duration(case) / plan.dt))
    snap = max(1, total // (r.samples * r.snapshots_per_sample))
    # per-atom stresses averaged over 10 steps of each snapshot interval
    every = max(1, snap // 10)
    snap = every * max(1, snap // every)
    return r.samples, snap * r.snapshots_per_sample, snap


def advise(case: ChannelCase) -> dict:
    """What a run of ``case`` would use and cost, without running it."""
    plan = time_step_plan(case)
    rows, per_row, _ = _steps(case, plan)
    steps = rows * per_row
    n = particle_count_estimate(case)
    c = case.channel
    return finished_advice({
        "scene": "channel", "time_step": plan.dt, "time_step_limited_by": plan.limited_by,
        "dt_contact": plan.dt_contact, "dt_lubrication": plan.dt_lubrication,
        "time_step_with_implicit_squeeze": plan.dt_implicit,
        "density": plan.density, "stokes_number": plan.stokes_number,
        "reduced_shear_rate": plan.reduced_shear_rate,
        "characteristic_rate": characteristic_rate(case),
        "wall_shear_stress_estimate": wall_stress_estimate(case),
        "pressure_drop": case.drive.force / (c.width * c.depth),
        "duration": rows * per_row * plan.dt, "steps": steps,
        "particles_estimate": n, "particle_steps": steps * n,
        **wall_time_estimate(case, plan, steps, n),
    }, plan.warnings)


#: production speed of the channel over the probe's box per moving sphere (paste
#: and ram: the frozen walls' own pairs are excluded, they cost only where the
#: paste touches them), and preparation speed per sphere of the whole packing
#: the walls are cut from (docs/scaling.md "Cost estimates")
CHANNEL_FACTOR = 0.83
CHANNEL_PREPARATION_FACTOR = 0.69


def wall_time_estimate(case: ChannelCase, plan, steps: int, n: int,
                       probe: bool | None = None) -> dict:
    """Wall time of a run of ``case`` on this machine [s] (see :mod:`pastex.cost`).

    ``n`` is every sphere of the packing (the preparation grows them all); the
    production costs the moving ones' steps.
    """
    from pastex.cost import estimate, measured_speed
    from pastex.engine.packing import number_share
    from pastex.rheology import jamming_fraction

    p = case.paste
    # the ram compacts the loose fill towards its jamming point (the example:
    # fill 0.55, the flow at 0.62, phi_J(0) = 0.64), and a denser paste costs
    # more per step (the probe's box at 0.62 runs 0.75x as fast as at 0.55)
    phi = max(p.fill_fraction, float(jamming_fraction(case.contact.friction)))
    speed = measured_speed(case.contact.model(case.channel.wall_friction),
                           case.lubrication.as_model(), p.diameters,
                           number_share(p.diameters, p.small_share, p.basis),
                           phi, plan.density, plan.dt, characteristic_rate(case),
                           static=_SPEED_ESTIMATE, probe=probe)
    moving = particle_count_estimate(case, walls=False)
    return estimate(speed, n * case.run.compaction_steps, moving * steps,
                    CHANNEL_PREPARATION_FACTOR, CHANNEL_FACTOR)


# ---------------------------------------------------------------------------
# measurements (pure functions on arrays: tested and plotted from one place)

def band_width(distance, velocity, centreline: float, fraction: float) -> float:
    """Width of the sheared band next to one wall [d].

    The distance from the wall face at which the profile first reaches
    ``fraction`` of the centreline velocity (linear between slab centres),
    measured from the wall side. ``distance`` ascending from the wall.

    Returns nan when the centreline velocity is not positive or the profile
    never reaches the level.
    """
    distance, velocity = np.asarray(distance, float), np.asarray(velocity, float)
    ok = np.isfinite(velocity)
    distance, velocity = distance[ok], velocity[ok]
    level = fraction * centreline
    if not centreline > 0 or velocity.size < 2:
        return math.nan
    above = np.flatnonzero(velocity >= level)
    if above.size == 0:
        return math.nan
    i = int(above[0])
    if i == 0:
        return float(distance[0])
    d0, d1, v0, v1 = distance[i - 1], distance[i], velocity[i - 1], velocity[i]
    return float(d0 + (level - v0) * (d1 - d0) / (v1 - v0))


def profile_measures(y, distance, phi, ux, fraction: float, cell: float) -> dict:
    """Centreline velocity, band widths of both walls, symmetry and wall-to-centre phi.

    Parameters
    ----------
    y : (n,) array
        Slab centres [d], ascending.
    distance : (n,) array
        Distance of each slab centre from the nearer wall face [d].
    phi, ux : (n,) arrays
        Volume fraction [-] and velocity u_x [d/time] (nan where empty).
    fraction : float
        Band level over the centreline velocity [-].
    cell : float
        Slab width [d].
    """
    centre = np.abs(y) <= 0.5 * cell + 1e-9
    if not centre.any():
        centre = np.abs(y) <= np.min(np.abs(y)) + 1e-9
    u_c = float(np.nanmean(ux[centre]))
    inside = distance > -0.5 * cell
    low, high = inside & (y < 0), inside & (y > 0)
    widths = []
    for side in (low, high):
        order = np.argsort(distance[side])
        widths.append(band_width(distance[side][order], ux[side][order], u_c, fraction))
    # the profile against its mirror image: upper half vs lower half at equal distance
    lo_d, hi_d = distance[low], distance[high]
    lo_u, hi_u = ux[low], ux[high]
    common = np.intersect1d(np.round(lo_d, 6), np.round(hi_d, 6))
    a = np.array([lo_u[np.isclose(lo_d, c)][0] for c in common]) if common.size else np.zeros(0)
    b = np.array([hi_u[np.isclose(hi_d, c)][0] for c in common]) if common.size else np.zeros(0)
    ok = np.isfinite(a) & np.isfinite(b)
    asym = (float(np.max(np.abs(a[ok] - b[ok])) / u_c) if ok.any() and u_c > 0 else math.nan)
    # slabs wholly inside the channel (a slab across a wall face is partly wall)
    near = (distance >= 0.5 * cell - 1e-9) & (distance < 2.0 + 0.5 * cell)
    core = np.abs(y) < max(2.0, 0.5 * cell + 1e-9)
    return {"centreline_velocity": u_c,
            "band_width_lower": widths[0], "band_width_upper": widths[1],
            "band_width": float(np.nanmean(widths)) if np.isfinite(widths).any() else math.nan,
            "velocity_asymmetry": asym,
            "wall_volume_fraction": float(np.nanmean(phi[near])),
            "centre_volume_fraction": float(np.nanmean(phi[core]))}


class _Profiles:
    """Sums of paste data in slabs (across y in the window, along x in the ram's frame)."""

    Y_COLUMNS = ("volume", "momentum", "sxx", "syy", "szz", "sxy", "count")
    X_COLUMNS = ("volume", "momentum", "sxx", "syy", "szz")

    def __init__(self, ny, nx):
        self.y = np.zeros((len(self.Y_COLUMNS), ny))
        self.x = np.zeros((len(self.X_COLUMNS), nx))
        self.snapshots = 0

    def add(self, iy, in_window, ix, vol, vx, s):
        w = in_window
        for k, vals in enumerate((vol, vol * vx, s[:, 0], s[:, 1], s[:, 2], s[:, 3],
                                  np.ones_like(vol))):
            self.y[k] += np.bincount(iy[w], vals[w], minlength=self.y.shape[1])
        for k, vals in enumerate((vol, vol * vx, s[:, 0], s[:, 1], s[:, 2])):
            self.x[k] += np.bincount(ix, vals, minlength=self.x.shape[1])
        self.snapshots += 1

    @staticmethod
    def _fields(sums, snapshots, cell_volume):
        s = sums / max(1, snapshots)
        with np.errstate(invalid="ignore", divide="ignore"):
            occupied = s[0] > 0
            ux = np.where(occupied, s[1] / s[0], np.nan)
            # stress/atom is stress x volume (tension positive): sigma = sum / V
            sig = s[2:5] / cell_volume
        out = {"volume_fraction": s[0] / cell_volume, "velocity_x": ux,
               "pressure": -(sig[0] + sig[1] + sig[2]) / 3.0,
               "axial_stress": -sig[0]}
        if len(s) > 5:
            out["shear_stress"] = s[5] / cell_volume
            out["particles_per_snapshot"] = s[6]
        return out


# ---------------------------------------------------------------------------
# the run

class ChannelSimulation:
    """One channel run (build with the case, then :meth:`execute`).

    Each row of the production: ``run.snapshots_per_sample`` LAMMPS runs of
    one snapshot interval each, the paste binned after each -> the row's
    forces and ram velocity read from ``fix ave/time`` -> watchdog -> row.
    """

    def __init__(self, case: ChannelCase, out_dir: Path, quiet: bool = False):
        self.case, self.out, self.quiet = case, Path(out_dir), quiet
        self.plan = time_step_plan(case)
        self.rng = np.random.default_rng(case.seed)
        c = case.channel
        self.ny = max(4, int(round(c.height / c.cell_size)))
        self.nx = max(4, int(round(c.length / c.cell_size)))
        self.dy, self.dx = c.height / self.ny, c.length / self.nx
        self.free_length = c.length - c.ram_thickness
        w0, w1 = c.profile_window
        self.window = (w0 * self.free_length, w1 * self.free_length)
        # slab volumes: across y the window's length, along x the gap between the walls
        self.cell_volume_y = self.dy * (self.window[1] - self.window[0]) * c.depth
        self.cell_volume_x = self.dx * c.width * c.depth

    # -- setup -------------------------------------------------------------
    def setup(self):
        from pastex.engine.engine import ParticleEngine
        from pastex.engine.packing import number_share

        case, c, p = self.case, self.case.channel, self.case.paste
        self.eng = eng = ParticleEngine(log=lammps_log_path(self.out, case.output))
        half = 0.5 * c.height
        eng.commands(["boundary p p p",
                      f"region pastex_box block 0 {c.length:.17g} {-half:.17g} {half:.17g} "
                      f"0 {c.depth:.17g} units box",
                      "create_box 4 pastex_box", "neighbor 0.3 bin",
                      "neigh_modify delay 0 every 1 check yes"])
        rows, per_row, _ = _steps(case, self.plan)
        eng.commands(thermo_commands(case.output, case.run.compaction_steps + rows * per_row))
        pos, full, shrink = self._fill(number_share(p.diameters, p.small_share, p.basis))
        n = len(pos)
        types = np.where(np.isclose(full, p.diameters[0]), 1, 2)
        eng.lmp.create_atoms(n, list(range(1, n + 1)), types.tolist(), np.ravel(pos).tolist())
        self._set_radii(0.5 * shrink * full)
        eng.commands([f"set group all density {self.plan.density:.17g}",
                      "velocity all set 0 0 0"])
        self._compact(full, shrink)
        self._cut()

    def _fill(self, small_number_share):
        """Random addition of shrunk spheres that, grown, fill the box at the packing fraction."""
        from pastex.scenes.extrusion import random_fill

        c, p = self.case.channel, self.case.paste
        shrink = (_RANDOM_FILL / c.packing_fraction) ** (1.0 / 3.0)
        m = 0.5 * shrink * max(p.diameters) + 0.02
        half = 0.5 * c.height
        lo, hi = np.array([m, -half + m, 0.0]), np.array([c.length - m, half - m, c.depth])
        nominal = c.length * c.height
        inner = (c.length - 2 * m) * (c.height - 2 * m)
        pos, d = random_fill(lo, hi, tuple(shrink * x for x in p.diameters), small_number_share,
                             self.rng, shrink ** 3 * c.packing_fraction * nominal / inner,
                             c.depth, batches=400)
        full = np.where(np.isclose(d, shrink * p.diameters[0]), p.diameters[0], p.diameters[1])
        return pos, full, shrink

    def _set_radii(self, radii_by_id):
        self.eng.set_atoms("radius", np.arange(1, len(radii_by_id) + 1), radii_by_id)

    def _compact(self, full, shrink):
        """Grow the spheres to full size with damped frictionless contacts (no lubrication)."""
        case, eng = self.case, self.eng
        kn = case.contact.stiffness
        m = self.plan.density * math.pi * min(case.paste.diameters) ** 3 / 6.0
        t_c = math.pi * math.sqrt(0.5 * m / kn)
        damp = 2.0 * math.sqrt(kn / (0.5 * m)) * 0.5 * m
        eng.commands([
            "pair_style granular",
            f"pair_coeff * * hooke {kn:.17g} {damp:.17g} tangential linear_nohistory 0.0 0.0 "
            "damping viscoelastic",
            f"timestep {t_c / 25.0:.17g}",
            "fix pastex_prep_nve all nve/sphere",
            f"fix pastex_prep_drag all viscous {m / (20.0 * t_c):.17g}",
        ])
        stages = 20
        steps = case.run.compaction_steps
        for k in range(1, stages + 1):
            self._set_radii(0.5 * full * (shrink + (1.0 - shrink) * k / stages))
            # mass follows the radius
            eng.command(f"set group all density {self.plan.density:.17g}")
            eng.run(max(1, (steps * 3 // 4) // stages))
        eng.run(max(1, steps // 4))
        eng.commands(["unfix pastex_prep_drag", "unfix pastex_prep_nve",
                      "velocity all set 0 0 0", "set group all omega 0 0 0"])

    def _cut(self):
        """Walls and ram from the packing, the paste thinned to the fill fraction."""
        case, c, eng = self.case, self.case.channel, self.eng
        a = eng.atoms("x", "radius", "id")
        x, y = a["x"][:, 0], a["x"][:, 1]
        vol = 4.0 / 3.0 * math.pi * a["radius"] ** 3
        wall = np.abs(y) > 0.5 * c.width
        ram = (~wall) & (x >= 0) & (x < c.ram_thickness) & (np.abs(y) < 0.5 * c.ram_width)
        # the paste: delete at random (by volume, in random order) down to the fill fraction
        paste = np.flatnonzero(~wall & ~ram)
        free = (c.length * c.width - c.ram_thickness * c.ram_width) * c.depth
        target = case.paste.fill_fraction * free
        order = self.rng.permutation(paste)
        keep_volume = np.cumsum(vol[order])
        n_keep = int(np.searchsorted(keep_volume, target))
        gone = order[n_keep:]
        for ids, t in ((a["id"][wall], _WALL), (a["id"][ram], _RAM)):
            self._group("pastex_tmp", ids)
            eng.commands([f"set group pastex_tmp type {t}", "group pastex_tmp delete"])
        if len(gone):
            self._group("pastex_gone", a["id"][gone])
            eng.commands(["delete_atoms group pastex_gone compress no",
                          "group pastex_gone delete"])
        self.fill_fraction = float(keep_volume[n_keep - 1] / free) if n_keep else 0.0
        wall_volume = c.length * c.wall_thickness * c.depth
        self.wall_volume_fraction = float(vol[wall].sum() / wall_volume)
        eng.commands(["group pastex_paste type 1 2", f"group pastex_walls type {_WALL}",
                      f"group pastex_ram type {_RAM}"])
        self.n_ram = int(ram.sum())
        self.n_wall = int(wall.sum())
        self.ram_mass = float(vol[ram].sum() * self.plan.density)
        self.solid_volume = float(vol[order[:n_keep]].sum())

    def _group(self, name, ids):
        ids = np.sort(np.asarray(ids, int))
        # id ranges keep the command short
        starts = np.flatnonzero(np.diff(ids, prepend=-10) != 1)
        ends = np.append(starts[1:], len(ids)) - 1
        spec = " ".join(f"{ids[s]}:{ids[e]}" if e > s else f"{ids[s]}"
                        for s, e in zip(starts, ends))
        self.eng.command(f"group {name} id {spec}")

    def _production(self, per_row, snap):
        """Force field, integrators, the ram's force, the computes."""
        case, eng, p = self.case, self.eng, self.case.paste
        big = max(p.diameters)
        eng.set_force_field(_contact(case), case.lubrication.as_model(),
                            {1: p.diameters[0], 2: p.diameters[1], _WALL: big, _RAM: big},
                            wall_types=(_WALL, _RAM))
        # every ram sphere the same mass: equal forces then move the slab rigidly
        eng.commands([
            f"set group pastex_ram mass {self.ram_mass / self.n_ram:.17g}",
            "velocity all set 0 0 0", "set group all omega 0 0 0", "reset_timestep 0",
            f"timestep {self.plan.dt:.17g}",
            integrator_command("pastex_nve", "pastex_paste", case.lubrication.as_model()),
            "fix pastex_ram_nve pastex_ram nve",
            f"fix pastex_ram_force pastex_ram aveforce {case.drive.force / self.n_ram:.17g} "
            "0.0 0.0",
            "fix pastex_ram_xonly pastex_ram setforce NULL 0.0 0.0",
            "compute pastex_wall_f pastex_walls reduce sum fx",
            "compute pastex_ram_v pastex_ram reduce ave vx",
            "variable pastex_ram_x equal xcm(pastex_ram,x)",
            # the solid volume flux of each paste sphere, V_i v_x,i
            "variable pastex_qx atom 4.0/3.0*PI*radius^3*vx",
            "compute pastex_flow pastex_paste reduce sum v_pastex_qx",
            "compute pastex_sa pastex_paste stress/atom NULL pair",
        ])
        every = max(1, snap // 10)
        eng.commands([
            f"fix pastex_row all ave/time 1 {per_row} {per_row} c_pastex_wall_f "
            "f_pastex_ram_force[1] c_pastex_ram_v c_pastex_flow",
            f"fix pastex_saavg pastex_paste ave/atom {every} {snap // every} {snap} "
            "c_pastex_sa[1] c_pastex_sa[2] c_pastex_sa[3] c_pastex_sa[4]",
        ])

    # -- measurements -------------------------------------------------------
    def ram_front(self) -> float:
        """x of the ram's front face, unwrapped [d]."""
        # xcm() of an equal-style variable: the centre of mass from unwrapped
        # positions, evaluated when read
        return float(self.eng.lmp.extract_variable("pastex_ram_x")) + self.ram_offset

    def _snapshot(self, profiles_all):
        c = self.case.channel
        a = self.eng.atoms("x", "v", "radius", "type", "id")
        paste = np.isin(a["type"], _PASTE)
        sa = self.eng.fix_atoms("pastex_saavg")[paste]
        x, v = a["x"][paste], a["v"][paste]
        vol = 4.0 / 3.0 * math.pi * a["radius"][paste] ** 3
        rel = np.mod(x[:, 0] - self.ram_front(), c.length)
        iy = np.clip(((x[:, 1] + 0.5 * c.height) / self.dy).astype(int), 0, self.ny - 1)
        ix = np.clip((rel / self.dx).astype(int), 0, self.nx - 1)
        window = (rel >= self.window[0]) & (rel < self.window[1])
        for prof in profiles_all:
            prof.add(iy, window, ix, vol, v[:, 0], sa)
        self._count_recycled(a["id"][paste], rel)

    def _count_recycled(self, ids, rel):
        """Count the paste that passed the ram since the last snapshot.

        In the ram's frame a sphere that passes the ram backwards through
        the clearance crosses its front face: its distance ahead of the ram,
        taken modulo L, jumps from the first quarter of the length to the
        last. Counted net (a forward jump counts -1); a snapshot interval
        moves a sphere far less than L/2 relative to the ram.
        """
        order = np.argsort(ids)
        ids, rel = ids[order], rel[order]
        if self._prev_ids is not None and len(self._prev_ids):
            k = np.clip(np.searchsorted(self._prev_ids, ids), 0, len(self._prev_ids) - 1)
            known = self._prev_ids[k] == ids
            before, now = self._prev_rel[k[known]], rel[known]
            quarter = 0.25 * self.case.channel.length
            back = (before < quarter) & (now > self.case.channel.length - quarter)
            ahead = (before > self.case.channel.length - quarter) & (now < quarter)
            self.recycled += int(back.sum()) - int(ahead.sum())
        self._prev_ids, self._prev_rel = ids, rel

    def _row_values(self):
        from lammps import LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR

        return [self.eng.lmp.extract_fix("pastex_row", LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR, i)
                for i in range(4)]

    def _watchdog(self):
        from pastex.watchdog import Watchdog

        case, p = self.case, self.case.paste
        mean_d = 0.5 * (p.diameters[0] + p.diameters[1])
        # the plug's speed at the estimated wall rate across the whole width: the
        # estimate may be far off (docs/channel.md), the bound is 100 x this speed
        speed = characteristic_rate(case) * case.channel.width
        fixes = {"kinetic": "lower drive.force", "overlap": "lower drive.force",
                 "lost": "lower drive.force"}
        half = 0.5 * case.channel.height

        def escaped(x, previous):
            # the wall slab straddles the periodic y boundary: a sphere that went
            # through it reappears at the other face, its y changed by about H
            # (a sphere moves far less than H/2 across the channel between two checks)
            jump = np.abs(x[:, 1] - previous[:, 1])
            return {"wall": np.isfinite(jump) & (jump > half)}

        return Watchdog("channel", self.plan.dt, mean_d, speed,
                        overlap_bound=case.watchdog.max_overlap, fixes=fixes, escaped=escaped,
                        engine=self.eng, moving_types=_PASTE)

    # -- the run ------------------------------------------------------------
    def execute(self) -> dict:
        from pastex.output import Progress, write_csv, write_json

        t0 = time.perf_counter()
        case, c, plan = self.case, self.case.channel, self.plan
        if not self.quiet:
            print(f"pastex channel: {plan.describe()}", flush=True)
        self.setup()
        rows_n, per_row, snap = _steps(case, plan)
        self._production(per_row, snap)
        n_paste0 = self._count_paste()
        # the ram slab spans [0, ram_thickness) at the cut; its centre of mass is
        # not its geometric centre (a random packing), so keep the offset
        self.ram_offset = 0.0
        self.ram_offset = c.ram_thickness - self.ram_front()
        front0 = self.ram_front()
        self.recycled, self._prev_ids, self._prev_rel = 0, None, None
        avg_start = int(math.floor(case.run.average_from * rows_n))
        mean = _Profiles(self.ny, self.nx)
        self.watchdog = watchdog = self._watchdog()
        prog = Progress(rows_n, "channel", quiet=self.quiet)
        rows, done = [], 0
        t_prod = time.perf_counter()
        for k in range(rows_n):
            row_prof = _Profiles(self.ny, self.nx)
            targets = (row_prof, mean) if k >= avg_start else (row_prof,)
            for _ in range(case.run.snapshots_per_sample):
                with watchdog.guard(done, done * plan.dt):
                    self.eng.run(snap)
                done += snap
                self._snapshot(targets)
            watchdog.check_engine(done, done * plan.dt)
            wall_f, ram_f, ram_v, flux = self._row_values()
            fields = _Profiles._fields(row_prof.y, row_prof.snapshots, self.cell_volume_y)
            inside = np.abs(self._y_centres()) < 0.5 * c.width
            rows.append({
                "time": done * plan.dt, "ram_travel": self.ram_front() - front0,
                "ram_velocity": ram_v, "wall_force": wall_f, "ram_contact_force": ram_f,
                "applied_force": case.drive.force,
                "solid_flow_rate": flux / c.length,
                "window_volume_fraction": float(np.mean(fields["volume_fraction"][inside])),
                "paste_particles": self._count_paste(),
                "recycled_particles": self.recycled,
            })
            prog.update(k + 1, f"ram velocity {ram_v:.3g}")
        prog.close()
        summary = self._summary(rows, mean, avg_start, n_paste0, rows_n * per_row)
        summary.update(self.eng.squeeze_solver("pastex_nve", self.case.lubrication.as_model()))
        summary["wall_time_s"] = time.perf_counter() - t0
        summary["production_wall_time_s"] = time.perf_counter() - t_prod
        write_csv(self.out / "timeseries.csv", rows)
        write_csv(self.out / "profiles.csv", self.profile_rows(mean))
        write_csv(self.out / "profiles_x.csv", self.axial_rows(mean))
        add_si(case, summary)
        for w in summary["warnings"]:
            import sys

            print(f"pastex channel: warning: {w}", file=sys.stderr, flush=True)
        write_json(self.out / "summary.json", summary)
        return summary

    def _count_paste(self) -> int:
        t = self.eng.atoms("type")["type"]
        return int(np.isin(t, _PASTE).sum())

    def _y_centres(self):
        return -0.5 * self.case.channel.height + (np.arange(self.ny) + 0.5) * self.dy

    def profile_rows(self, prof) -> list[dict]:
        """profiles.csv: the time-averaged y-profiles in the window."""
        c = self.case.channel
        f = _Profiles._fields(prof.y, prof.snapshots, self.cell_volume_y)
        y = self._y_centres()
        dist = 0.5 * c.width - np.abs(y)
        return [{"y": float(y[i]), "distance_from_wall": float(dist[i]),
                 "velocity_x": f["velocity_x"][i], "volume_fraction": f["volume_fraction"][i],
                 "pressure": f["pressure"][i], "shear_stress": f["shear_stress"][i],
                 "particles_per_snapshot": f["particles_per_snapshot"][i]}
                for i in range(self.ny)]

    def axial_rows(self, prof) -> list[dict]:
        """profiles_x.csv: the time-averaged profiles along x ahead of the ram."""
        f = _Profiles._fields(prof.x, prof.snapshots, self.cell_volume_x)
        xs = (np.arange(self.nx) + 0.5) * self.dx
        return [{"distance_ahead_of_ram": float(xs[i]), "velocity_x": f["velocity_x"][i],
                 "volume_fraction": f["volume_fraction"][i], "pressure": f["pressure"][i],
                 "axial_stress": f["axial_stress"][i]} for i in range(self.nx)]

    def _summary(self, rows, prof, avg_start, n_paste0, steps) -> dict:
        case, c, plan = self.case, self.case.channel, self.plan
        win = rows[avg_start:] or rows[-1:]
        col = {k: np.array([r[k] for r in win], float) for k in win[0]}
        f = _Profiles._fields(prof.y, prof.snapshots, self.cell_volume_y)
        y = self._y_centres()
        dist = 0.5 * c.width - np.abs(y)
        measures = profile_measures(y, dist, f["volume_fraction"], f["velocity_x"],
                                    c.band_fraction, self.dy)
        wall_f, wall_f_err = block_mean(col["wall_force"], _BLOCKS)
        ram_f, ram_f_err = block_mean(col["ram_contact_force"], _BLOCKS)
        v_r, v_r_err = block_mean(col["ram_velocity"], _BLOCKS)
        q, q_err = block_mean(col["solid_flow_rate"], _BLOCKS)
        area = 2.0 * c.length * c.depth
        n = len(win)
        # the paste's momentum rho Q L changes at the rate the net force sets:
        # F_app = F_wall + d(rho Q L)/dt (the ram's own momentum is in its contact force)
        accel = (float(np.polyfit(col["time"], col["solid_flow_rate"], 1)[0]) * plan.density
                 * c.length if n > 2 else math.nan)
        ok_v, d_v, se_v = drift_against_noise(col["ram_velocity"], DRIFT_TOLERANCE, _BLOCKS)
        ok_f, d_f, se_f = drift_against_noise(col["wall_force"], DRIFT_TOLERANCE, _BLOCKS)
        steady = n >= WINDOW_SAMPLES and ok_v and ok_f
        detail = (f"window too short ({n} rows, need {WINDOW_SAMPLES})" if n < WINDOW_SAMPLES
                  else f"ram velocity {d_v:+.3f} +- {se_v:.3f}, wall force {d_f:+.3f} +- "
                       f"{se_f:.3f} (relative change between halves +- standard error)")
        inside = np.abs(y) < 0.5 * c.width
        # the largest shear rate of the mean profile, and the Stokes number it gives
        y_in, u_in = y[inside], f["velocity_x"][inside]
        ok = np.isfinite(u_in)
        rate = (float(np.max(np.abs(np.gradient(u_in[ok], y_in[ok])))) if ok.sum() > 2
                else math.nan)
        d = min(case.paste.diameters)
        st = plan.density * rate * d * d / case.lubrication.viscosity
        warnings = list(plan.warnings)
        if st > case.time.stokes_max * 1.5:
            warnings.append(f"the measured wall shear rate {rate:.3g} gives St = {st:.3g}, above "
                            f"time.stokes_max = {case.time.stokes_max:g} (the mass was chosen "
                            f"for the estimate {characteristic_rate(case):.3g}): set "
                            f"run.rate_estimate = {rate:.3g} for an overdamped run")
        if not steady:
            warnings.append(f"not steady over the averaging window ({detail}): lengthen "
                            "run.duration (or run.strain) or raise run.average_from")
        # the axial stress along the window: its slope balances the wall stress
        xf = _Profiles._fields(prof.x, prof.snapshots, self.cell_volume_x)
        xs = (np.arange(self.nx) + 0.5) * self.dx
        sel = (xs >= self.window[0]) & (xs < self.window[1]) & np.isfinite(xf["axial_stress"])
        slope = float(np.polyfit(xs[sel], xf["axial_stress"][sel], 1)[0]) if sel.sum() > 2 \
            else math.nan
        # sigma_xy(y) is linear across the channel, -tau_w y / (W/2), if the
        # walls carry the pressure drop (seed section 5.3.2's momentum balance)
        sxy = f["shear_stress"][inside]
        fine = np.isfinite(sxy)
        tau_profile = (-0.5 * c.width * float(np.polyfit(y[inside][fine], sxy[fine], 1)[0])
                       if fine.sum() > 2 else math.nan)
        out = {
            "scene": "channel", "title": case.title,
            "length": c.length, "height": c.height, "width": c.width, "depth": c.depth,
            "clearance": c.clearance, "applied_force": case.drive.force,
            "pressure_drop": case.drive.force / (c.width * c.depth),
            "ram_pressure": case.drive.force / (c.ram_width * c.depth),
            "ram_velocity": v_r, "ram_velocity_stderr": v_r_err,
            "ram_travel": rows[-1]["ram_travel"],
            "solid_flow_rate": q, "solid_flow_rate_stderr": q_err,
            "mass_flow_rate": q * plan.density,
            "mean_velocity": q / (float(np.mean(f["volume_fraction"][inside])) * c.width
                                  * c.depth) if q == q else math.nan,
            "wall_force": wall_f, "wall_force_stderr": wall_f_err,
            "ram_contact_force": ram_f, "ram_contact_force_stderr": ram_f_err,
            "wall_shear_stress": wall_f / area,
            "wall_shear_stress_expected": case.drive.force / area,
            "force_balance": wall_f / case.drive.force,
            "paste_momentum_rate": accel,
            "force_balance_with_inertia": (wall_f + accel) / case.drive.force,
            "axial_stress_gradient": slope,
            "wall_shear_stress_from_gradient": -0.5 * c.width * slope,
            "wall_shear_stress_from_profile": tau_profile,
            **measures,
            "band_fraction": c.band_fraction,
            "volume_fraction": float(np.mean(f["volume_fraction"][inside])),
            "fill_fraction": self.fill_fraction,
            "wall_packing_fraction": self.wall_volume_fraction,
            "profile_window": list(self.window),
            "paste_particles_initial": n_paste0,
            "paste_particles_final": rows[-1]["paste_particles"],
            "recycled_particles": self.recycled,
            "wall_particles": self.n_wall, "ram_particles": self.n_ram,
            "averaged_time": [win[0]["time"], win[-1]["time"]], "averaged_samples": n,
            "steady": bool(steady), "steady_detail": detail,
            "time_step": plan.dt, "density": plan.density,
            "stokes_number": plan.stokes_number,
            "wall_shear_rate": rate, "stokes_number_measured": st,
            "characteristic_rate_estimate": characteristic_rate(case),
            "steps": int(steps), "n_particles": int(self.eng.natoms),
            "lubrication_model": case.lubrication.model,
            "h_min": case.lubrication.h_min, "h_max": case.lubrication.h_max,
            "warnings": warnings,
        }
        return out


def run(case: ChannelCase, out_dir: Path, quiet: bool = False) -> dict:
    """Run a channel case, writing its outputs into ``out_dir``."""
    sim = ChannelSimulation(case, out_dir, quiet=quiet)
    try:
        return sim.execute()
    finally:
        if getattr(sim, "eng", None) is not None:
            sim.eng.close()
