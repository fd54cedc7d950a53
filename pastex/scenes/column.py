"""Column scene: DEM consolidation of a jammed particle layer (Terzaghi's test).

A layer of bidisperse spheres, periodic sideways (x, z), rests on an
impermeable base of frozen wall spheres. A permeable piston (a plate of wall
spheres moving rigidly in y) jams it under ``column.preload``; at t = 0 the
piston stress steps up by ``column.load``. With ``[coupling] enabled = true``
the pore fluid cannot leave at once: it carries the load first and drains
through the piston (p = 0 on its face), and the layer settles on the
consolidation time H^2/c_v, c_v = k E_oed/mu. With the coupling off the same
run is the drained test that measures E_oed on the same packing and load
increment (and the skeleton's own relaxation time).

Each step: velocity-Verlet on the paste and on the piston (``fix aveforce``
gives every piston sphere the same force: the plate stays rigid) -> pair
forces -> background drag (``fix viscous``, relaxation time
``column.damping_time``) -> pore drag (the coupler's ``fix external``).
Every ``run.samples`` interval: piston position, settlement (the piston's
travel minus the instant compression of its contacts with the paste, see
:meth:`ColumnSimulation.interface_compression`), mean volume
fraction, the pore pressure at mid-height of the layer.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from pastex.case import param, read_as_field
from pastex.coupling.section import CouplingSection
from pastex.engine.forcefield import integrator_command
from pastex.errors import InputError
from pastex.scenes.common import (ContactSection, LogOutput, LubricationSection, finished_advice,
                                  lammps_log_path, thermo_commands)
from pastex.units import UnitsSection, add_si
from pastex.watchdog import WatchdogSection

_PASTE, _BASE, _PISTON = (1, 2), 3, 4
_RANDOM_FILL = 0.27


@dataclass(frozen=True)
class ColumnGeometry:
    """The layer and its loading."""

    width: float = param(8.0, "d", "periodic width in x", lo=2.0)
    depth: float = param(4.0, "d", "periodic depth in z", lo=1.5)
    height: float = param(16.0, "d", "layer height aimed at under the preload", lo=2.0)
    preload: float = param(2.0, "force/d^2", "piston stress that jams the layer before t = 0",
                           lo=0, lo_open=True)
    load: float = param(2.0, "force/d^2", "step increase of the piston stress at t = 0",
                        lo=0, lo_open=True)
    wall_diameter: float = param(0.5, "d", "diameter of the base and piston spheres",
                                 lo=0.1, hi=1.0)
    oedometric_modulus: float | None = param(None, "force/d^2", "E_oed of this packing and load "
                                             "step from a drained run (coupling off): the "
                                             "summary and plot then compare with Terzaghi's "
                                             "series", lo=0, lo_open=True, optional=True)
    damping_time: float | None = param(None, "time", "relaxation time m/gamma of the "
                                       "background drag on each particle (default: the "
                                       "layer's elastic crossing time)", lo=0, lo_open=True,
                                       optional=True)


@dataclass(frozen=True)
class ColumnPaste:
    """The particles: bidisperse spheres (seed: d and 1.4 d, 1:1 by volume)."""

    diameters: tuple[float, float] = param((1.0, 1.4), "d", "small and large diameters",
                                           lo=0, lo_open=True)
    basis: str = param("volume", "-", "whether small_share counts volume or number",
                       choices=("volume", "number"))
    small_share: float = param(0.5, "-", "share of small particles (by basis)", lo=0, hi=1)
    density: float = param(1.0, "mass/d^3", "particle density rho_p", lo=0, lo_open=True)


@dataclass(frozen=True)
class ColumnLubrication(LubricationSection):
    """Pairwise lubrication (seed eqs. 2.2, 3.8-3.10); off by default in the column (contacts and the pore fluid)."""

    model: str = param("none", "-", "full, simple, lammps_poly or none (default: contacts only; "
                       "the fluid still sets the Darcy viscosity)",
                       choices=("full", "simple", "lammps_poly", "none"))


@dataclass(frozen=True)
class ColumnRun:
    """Run length and sampling."""

    duration: float = param(50.0, "time", "time after the load step", lo=0, lo_open=True)
    samples: int = param(100, "-", "time-series rows after the load step", lo=4)
    jam_steps: int = param(60000, "-", "steps of damped frictionless compaction under the "
                           "preload", lo=100)
    settle_steps: int = param(10000, "-", "steps at the preload with the production model "
                              "before the step", lo=0)
    contact_resolution: float = param(25.0, "-", "steps per contact time", lo=5.0)


@dataclass(frozen=True)
class ColumnCase:
    """A consolidation column (``scene = "column"``)."""

    scene_name: ClassVar[str] = "column"
    scene: str = param("column", "-", "scene to run", choices=("column",))
    seed: int = param(1, "-", "random seed of the initial fill", lo=0)
    title: str = param("", "-", "free text copied to summary.json")
    column: ColumnGeometry = field(default_factory=ColumnGeometry)
    paste: ColumnPaste = field(default_factory=ColumnPaste)
    contact: ContactSection = field(default_factory=ContactSection)
    lubrication: ColumnLubrication = field(default_factory=ColumnLubrication)
    run: ColumnRun = field(default_factory=ColumnRun)
    output: LogOutput = field(default_factory=LogOutput)
    coupling: CouplingSection = field(default_factory=CouplingSection)
    watchdog: WatchdogSection = field(default_factory=WatchdogSection)
    units: UnitsSection = field(default_factory=UnitsSection)
    read_as: dict | None = read_as_field()

    def validate(self):
        c = self.column
        big = self.paste.diameters[1]
        if self.paste.diameters[0] > big:
            raise InputError("paste.diameters must list the small diameter first")
        if c.width < 2 * big or c.depth < big:
            raise InputError(f"column.width = {c.width:g} and column.depth = {c.depth:g} must "
                             f"hold at least two and one large particles ({big:g} d)")
        if self.coupling.enabled:
            h = self.coupling.resolved_cell_size(2.0)
            self.coupling.resolved_kernel_width(2.0, big)
            if h > 0.25 * c.height:
                raise InputError(f"coupling.cell_size = {h:g} d leaves fewer than four "
                                 f"pressure cells over column.height = {c.height:g} d")
            if abs(round(c.width / h) * h - c.width) > 1e-9 * c.width:
                raise InputError(f"coupling.cell_size = {h:g} d must divide column.width = "
                                 f"{c.width:g} d (the pressure mesh is periodic in x)")


#: default pressure cell of the column [d]
COLUMN_CELL = 2.0


def _plane(width, depth, y, dw):
    """Hexagonal layer of spheres of diameter dw in the x-z plane at height y."""
    nx = max(1, int(round(width / dw)))
    ax = width / nx
    nz = max(1, int(math.floor(depth / (ax * math.sqrt(3) / 2))))
    az = depth / nz
    ix, iz = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
    x = (ix + 0.5 * (iz % 2)) * ax
    return np.column_stack([np.mod(x.ravel(), width), np.full(ix.size, y), iz.ravel() * az])


class ColumnSimulation:
    """One consolidation run (build with the case, then :meth:`execute`)."""

    def __init__(self, case: ColumnCase, out_dir: Path, quiet: bool = False):
        self.case, self.out, self.quiet = case, Path(out_dir), quiet
        c = case.column
        from pastex.engine.timestep import plan_time_step

        d = case.paste.diameters
        m_wall = case.paste.density * math.pi / 6 * c.wall_diameter ** 3
        m_small = case.paste.density * math.pi / 6 * d[0] ** 3
        # the lightest contact: a piston sphere on a small particle
        t_c = math.pi * math.sqrt(m_wall * m_small / (m_wall + m_small) / case.contact.stiffness)
        # no Stokes bound: the density is the case's (paste.density)
        plan = plan_time_step(d, case.contact.model(), case.lubrication.as_model(), 1e-6, math.inf,
                              density=case.paste.density, key="paste",
                              contact_resolution=case.run.contact_resolution,
                              frozen_diameters=(c.wall_diameter,))
        self.dt = min(t_c / case.run.contact_resolution, plan.dt)
        self.t_contact = t_c
        self.rng = np.random.default_rng(case.seed)
        self.area = c.width * c.depth

    # -- setup ----------------------------------------------------------------
    def setup(self):
        from pastex.engine.engine import ParticleEngine
        from pastex.engine.packing import number_share
        from pastex.scenes.extrusion import random_fill

        case, c = self.case, self.case.column
        p = case.paste
        self.eng = eng = ParticleEngine(log=lammps_log_path(self.out, case.output))
        fill_h = c.height * 0.6 / _RANDOM_FILL
        top = fill_h + 3.0
        eng.commands(["boundary p f p",
                      f"region pastex_box block 0 {c.width:.17g} -2 {top:.17g} 0 "
                      f"{c.depth:.17g} units box",
                      "create_box 4 pastex_box", "neighbor 0.3 bin",
                      "neigh_modify delay 0 every 1 check yes"])
        rw = 0.5 * c.wall_diameter
        base = _plane(c.width, c.depth, -rw, c.wall_diameter)
        piston = _plane(c.width, c.depth, fill_h + rw + 0.05, c.wall_diameter)
        pos, diam = random_fill([0.75, 0.55, 0.0], [c.width - 0.75, fill_h - 0.55, c.depth],
                                p.diameters, number_share(p.diameters, p.small_share, p.basis),
                                self.rng, _RANDOM_FILL, c.depth)
        types = np.concatenate([np.full(len(base), _BASE), np.full(len(piston), _PISTON),
                                np.where(diam == p.diameters[0], 1, 2)])
        allpos = np.concatenate([base, piston, pos])
        n = len(allpos)
        eng.lmp.create_atoms(n, list(range(1, n + 1)), [int(t) for t in types],
                             np.ravel(allpos).tolist())
        rad = np.concatenate([np.full(len(base) + len(piston), rw), 0.5 * diam])
        eng.set_atoms("radius", np.arange(1, n + 1), rad)
        eng.commands([f"set group all density {p.density:.17g}",
                      "group pastex_paste type 1 2", f"group pastex_base type {_BASE}",
                      f"group pastex_piston type {_PISTON}",
                      "velocity all set 0 0 0",
                      *thermo_commands(case.output, case.run.jam_steps + case.run.settle_steps
                                       + math.ceil(case.run.duration / self.dt))])
        self.n_piston = len(piston)
        self.solid_volume = float((math.pi / 6 * diam ** 3).sum())
        self._jam()
        self._production()

    def _piston_force(self, stress):
        """Per-sphere piston force for a piston stress [force/d^2]."""
        return -stress * self.area / self.n_piston

    def _jam(self):
        """Damped frictionless compaction: piston driven to phi ~ 0.6, then the preload.

        Two thirds of ``run.jam_steps`` move the piston at constant speed until
        the layer is at phi = 0.6 (slow enough to stay near equilibrium, as the
        extrusion billet is made); the last third holds the preload with
        force control, and the frictionless packing jams under it.
        """
        case, eng = self.case, self.eng
        kn = case.contact.stiffness
        m = case.paste.density * math.pi / 6 * case.paste.diameters[0] ** 3
        damp = math.sqrt(kn * 0.5 * m)
        drag = m / (20 * self.t_contact)
        eng.commands([
            "pair_style granular",
            f"pair_coeff * * hooke {kn:.17g} {damp:.17g} tangential linear_nohistory 0.0 0.0 "
            "damping viscoelastic",
            f"neigh_modify exclude type {_BASE} {_BASE}",
            f"neigh_modify exclude type {_PISTON} {_PISTON}",
            f"neigh_modify exclude type {_BASE} {_PISTON}",
            f"timestep {self.dt:.17g}",
            "fix pastex_nve pastex_paste nve/sphere",
            f"fix pastex_jamdrag pastex_paste viscous {drag:.17g}",
        ])
        target = self.solid_volume / (0.6 * self.area)
        steps = max(1, 2 * case.run.jam_steps // 3)
        v = (target - self.piston_face()) / (steps * self.dt)
        eng.command(f"fix pastex_jammove pastex_piston move linear 0 {v:.17g} 0")
        eng.run(steps)
        eng.commands([
            "unfix pastex_jammove", "velocity pastex_piston set 0 0 0",
            "fix pastex_pnve pastex_piston nve/sphere",
            f"fix pastex_load pastex_piston aveforce 0.0 "
            f"{self._piston_force(case.column.preload):.17g} 0.0",
            f"fix pastex_pdrag pastex_piston viscous {drag / 8:.17g}",
        ])
        eng.run(case.run.jam_steps - steps)
        eng.commands(["unfix pastex_jamdrag", "unfix pastex_pdrag"])

    def _production(self):
        case, eng, c = self.case, self.eng, self.case.column
        eng.set_force_field(case.contact.model(), case.lubrication.as_model(),
                            {1: case.paste.diameters[0], 2: case.paste.diameters[1],
                             _BASE: c.wall_diameter, _PISTON: c.wall_diameter},
                            wall_types=(_BASE, _PISTON))
        if case.lubrication.as_model().squeeze == "implicit":
            # the jamming's velocity Verlet hands over to the implicit squeeze
            eng.commands(["unfix pastex_nve", integrator_command(
                "pastex_nve", "pastex_paste", case.lubrication.as_model())])
        tau = c.damping_time or self.crossing_time()
        self.damping_time = tau
        m = case.paste.density * math.pi / 6 * case.paste.diameters[0] ** 3
        eng.commands([f"fix pastex_drag pastex_paste viscous {m / tau:.17g}",
                      f"fix pastex_pdrag pastex_piston viscous {m / tau:.17g}"])
        eng.run(case.run.settle_steps)

    def crossing_time(self) -> float:
        """Time an elastic wave takes to cross the layer, H / sqrt(E/rho) [time].

        E ~ kn/d (the packing's modulus is of that order); used only as the
        default relaxation time of the background drag.
        """
        e = self.case.contact.stiffness / self.case.paste.diameters[0]
        rho = self.case.paste.density * 0.6
        return self.case.column.height / math.sqrt(e / rho)

    def interface_compression(self) -> float:
        """Instant compression [d] of the piston's contacts with the paste under the load step.

        The piston is force-controlled: at the step its contacts with the
        top particles take the whole increment at once (drained or not), a
        rigid travel Delta = load A / K_i with K_i = sum over those contacts
        of kn n_y^2 + kt (1 - n_y^2) (Hookean springs, sticking; n the
        contact normal). That part of the piston's travel needs no drainage
        and is not the layer's consolidation: the settlement is the piston's
        travel minus Delta (~10% of it on the 9 d CI column, one contact
        layer of about eight in series).
        """
        case, c = self.case, self.case.column
        a = self.eng.atoms("x", "radius", "type")
        piston = a["type"] == _PISTON
        paste = np.isin(a["type"], _PASTE) & (a["x"][:, 1] > self.piston_face()
                                              - 2.0 * case.paste.diameters[1])
        d = a["x"][paste][:, None, :] - a["x"][piston][None, :, :]
        for axis, period in ((0, c.width), (2, c.depth)):
            d[..., axis] -= period * np.round(d[..., axis] / period)
        dist = np.linalg.norm(d, axis=2)
        touch = dist < a["radius"][paste][:, None] + a["radius"][piston][None, :]
        ny2 = (d[..., 1][touch] / dist[touch]) ** 2
        model = case.contact.model()
        k_i = float(np.sum(model.stiffness * ny2 + model.tangential_stiffness * (1.0 - ny2)))
        return c.load * self.area / k_i if k_i > 0 else 0.0

    def piston_face(self) -> float:
        """y of the piston's lower face [d]."""
        a = self.eng.atoms("x", "type")
        y = a["x"][a["type"] == _PISTON, 1]
        return float(y.mean()) - 0.5 * self.case.column.wall_diameter

    # -- coupling -----------------------------------------------------------
    def _coupler(self, face):
        from pastex.coupling.coupler import (MovingBoundary, NullCoupler, PoreCoupler,
                                             paste_sauter_diameter)
        from pastex.geometries.die_mesh import rectangle_mesh

        case, c = self.case, self.case.column
        cpl = case.coupling
        if not cpl.enabled:
            return NullCoupler(self.eng)
        h = cpl.resolved_cell_size(COLUMN_CELL)
        nx = int(round(c.width / h))
        ny = int(math.ceil((face + 0.5 * h) / h))
        mesh = rectangle_mesh(c.width, ny * h, nx, ny)
        p = case.paste
        piston = MovingBoundary(1, -1, self.piston_face, drained=True, area=self.area)
        return PoreCoupler(
            self.eng, mesh, cpl, viscosity=case.lubrication.viscosity, density=p.density,
            dt=self.dt, depth=c.depth, kernel_width=cpl.resolved_kernel_width(
                COLUMN_CELL, p.diameters[1]),
            sauter=paste_sauter_diameter(p.diameters, p.small_share, p.basis),
            boundaries={}, periodic_x=True, moving=piston, damping_time=self.damping_time)

    def mid_pressure(self, coupler, face) -> float:
        """Pore pressure at mid-height of the layer [force/d^2] (0 uncoupled).

        Row means of the cell pressures (the rows of cells are the pressure
        unknowns at their centres) interpolated linearly to y = H/2: with
        2 d cells no row centre lies at mid-height (the nearest is 0.45 d
        off on the CI column, a 5% shift of the comparison depth).
        """
        if not coupler.enabled:
            return 0.0
        m, active = coupler.map, coupler.solver.active
        iy = m.cell_iy[active]
        counts = np.bincount(iy)
        rows = np.flatnonzero(counts)
        p_row = (np.bincount(iy, coupler.pressure[active]) / np.maximum(counts, 1))[rows]
        y_row = (np.bincount(iy, m.centers[active, 1]) / np.maximum(counts, 1))[rows]
        return float(np.interp(0.5 * face, y_row, p_row))

    # -- the run ------------------------------------------------------------
    def execute(self) -> dict:
        from pastex.coupling.coupler import interval_totals
        from pastex.output import Progress, write_csv, write_json

        t0 = time.perf_counter()
        case, c = self.case, self.case.column
        self.setup()
        face0 = self.piston_face()
        self.coupler = coupler = self._coupler(face0)
        # the coupler's first step records positions; then the load steps up
        if coupler.enabled:
            coupler.advance(coupler.interval)
        force = f"{self._piston_force(c.preload + c.load):.17g}"
        self.eng.commands(["unfix pastex_load",
                           f"fix pastex_load pastex_piston aveforce 0.0 {force} 0.0"])
        face0 = self.piston_face()
        interface = self.interface_compression()
        n_s = case.run.samples
        steps_total = int(math.ceil(case.run.duration / self.dt))
        per = max(1, steps_total // n_s)
        if coupler.enabled:
            per = max(coupler.interval, per // coupler.interval * coupler.interval)
        prog = Progress(n_s, "column", quiet=self.quiet)
        rows, n_coupled = [], 0
        t_prod = time.perf_counter()
        self.watchdog = watchdog = self._watchdog()
        for k in range(n_s):
            with watchdog.guard(k * per, k * per * self.dt):
                coupler.advance(per)
            watchdog.check_engine((k + 1) * per, (k + 1) * per * self.dt)
            face = self.piston_face()
            row = {"time": (k + 1) * per * self.dt, "piston_face": face,
                   "settlement": face0 - face - interface,
                   "piston_settlement": face0 - face,
                   "volume_fraction": self.solid_volume / (face * self.area),
                   "mid_pore_pressure": self.mid_pressure(coupler, face)}
            if coupler.enabled:
                row.update(interval_totals(coupler.rows[n_coupled:]))
                n_coupled = len(coupler.rows)
            rows.append(row)
            prog.update(k + 1, f"settlement {row['settlement']:.3g}")
        prog.close()
        summary = self._summary(rows, face0)
        summary["interface_compression"] = interface
        summary["wall_time_s"] = time.perf_counter() - t0
        summary["production_wall_time_s"] = time.perf_counter() - t_prod
        write_csv(self.out / "timeseries.csv", rows)
        if coupler.enabled:
            write_csv(self.out / "coupling.csv", coupler.rows)
            (self.out / "fields").mkdir(exist_ok=True)
            coupler.solver.write(self.out / "fields" / "pore_pressure.vtu")
        add_si(self.case, summary)      # the si block, with [units] only
        write_json(self.out / "summary.json", summary)
        self.eng.close()
        return summary

    def _watchdog(self):
        """The run's health checks (:mod:`pastex.watchdog`), with base and piston as walls.

        The speed scale is the particle speed of the elastic wave the load
        step sends down the layer, ``sigma / sqrt(rho E)`` with sigma the
        piston stress, ``rho = 0.6 rho_p`` and ``E ~ kn/d`` (as in
        :meth:`crossing_time`).
        """
        from pastex.engine.packing import bidisperse_counts
        from pastex.watchdog import Watchdog

        case, c, p = self.case, self.case.column, self.case.paste
        n1, n2 = bidisperse_counts(10000, p.diameters, p.small_share, p.basis)
        mean_d = (n1 * p.diameters[0] + n2 * p.diameters[1]) / (n1 + n2)
        modulus = case.contact.stiffness / p.diameters[0]
        speed = (c.preload + c.load) / math.sqrt(0.6 * p.density * modulus)
        coupled = ("shorten coupling.interval or use coupling.scheme = 'implicit'"
                   if case.coupling.enabled else "")
        fixes = {"non_finite": coupled, "kinetic": coupled, "unstable": coupled,
                 "pressure": "", "overlap": "lower column.load and column.preload",
                 "lost": "lower column.load and column.preload"}
        rw = 0.5 * c.wall_diameter

        def escaped(x, previous):
            y = x[:, 1]
            return {"base": y < -rw, "piston": y > self.piston_face() + rw}

        return Watchdog("column", self.dt, mean_d, speed, overlap_bound=case.watchdog.max_overlap,
                        fixes=fixes, escaped=escaped, engine=self.eng, moving_types=_PASTE)

    def _summary(self, rows, face0) -> dict:
        from pastex.coupling.coupler import paste_sauter_diameter, permeability_at

        case, c = self.case, self.case.column
        final = rows[-1]["settlement"]
        phi = rows[-1]["volume_fraction"]
        p = case.paste
        sauter = paste_sauter_diameter(p.diameters, p.small_share, p.basis)
        k = permeability_at(case.coupling, sauter, phi)
        e_oed = c.load * face0 / final if final > 0 else math.nan
        out = {"scene": "column", "title": case.title, "layer_height": face0,
               "load": c.load, "preload": c.preload, "final_settlement": final,
               "final_piston_settlement": rows[-1]["piston_settlement"],
               "volume_fraction": phi, "oedometric_modulus_apparent": e_oed,
               "permeability": k, "viscosity": case.lubrication.viscosity,
               "time_step": self.dt, "contact_time": self.t_contact,
               "damping_time": self.damping_time, "n_particles": int(self.eng.natoms),
               "duration": rows[-1]["time"]}
        out.update(self.coupler.summary())
        if self.coupler.enabled:
            # k of the layer as the flow sees it: series (harmonic mean) over the
            # rows of cells of the mean k of each row, from the mapped phi
            cp = self.coupler
            kc = cp.solver.cell_permeability(np.clip(np.where(cp.solver.active,
                                                              cp.volume_fraction, 0.5),
                                                     1e-3, 0.95))
            rows_y = cp.map.cell_iy[cp.solver.active]
            k_rows = np.bincount(rows_y, kc[cp.solver.active]) / np.maximum(
                np.bincount(rows_y), 1)
            k_rows = k_rows[np.bincount(rows_y) > 0]
            out["permeability_effective"] = float(len(k_rows) / np.sum(1.0 / k_rows))
        if c.oedometric_modulus is not None and self.coupler.enabled:
            out.update(terzaghi_comparison(rows, face0, out["permeability_effective"],
                                           c.oedometric_modulus, case.lubrication.viscosity,
                                           c.load))
        return out


def terzaghi_comparison(rows, height, permeability, modulus, viscosity, load) -> dict:
    """A consolidation run against Terzaghi's series (DESIGN section 5, item 3).

    Settlement is normalised by its measured final value: the run's last
    settlement when it reached T_v >= 2 (U = 0.9993), else load H / E_oed
    (the drained run's, on the same packing and load step);
    T_v = c_v t / H^2 with c_v = k E_oed / mu; the mid-height pore pressure
    against the series at z = H/2.

    Returns
    -------
    dict
        ``c_v``, ``consolidation_time`` H^2/c_v, measured and series T_50 and
        T_90 with their relative errors, the largest settlement error (degree
        of consolidation, after T_v = 0.01) and the largest mid-height
        pressure deviation over the load after T_v = 0.01 (and after 0.1).
    """
    from pastex.solvers.terzaghi import terzaghi_degree, terzaghi_pressure

    t = np.array([r["time"] for r in rows])
    settle = np.array([r["settlement"] for r in rows])
    p_mid = np.array([r["mid_pore_pressure"] for r in rows])
    c_v = permeability * modulus / viscosity
    tv = c_v * t / height ** 2
    reached = tv[-1] >= 2.0
    final = settle[-1] if reached else load * height / modulus
    u = settle / final
    u_exact = np.array([terzaghi_degree(x) for x in tv])
    p_exact = np.array([float(terzaghi_pressure(0.5, x, load)) for x in tv])

    def crossing(level, curve):
        i = int(np.argmax(curve >= level))
        if curve[i] < level or i == 0:
            return math.nan
        return float(np.interp(level, curve[i - 1:i + 1], tv[i - 1:i + 1]))

    grid = np.linspace(1e-4, 3.0, 30000)
    exact = np.array([terzaghi_degree(x) for x in grid])
    t50_s, t90_s = (float(np.interp(v, exact, grid)) for v in (0.5, 0.9))
    t50, t90 = crossing(0.5, u), crossing(0.9, u)

    def largest_after(tv_min, deviation):
        """Largest deviation after T_v = tv_min; NaN if the run ends before."""
        late = tv > tv_min
        return float(deviation[late].max()) if np.any(late) else math.nan

    return {"c_v": c_v, "consolidation_time": height ** 2 / c_v,
            "T50": t50, "T50_series": t50_s, "T50_error": t50 / t50_s - 1.0,
            "T90": t90, "T90_series": t90_s, "T90_error": t90 / t90_s - 1.0,
            "settlement_error_max": largest_after(0.01, np.abs(u - u_exact)),
            "pore_pressure_deviation_max": largest_after(0.01, np.abs(p_mid - p_exact) / load),
            "pore_pressure_deviation_after_0.1": largest_after(0.1,
                                                               np.abs(p_mid - p_exact) / load),
            "time_factor_end": float(tv[-1]),
            "settlement_final": float(final),
            "settlement_normalisation": "measured final" if reached else "drained E_oed"}


def run(case: ColumnCase, out_dir: Path, quiet: bool = False) -> dict:
    """Run a column case, writing its outputs into ``out_dir``."""
    r = ColumnSimulation(case, out_dir, quiet=quiet)
    try:
        return r.execute()
    finally:
        if getattr(r, "eng", None) is not None:
            r.eng.close()


def advise(case: ColumnCase) -> dict:
    """Time step, consolidation-time and particle-count estimates of a column case."""
    sim = ColumnSimulation(case, Path("."), quiet=True)
    return finished_advice({"scene": "column", "time_step": sim.dt, "contact_time": sim.t_contact,
                            "steps": math.ceil(case.run.duration / sim.dt),
                            "particles_estimate": particle_count_estimate(case),
                            "crossing_time": sim.crossing_time()}, [])


def particle_count_estimate(case: ColumnCase) -> int:
    """Paste particles (the layer at phi ~ 0.6) plus the base and piston spheres [-]."""
    from pastex.engine.packing import bidisperse_counts

    c, p = case.column, case.paste
    n1, n2 = bidisperse_counts(1000, p.diameters, p.small_share, p.basis)
    mean_volume = math.pi / 6 * (n1 * p.diameters[0] ** 3 + n2 * p.diameters[1] ** 3) / (n1 + n2)
    paste = 0.6 * c.width * c.height * c.depth / mean_volume
    walls = 2 * c.width * c.depth / (0.5 * math.sqrt(3.0) * c.wall_diameter ** 2)
    return round(paste + walls)
