"""Two-way coupling of the LAMMPS particles with the Darcy pore pressure.

The scene hands a :class:`PoreCoupler` its engine and its fluid mesh and
advances time through :meth:`PoreCoupler.advance`; the coupler owns the
particle-mesh mapping, the pressure solve (:class:`~pastex.solvers.darcy.DarcySolver`)
and the force exchange (a LAMMPS ``fix external pf/array``, added to the
particles every DEM step). With the coupling off the scene uses
:class:`NullCoupler`, whose ``advance`` only runs LAMMPS: the uncoupled
baseline; a ``passive`` PoreCoupler runs that baseline unchanged and only
measures what its implicit fluid does (the composition of the extrudate, the
fluid the baseline creates or destroys).

One coupling step, every ``interval`` = N DEM steps (interval T = N dt), in order:

1. **read** particle ids, positions and radii (copies from LAMMPS);
2. **domain**: the ram (or piston) position -> active cells and the volume
   ``V_a`` each active cell has in front of it;
3. **map**: kernel weights ``W1`` of the current positions and ``W0`` of the
   positions one interval ago (same particles, same active cells):
   solid volume ``V_s = W V_i``, volume fraction ``phi = V_s1 / V_a``, mean
   solid velocity ``u_s = W1 (V_i dx_i / T) / V_s1`` from the displacements;
4. **source** per cell, the discrete fluid balance of the interval::

       s V T = (V_s1 - V_s0) - (V_a1 - V_a0) - T * sum_faces (1 - phi) u_s . n A

   (the last term the fluid carried with the solid, also in through a feed
   face with the paste that crosses it); the Darcy outflow equals it, so
   in - out - change of pore volume closes as an identity;
5. **solve** ``S dp/dt - div(k/mu grad p) = s`` for p* (k from phi); the
   ``implicit`` scheme then corrects the applied pressure,
   ``p = p_old + dp`` with ``div((k/mu + M) grad dp) = residual of p_old``,
   M the skeleton's mobility over an interval (docs/coupling.md); ``lagged``
   applies p* as it is; suction is capped at the cavitation pressure;
6. **force** ``F_i = -V_i sum_c w_ic grad p_c / phi_c`` (the same weights:
   the total drag equals the pressure force on the boundary) into the
   ``fix external`` array, held for the next N steps;
7. **diagnostics**: one row (flows through each boundary, solid and pore
   volume, total drag, max |div u_s|, solver iterations and time, balance
   error) in :attr:`PoreCoupler.rows`.

Between coupling steps the scene may insert or remove particles; it then
calls :meth:`PoreCoupler.refresh` so that every particle carries its force.

A feed (the force drive's insertion box) is a fixed, drained face with an
inactive, *open* zone behind it: paste inserted there has not entered the
pressure domain, and enters with its liquid as it crosses the face. Paste
inserted inside the domain would meet pores already full of liquid
(docs/coupling.md, "Force drive: the feed face").
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from pastex.coupling.mapping import KernelMap, hat_cdf
from pastex.coupling.mobility import GradientMobility
from pastex.errors import InputError, PressureDiverged, RunFailed
from pastex.solvers.darcy import DarcySolver, FixedPressure, NoFlux
from pastex.solvers.permeability import ConstantPermeability, KozenyCarman

__all__ = ["PoreCoupler", "NullCoupler", "MovingBoundary", "sauter_diameter",
           "paste_sauter_diameter", "lagged_interval_limit", "interval_totals",
           "migration_number", "permeability_at"]

FIX_ID = "pastex_pore"
#: volume fractions are clamped into this range before k(phi) (empty cells)
_PHI_RANGE = (1.0e-3, 0.95)


def _ratio(a, b, where):
    """a / b where ``where`` holds, else 0 (broadcast to a's shape)."""
    return np.divide(a, b, out=np.zeros(np.broadcast(a, b).shape), where=where)


def sauter_diameter(diameters, counts) -> float:
    """Sauter mean diameter d_s = sum n d^3 / sum n d^2 [length]."""
    d = np.asarray(diameters, float)
    n = np.asarray(counts, float)
    return float((n * d ** 3).sum() / (n * d ** 2).sum())


def paste_sauter_diameter(diameters, small_share, basis) -> float:
    """Sauter diameter [length] of a bidisperse paste section (share by number or volume)."""
    from pastex.engine.packing import bidisperse_counts

    return sauter_diameter(diameters, bidisperse_counts(10000, diameters, small_share, basis))


def interval_totals(rows: list[dict]) -> dict:
    """Coupling diagnostics of the coupling steps within one time-series interval.

    Volumes through boundaries (fluid and solid) and balance errors are summed over the steps,
    maxima taken, states (solid volume, drag, cumulative error) from the last.
    """
    if not rows:
        return {}
    out = {}
    for key in rows[-1]:
        if key in ("time", "step"):
            continue
        vals = [r[key] for r in rows]
        if key.startswith(("fluid_out", "fluid_injected", "cavitated", "balance_error",
                           "solver_", "solid_out", "solid_in")) and key != "balance_error_relative":
            out[f"pore_{key}"] = float(np.sum(vals))
        elif key.startswith("max_") or key == "balance_error_relative":
            out[f"pore_{key}"] = float(np.max(np.abs(vals)))
        elif key == "pore_pressure_min":
            out[key] = float(np.min(vals))
        elif key == "pore_pressure_max":
            out[key] = float(np.max(vals))
        else:
            out[f"pore_{key}" if not key.startswith("pore") else key] = float(vals[-1])
    return out


class ScaledPermeability:
    """A permeability model times a constant (``permeability_scale``)."""

    def __init__(self, model, scale):
        self.model, self.scale = model, float(scale)

    @property
    def default_range(self):
        lo, hi = self.model.default_range
        return (lo * self.scale, hi * self.scale)

    def __call__(self, volume_fraction):
        return self.scale * self.model(volume_fraction)

    def __repr__(self):
        return f"{self.scale:g} x {self.model!r}"


def permeability_model(settings, sauter: float):
    """k(phi) [d^2] of a :class:`~pastex.coupling.section.CouplingSection`."""
    if settings.permeability == "constant":
        base = ConstantPermeability(settings.permeability_value)
    else:
        base = KozenyCarman(sauter)
    return ScaledPermeability(base, settings.permeability_scale)


def permeability_at(settings, sauter: float, volume_fraction: float) -> float:
    """k [d^2] of the case's permeability model at one volume fraction."""
    return float(permeability_model(settings, sauter)(np.array([volume_fraction]))[0])


def migration_number(settings, *, volume_fraction, sauter, pressure, viscosity, velocity,
                     length) -> dict:
    """Pi = k P / (mu V L): the drainage velocity over the paste velocity (DESIGN section 4).

    Pi << 1: undrained, the paste keeps its composition; Pi >~ 1: the liquid
    migrates. Returns Pi and its ingredients: k [d^2] from the case's
    permeability model at ``volume_fraction``, P [force/d^2], mu
    [force time/d^2], V [d/time], L [d].
    """
    k = permeability_at(settings, sauter, volume_fraction)
    pi = k * pressure / (viscosity * velocity * length) if velocity and length else math.nan
    return {"migration_number": pi, "migration_permeability": k,
            "migration_pressure": pressure, "migration_viscosity": viscosity,
            "migration_velocity": velocity, "migration_length": length}


def lagged_interval_limit(settings, *, density, volume_fraction, viscosity, dt,
                          sauter) -> float:
    """Largest coupling interval N at which ``lagged`` stays stable [DEM steps].

    The particles' drainage relaxation time over the step, N dt < 2 rho_p
    phi k / mu (docs/coupling.md; the stability map follows it), with k from
    the case's permeability model at ``volume_fraction``.
    """
    k = permeability_at(settings, sauter, volume_fraction)
    return 2.0 * density * volume_fraction * k / (viscosity * dt)


class MovingBoundary:
    """A ram or piston moving through the fixed mesh along one axis.

    Parameters
    ----------
    axis : int
        0 (x: the die's ram) or 1 (y: the column's piston).
    side : +1 or -1
        The paste lies on the side ``side * (coordinate - position) > 0``.
    position : callable
        ``position() -> float``: current face position [d].
    drained : bool
        p = 0 on the face (else impermeable).
    area : float
        Face area [d^2] (for the pore force on it).
    feed : bool
        A feed face, fixed on a mesh node line and drained (p = 0): the
        cells behind it are a feed zone, open to the kernel (paste there is
        outside the domain and enters as it crosses the face, bringing its
        liquid at the composition of the paste at the face); liquid also
        crosses it by Darcy flow, to or from the feed's drained pores.
    """

    def __init__(self, axis, side, position, drained=False, area=1.0, feed=False):
        self.axis, self.side = int(axis), int(side)
        self.feed = bool(feed)
        self.position, self.drained, self.area = position, bool(drained) or self.feed, float(area)

    def condition(self):
        return FixedPressure(0.0) if self.drained else NoFlux()


class NullCoupler:
    """The uncoupled baseline: :meth:`advance` runs LAMMPS, nothing else."""

    enabled = False

    def __init__(self, engine):
        self.engine = engine
        self.rows: list[dict] = []

    def advance(self, steps: int) -> None:
        """Run ``steps`` DEM steps."""
        self.engine.run(steps)

    def refresh(self) -> None:
        """Nothing to update."""

    def inserted(self, ids) -> None:
        """Nothing to record."""

    def pore_pressure_at(self, points):
        return np.zeros(len(points))

    def summary(self) -> dict:
        return {"coupling": False}


class PoreCoupler:
    """Darcy pore pressure exchanging volume fraction and drag with LAMMPS.

    Parameters
    ----------
    engine : pastex.engine.engine.ParticleEngine
        The particles (LAMMPS), with ``group`` defined.
    mesh : meshio.Mesh
        Tensor quad mesh of the fluid domain with named boundary sets.
    settings : pastex.coupling.section.CouplingSection
    viscosity : float
        Fluid viscosity mu = eta_f [force time/d^2].
    density : float
        Particle density rho_p [mass/d^3] (the implicit scheme's mobility).
    dt : float
        DEM time step [time].
    depth : float
        Periodic depth in z of the planar domain [d].
    kernel_width : float
        Support of the mapping kernel [d].
    sauter : float
        Sauter diameter of the paste [d] (Kozeny-Carman).
    boundaries : dict
        Boundary name -> Darcy condition (the rest of the boundary is
        impermeable).
    open_boundaries : tuple of str
        Boundaries through which paste leaves (fluid carried out with it).
    open_region : callable, optional
        Where outside the mesh the open boundary lies (see KernelMap).
    periodic_x : bool
        The particles are periodic along x across the mesh.
    moving : MovingBoundary, optional
        Ram or piston.
    group : str
        LAMMPS group of the particles that feel the pore pressure.
    types : tuple of int
        Their atom types.
    damping_time : float, optional
        Velocity relaxation time of a background drag on the particles
        [time] (the implicit scheme's response).
    passive : bool
        Track the fluid of the uncoupled model: map the particles and account
        for the fluid that moves with them, but solve no pressure and apply
        no drag. The balance error of each step is then the fluid the
        uncoupled model creates (or destroys) as the paste dilates (or
        compacts); the particles run exactly as in the baseline.
    """

    enabled = True

    def __init__(self, engine, mesh, settings, *, viscosity, density, dt, depth,
                 kernel_width, sauter, boundaries, open_boundaries=(), open_region=None,
                 periodic_x=False, moving=None, group="pastex_paste", types=(1, 2),
                 damping_time=None, passive=False):
        self.engine = engine
        self.passive = bool(passive)
        #: pore pressure and drag on (False for a passive tracker)
        self.enabled = not self.passive
        self.settings = settings
        self.interval = int(settings.interval)
        if self.interval < 1:
            raise InputError(f"coupling.interval = {settings.interval} must be >= 1")
        self.mu = float(viscosity)
        self.density = float(density)
        self.dt = float(dt)
        self.depth = float(depth)
        self.types = tuple(types)
        self.moving = moving
        self.open_boundaries = tuple(open_boundaries)
        self.feed = moving is not None and moving.feed
        #: velocity relaxation time of a background drag on the particles [time]
        self.damping_time = damping_time
        self._open_region = open_region
        self.map = KernelMap(mesh, kernel_width, depth=depth, open_region=open_region,
                             periodic_x=periodic_x)
        self.map.check_kernel(0.0)
        self.permeability = permeability_model(settings, sauter)
        storage = 0.0
        if settings.bulk_modulus is not None:
            storage = 1.0 / settings.bulk_modulus   # times (1 - phi), set per solve
        self._storage_scale = storage
        from pastex.solvers.darcy import DIRECT_MAX_CELLS

        solver = "lu" if self.map.n_cells <= DIRECT_MAX_CELLS else "auto"
        self.solver = DarcySolver(mesh, self.mu, self.permeability, storage=storage,
                                  boundaries=boundaries, linear_solver=solver)
        #: implicit scheme: the particles' felt response A_G on the solver's domain
        self.corrector = None
        if settings.scheme == "implicit" and settings.mobility_factor > 0 and not passive:
            self.corrector = GradientMobility(self.solver)
        self.boundaries = dict(boundaries)
        self.rows: list[dict] = []
        self._since = 0
        self._steps = 0
        self._needs_setup = True
        self._prev = None              # ids, x, volume, boundary position of the last step
        self._inserted: set[int] = set()
        self._last_active, self._last_vs = None, None
        self._source_prev = None       # implicit scheme: last step's source ...
        self._effect_prev = None       # ... and the effect of its correction
        self._grad_over_phi = np.zeros((self.map.n_cells, 2))
        self._atom_cache = None
        self._applied = np.zeros(self.map.n_cells)
        self._phi = np.zeros(self.map.n_cells)
        self._tables()
        self.cumulative_error = 0.0
        #: mapped solid and available volume per cell at the first coupling step [d^3]
        self.initial = None
        self.totals = {"fluid_out": 0.0, "fluid_injected": 0.0, "cavitated": 0.0,
                       "solid_out": 0.0, "solid_in": 0.0, "gas_out": 0.0,
                       "seepage_fallback_inflow": 0.0, "fluid_out_feed": 0.0}
        #: per open boundary, solid and fluid volume that left through it [d^3]
        self.extruded = {name: {"solid": 0.0, "fluid": 0.0, "gas": 0.0}
                         for name in self.open_boundaries}
        self._vs = self._avail = None
        self._pin_slope = np.zeros(self.map.n_cells)
        #: gas (vapour) volume each particle carries, by atom ID [d^3]
        self._gas_by_id = np.zeros(0)
        self._last_gas = None          # gas per cell after the last step's change [d^3]
        if not self.passive:
            engine.command(f"fix {FIX_ID} {group} external pf/array 1")
            self._zero_forces()

    # ------------------------------------------------------------ checkpoints
    #: what is built again from the case, not saved: LAMMPS, the mesh and its maps,
    #: the models, the ram's position function (a closure)
    _REBUILT = ("engine", "settings", "map", "permeability", "solver", "corrector",
                "boundaries", "moving", "_open_region", "_atom_cache")

    def saved(self) -> dict:
        """The coupler's state for a checkpoint (docs/checkpoint.md).

        Its own arrays and counters, the pressure solver's (pressure, the last
        step's pressure for the storage term, the active cells, the ram's
        faces, the seepage faces), the implicit scheme's felt response, and
        the drag each particle carries in the ``fix external`` array, by atom
        ID. Everything that cannot be pickled (LAMMPS, closures) is built
        again from the case.
        """
        own = {k: v for k, v in self.__dict__.items() if k not in self._REBUILT}
        out = {"own": own, "solver": _picklable(self.solver.__dict__),
               "corrector": (None if self.corrector is None
                             else _picklable(self.corrector.__dict__, skip=("solver",)))}
        if not self.passive:
            out["force"] = self.engine.external_force(FIX_ID)
        return out

    def restore(self, saved: dict) -> None:
        """Continue from :meth:`saved` (the coupler was just built by the same case)."""
        if self.feed and "feed" not in saved["own"]:
            raise InputError("--resume: this checkpoint of a coupled force drive was written by "
                             "an older pastex, whose refills put paste into the pressure domain "
                             "(docs/coupling.md, 'Force drive: the feed face'); the feed face "
                             "cannot continue it: run again without --resume")
        self.__dict__.update(saved["own"])
        self.solver.__dict__.update(saved["solver"])
        if self.corrector is not None and saved["corrector"] is not None:
            self.corrector.__dict__.update(saved["corrector"])
        self._atom_cache = None
        if not self.passive:
            ids, force = saved["force"]
            self.engine.set_external_force(FIX_ID, ids, force)

    # ------------------------------------------------------------ geometry
    def _tables(self):
        """Face lists for the advective fluid flux and the moving boundary."""
        s = self.solver
        self._fi = s._interior
        self._c1, self._c2 = s._c1, s._c2
        self._normals, self._areas = s.face_normals, s.face_areas
        open_faces = [s.boundary_faces[n] for n in self.open_boundaries]
        self._open_faces = (np.unique(np.concatenate(open_faces)) if open_faces
                            else np.zeros(0, np.int64))
        self._open_members = {n: np.isin(self._open_faces, s.boundary_faces[n])
                              for n in self.open_boundaries}
        m = self.map
        self._coverage_inside = self._inside_coverage() if len(open_faces) or self.feed else None
        # neighbour of each cell one cell further along the push of the moving boundary
        if self.moving is not None:
            i = np.stack([m.cell_ix, m.cell_iy], axis=1)
            i[:, self.moving.axis] += self.moving.side
            ok = (i >= 0).all(axis=1) & (i[:, 0] < m.table.shape[0]) & (i[:, 1] < m.table.shape[1])
            self._ahead = np.full(m.n_cells, -1, np.int64)
            self._ahead[ok] = m.table[i[ok, 0], i[ok, 1]]

    def _inside_coverage(self, per_axis=8):
        """Share of a uniform paste filling the mesh that maps onto each cell [-].

        1 inside; below 1 in the cells at an open boundary, whose kernels
        reach past it. The paste leaving through an open boundary is
        composed as the paste inside it: mapped from the particles inside
        only and divided by this, the exit cells' volume fraction does not
        depend on what the extrudate does beyond the exit (there it spreads
        freely and maps loosely).
        """
        m = self.map
        u = (np.arange(per_axis) + 0.5) / per_axis
        fx, fy = np.meshgrid(u, u, indexing="ij")
        lo, hi = m.cell_lo, m.cell_hi
        px = lo[:, 0, None] + (hi - lo)[:, 0, None] * fx.ravel()[None, :]
        py = lo[:, 1, None] + (hi - lo)[:, 1, None] * fy.ravel()[None, :]
        vol = np.repeat(m.cell_volumes / per_axis ** 2, per_axis ** 2)
        # with a feed, the feed zone behind its (fixed) face is open too
        active = self._active(float(self.moving.position())) if self.feed else None
        w = self._weights(np.column_stack([px.ravel(), py.ravel()]), active)
        return w.spread(vol) / m.cell_volumes

    def _weights(self, positions, active):
        """Kernel weights with the inactive cells as wall (ram) or open (feed zone)."""
        return self.map.weights(positions, active, inactive="open" if self.feed else "wall")

    def _ram_distance(self, solver, position):
        """The ram condition at the real face, not at the mesh face next to it."""
        centre = self.map.centers[solver._ram_cell, self.moving.axis]
        solver.set_ram_distance(np.abs(position - centre))

    def _active(self, position):
        if self.moving is None:
            return np.ones(self.map.n_cells, bool)
        c = self.map.centers[:, self.moving.axis]
        return self.moving.side * (c - position) > 0

    def _available(self, position, active, now=None):
        """Volume [d^3] of each active cell on the paste side of the boundary
        at ``position`` (the ram face's position ``now``, if that is another)."""
        vol = self.map.cell_volumes
        if self.moving is None or position is None:
            return np.where(active, vol, 0.0)
        ax, side = self.moving.axis, self.moving.side
        lo, hi = self.map.cell_lo[:, ax], self.map.cell_hi[:, ax]
        h = hi - lo
        part = np.clip(hi - np.maximum(lo, position), 0.0, h) if side > 0 else \
            np.clip(np.minimum(hi, position) - lo, 0.0, h)
        avail = vol * part / h
        out = np.where(active, avail, 0.0)
        # the part of an inactive cell in front of the boundary belongs to
        # its active neighbour
        give = (~active) & (avail > 0)
        to = self._ahead[give]
        if np.any(to < 0) or np.any(~active[to]):
            moved = f"from {position:.4g} d to {now:.4g} d" if now is not None else \
                f"to {position:.4g} d"
            raise RunFailed(f"the ram face moved {moved}, across more than half a pressure "
                            f"cell, in one coupling interval (the step ending at {self._steps}, "
                            f"time {self._steps * self.dt:.4g}): shorten coupling.interval")
        np.add.at(out, to, avail[give])
        return out

    # ------------------------------------------------------------ running
    def advance(self, steps: int) -> None:
        """Run ``steps`` DEM steps, with a coupling step every ``interval``."""
        steps = int(steps)
        while steps > 0:
            n = min(steps, self.interval - self._since)
            self.engine.run(n, setup=self._needs_setup)
            self._needs_setup = False
            self._since += n
            self._steps += n
            steps -= n
            if self._since >= self.interval:
                self._since = 0
                self.step()

    def refresh(self) -> None:
        """Particles were inserted or removed: give each its current drag."""
        self._needs_setup = True
        if self.passive:
            return
        a = self._particles()
        weights = self._weights(a["x"], self.solver.active)
        self._set_forces(a, weights)

    def inserted(self, ids) -> None:
        """Record inserted particle ids: their fluid enters with them."""
        self._inserted.update(int(i) for i in np.asarray(ids).ravel())

    def _particles(self):
        """Ids, positions, volumes of the coupled particles, and their mask among all atoms.

        Radii and types are read again only when the atoms (or their local
        order: LAMMPS sorts them now and then) differ from the last call.
        """
        a = self.engine.atoms("id", "x")
        last = self._atom_cache
        if last is None or not np.array_equal(last["all_ids"], a["id"]):
            b = self.engine.atoms("radius", "type")
            sel = np.isin(b["type"], self.types)
            last = self._atom_cache = {
                "all_ids": a["id"], "mask": sel, "id": a["id"][sel],
                "volume": 4.0 / 3.0 * math.pi * b["radius"][sel] ** 3}
        sel = last["mask"]
        return {"mask": sel, "id": last["id"], "x": a["x"][sel], "volume": last["volume"]}

    def _zero_forces(self):
        self.engine.set_external_force(FIX_ID, None, None)

    def _set_forces(self, a, weights):
        """F_i = -V_i sum_c w_ic grad p_c / phi_c into the fix external array; returns F (N, 2)."""
        force = weights.gather(self._grad_over_phi)
        force *= -a["volume"][:, None]
        self.engine.set_external_force(FIX_ID, a["id"], force)
        return force

    # ------------------------------------------------------------ one step
    def step(self) -> dict | None:
        """One coupling step (see the module docstring); returns its diagnostics row."""
        a = self._particles()
        position = None if self.moving is None else float(self.moving.position())
        active = self._active(position)
        if self.moving is not None and active.all():
            raise RunFailed(f"the ram (piston) face at {position:.4g} d has left the pressure "
                            "mesh: the paste expanded behind it, so the coupling has become "
                            "unstable; use coupling.scheme = 'implicit', a shorter "
                            "coupling.interval or a larger permeability")
        ram = self.moving.condition() if self.moving is not None else None
        self.solver.set_active(active, ram=ram)
        if self.moving is not None:
            self._ram_distance(self.solver, position)
        w1 = self._weights(a["x"], active)
        vs1 = w1.spread(a["volume"])
        avail1 = self._available(position, active)
        phi = _ratio(vs1, avail1, active & (avail1 > 0))
        self._phi = phi
        prev, self._prev = self._prev, (a["id"].copy(), a["x"].copy(), a["volume"].copy(),
                                        position)
        inserted = self._inserted
        self._inserted = set()
        g1 = self._gas_cells(w1, a["id"])
        if prev is None:
            # the first step only records where the particles are
            self._last_active, self._last_vs = active, vs1
            self._last_gas = g1
            self.initial = {"solid": vs1.copy(), "available": avail1.copy()}
            self._grad_over_phi[:] = 0.0
            self._vs, self._avail = vs1, avail1
            if not self.passive:
                self._set_forces(a, w1)
            return None
        ids0, x0, vol0, pos0 = prev
        T = self.interval * self.dt
        if self._last_active is not None and np.array_equal(active, self._last_active):
            vs0 = self._last_vs            # same cells: the last step's mapping holds
            g0 = self._last_gas
        else:
            w0 = self._weights(x0, active)
            vs0 = w0.spread(vol0)
            g0 = self._gas_cells(w0, ids0)
        self._last_active, self._last_vs = active, vs1
        avail0 = self._available(pos0, active, now=position)
        # displacements of the particles present at both ends
        if np.array_equal(ids0, a["id"]):        # no particle came or went
            found = np.ones(len(ids0), bool)
            dx = a["x"][:, :2] - x0[:, :2]
            x_before = x0[:, :2]
        else:
            order = np.argsort(ids0)
            loc = np.clip(np.searchsorted(ids0[order], a["id"]), 0, max(len(ids0) - 1, 0))
            found = (ids0[order][loc] == a["id"]) if len(ids0) else np.zeros(len(a["id"]), bool)
            dx = np.zeros((len(a["id"]), 2))
            dx[found] = a["x"][found, :2] - x0[order][loc[found], :2]
            x_before = a["x"][:, :2] - dx          # (new spheres: where they are)
        if self.map.periodic_x:
            period = self.map.x_nodes[-1] - self.map.x_nodes[0]
            dx[:, 0] -= period * np.round(dx[:, 0] / period)
        momentum = w1.spread(a["volume"][:, None] * dx / T)
        u_s = _ratio(momentum, vs1[:, None], vs1[:, None] > 0)
        new = (~found & np.isin(a["id"], list(inserted)) if inserted
               else np.zeros(len(a["id"]), bool))
        # liquid moves with the solid where no gas fills the pores; through an
        # open boundary at the composition of the paste inside it
        gas_share = _ratio(g1, avail1, active & (avail1 > 0))
        occupied = phi + gas_share
        leaving = occupied
        if self._coverage_inside is not None:
            inside = (np.ones(len(a["id"]), bool) if self._open_region is None else
                      ~np.asarray(self._open_region(a["x"][:, 0], a["x"][:, 1]), bool))
            own = np.column_stack([a["volume"], self._gas_of(a["id"])]) * inside[:, None]
            vs_in, g_in = w1.spread(own).T
            cover = self._coverage_inside * avail1
            leaving = _ratio(vs_in + g_in, cover, active & (cover > 0))
        adv_cell, adv_by_open, feed_out = self._advective(occupied, u_s, active, leaving)
        adv_out = sum(adv_by_open.values())
        # liquid that entered with the fed paste (through the feed face)
        injected = -feed_out * T
        if self.feed:
            # solid fed: the growth of each sphere's share in front of the
            # feed face, the hat kernel's CDF across it (exact: the feed zone
            # and the walls beside it are open; new spheres start from none)
            ax, side, b = self.moving.axis, self.moving.side, self.map.half_width
            in_front = hat_cdf(side * (a["x"][:, ax] - position) / b)
            before = np.where(found, hat_cdf(side * (x_before[:, ax] - position) / b), 0.0)
            solid_in = float(a["volume"] @ (in_front - before))
        else:
            # paste inserted inside the domain (all its share at once)
            solid_in = (float(np.where(new, a["volume"], 0.0) @ w1.share_in_domain())
                        if new.any() else 0.0)
        # solid that crossed the open boundaries (kernel share carried out)
        solid_out = float(vs0.sum()) + solid_in - float(vs1.sum())
        gas_out = float(g0.sum()) - float(g1.sum())       # gas carried out with the solid
        # discrete liquid balance of the interval, per unit cell volume and
        # time: the liquid-filled pore volume (pores less the gas the
        # particles carry) changes by what leaves
        cell_vol = self.map.cell_volumes
        expelled = (vs1 - vs0) + (g1 - g0) - (avail1 - avail0)
        source = np.where(active, (expelled / T - adv_cell) / cell_vol, 0.0)
        phi_k = np.clip(np.where(active, phi, 0.5), *_PHI_RANGE)
        names = list(self.boundaries) + (["ram"] if self.moving is not None else [])
        its0 = self.solver.stats["iterations"]
        if self.passive:
            # the uncoupled model: the fluid moves with the solid only
            applied, cav, darcy_out, solve_time = np.zeros(self.map.n_cells), 0.0, 0.0, 0.0
            flows = {name: 0.0 for name in names}
            force = np.zeros((len(a["id"]), 2))
            made = None
        else:
            applied, made, darcy_out, flows, solve_time, force = self._pore_step(
                a, w1, vs1, phi_k, active, source, T, names, g1)
            cav = float(made.sum()) if made is not None else 0.0
        # liquid drawn in through the one seepage face a solve kept open to
        # anchor the pressure of a paste whose exit is all in suction
        fallback = (-sum(min(0.0, q) for q in flows.values())
                    if not self.passive and self.solver.seepage_forced else 0.0)
        self.totals["seepage_fallback_inflow"] += fallback
        self._last_gas = self._carry_gas(w1, a, vs1, g1, made)
        for name in self.open_boundaries:       # fluid leaving with the paste too
            flows[name] = flows.get(name, 0.0) + adv_by_open[name] * T
        self._vs, self._avail = vs1, avail1
        # in - out - change of pore volume (all [d^3] over the interval)
        pore1 = float((avail1 - vs1)[active].sum())
        pore0 = float((avail0 - vs0)[active].sum())
        out_total = darcy_out + adv_out * T
        # pores = liquid + gas: the gas made and the gas carried out enter too
        error = (pore1 - pore0) + out_total + gas_out - injected - cav
        self.cumulative_error += error
        self.totals["fluid_out"] += out_total
        self.totals["fluid_injected"] += injected
        # (.get: a ram checkpoint of an older pastex has no "solid_in")
        self.totals["solid_in"] = self.totals.get("solid_in", 0.0) + solid_in
        if self.feed:       # liquid back into the feed by Darcy flow (< 0: drawn from it)
            self.totals["fluid_out_feed"] += flows.get("ram", 0.0)
        self.totals["cavitated"] += cav
        self.totals["solid_out"] += solid_out
        if len(self.open_boundaries) == 1:
            name = self.open_boundaries[0]
            self.extruded[name]["solid"] += solid_out
            self.extruded[name]["fluid"] += flows[name]
            self.extruded[name]["gas"] += gas_out
        self.totals["gas_out"] += gas_out
        row = {"time": self._steps * self.dt, "step": self._steps,
               "solid_volume": float(vs1.sum()), "pore_volume": pore1,
               "solid_out": solid_out, "solid_in": solid_in,
               "fluid_out": out_total, "fluid_out_darcy": darcy_out,
               "fluid_out_advected": adv_out * T, "fluid_injected": injected,
               "cavitated_volume": cav, "gas_out": gas_out, "seepage_fallback_inflow": fallback,
               "gas_volume": float(self._last_gas.sum()),
               "balance_error": error, "balance_error_relative": error / max(pore1, 1e-300),
               "cumulative_balance_error": self.cumulative_error,
               "drag_x": float(force[:, 0].sum()), "drag_y": float(force[:, 1].sum()),
               "max_div_us": float(np.abs(source[active]).max()) if active.any() else 0.0,
               "pore_pressure_max": float(applied[active].max()),
               "pore_pressure_min": float(applied[active].min()),
               "solver_iterations": self.solver.stats["iterations"] - its0,
               "solver_time_s": solve_time,
               "unmapped_particles": int(w1.unmapped.sum())}
        for name, q in flows.items():
            row[f"fluid_out_{name}"] = q
        if self.moving is not None:
            row["ram_pore_force"] = self.ram_pore_force()
        if not np.all(np.isfinite(applied)):
            raise PressureDiverged("the pore pressure became non-finite: the coupling is "
                                   "unstable; use coupling.scheme = 'implicit' or a shorter "
                                   "coupling.interval")
        self.rows.append(row)
        return row

    def _gas_of(self, ids):
        """Gas volume each particle of ``ids`` carries [d^3]."""
        ids = np.asarray(ids, np.int64)
        g = np.zeros(len(ids))
        known = ids < len(self._gas_by_id)
        g[known] = self._gas_by_id[ids[known]]
        return g

    def _gas_cells(self, weights, ids):
        """Gas volume per cell of particles ``ids`` mapped with ``weights`` [d^3]."""
        if not self._gas_by_id.any():
            return np.zeros(self.map.n_cells)
        return weights.spread(self._gas_of(ids))

    def _carry_gas(self, w1, a, vs1, g1, made):
        """Hand the gas made (or collapsed) in each cell to its particles; gas per cell after.

        Gas made in a cell is shared by solid volume, gas that collapses
        (liquid refilling the voids) in proportion to the gas each particle
        carries, both per unit of the particle's share on the mesh: the cell
        totals are conserved and no particle's gas goes negative.
        """
        if made is None or not np.any(made):
            return g1
        ids = a["id"]
        if len(self._gas_by_id) <= ids.max():
            grown = np.zeros(int(ids.max()) + 1 + 1024)
            grown[:len(self._gas_by_id)] = self._gas_by_id
            self._gas_by_id = grown
        gas = self._gas_by_id[ids]
        grow = np.where(made > 0, _ratio(made, vs1, vs1 > 0), 0.0)
        shrink = np.where(made < 0, np.maximum(_ratio(made, g1, g1 > 0), -1.0), 0.0)
        # per unit of each particle's share on the mesh: a particle partly
        # past the die exit takes its gas where it was made, not outside
        share = w1.share_in_domain()
        on = share > 0
        gas = gas * (1.0 + _ratio(w1.gather(shrink), share, on)) + \
            a["volume"] * _ratio(w1.gather(grow), share, on)
        self._gas_by_id[ids] = np.maximum(gas, 0.0)
        return w1.spread(self._gas_by_id[ids])

    def _pore_step(self, a, w1, vs1, phi_k, active, source, T, names, gas):
        """Solve, correct and apply the pore pressure of one coupling step.

        Returns the applied pressure, the gas volume made per cell (None
        without a cavitation pressure) [d^3], the Darcy
        outflow [d^3], the Darcy flow through each named boundary [d^3],
        the solve time [s] and the drag on each particle.
        """
        t0 = time.perf_counter()
        p_old = self._applied.copy()
        if self._storage_scale:
            self.solver.storage = self._storage_scale * (1.0 - phi_k)
        p_star, made = self._solve(phi_k, source, T, gas)
        t_balance = time.perf_counter()
        balance = self.solver.volume_balance()
        flows = {name: q * self.depth * T
                 for name, q in self.solver.boundary_flows(names).items()}
        darcy_out = balance["outflow"] * self.depth * T
        balance_time = time.perf_counter() - t_balance
        applied, felt = p_star, None
        if self.corrector is not None:
            applied, felt = self._correct(self._response_fraction(a, w1, vs1, active),
                                          active, p_star, p_old, source, T)
        solve_time = time.perf_counter() - t0 - balance_time
        self._source_prev = np.where(active, source, 0.0)
        if self.settings.cavitation_pressure is not None:
            applied = np.maximum(applied, self.settings.cavitation_pressure)
        applied = np.where(active, applied, 0.0)
        if felt is not None:
            # what the correction does to the solid's source over a full
            # interval, A_G dp, for the next step's residual: dp as applied,
            # after the cap. With the uncapped dp, a cell the corrector
            # wanted below p_cav was remembered as pushed harder than it was;
            # the next step put the difference back as a pressure rise, and
            # on a cavitating billet the swing grew from step to step
            # (docs/coupling.md, "The corrector and the cavitation cap")
            self._effect_prev = felt @ (applied - np.where(active, p_old, 0.0))
        self._applied = applied
        self.solver.set_pressure(applied)
        grad = self.solver.gradient()
        # F_i = -V_i sum_c w_ic grad p_c / phi_c with phi_c = V_s / V_cell (the
        # whole cell, also where a ram or piston covers part of it): the
        # Green-Gauss gradient spans the whole cell, the pressure drop to the
        # face acts on the paste in front of the face, and the total drag
        # equals the boundary integral of p n exactly
        phi_cell = vs1 / self.map.cell_volumes
        self._grad_over_phi = _ratio(grad, phi_cell[:, None], (phi_cell[:, None] > 0)
                                     & active[:, None])
        force = self._set_forces(a, w1)
        return applied, made, darcy_out, flows, solve_time, force

    def _advective(self, phi, u_s, active, phi_open=None):
        """Fluid carried with the solid [d^3/time]: per cell net outflow, out per open boundary
        and out through the feed face (negative: in).

        ``phi`` is the occupied (solid + gas) share of each cell; through the
        open faces and the feed face ``phi_open`` (default ``phi``).
        """
        flux_density = (1.0 - phi)[:, None] * u_s          # (n_cells, 2)
        open_density = flux_density if phi_open is None else (1.0 - phi_open)[:, None] * u_s
        fi = self._fi
        c1, c2 = self._c1, self._c2
        both = active[c1[fi]] & active[c2[fi]]
        f = fi[both]
        face = 0.5 * (flux_density[c1[f]] + flux_density[c2[f]])
        q = np.einsum("ij,ij->i", face, self._normals[f]) * self._areas[f] * self.depth
        n = self.map.n_cells
        out = np.bincount(c1[f], q, n) - np.bincount(c2[f], q, n)
        of = self._open_faces
        on = active[c1[of]]
        of = of[on]
        q_open = np.einsum("ij,ij->i", open_density[c1[of]], self._normals[of]) * \
            self._areas[of] * self.depth
        out += np.bincount(c1[of], q_open, n)
        by_name = {name: float(q_open[member[on]].sum())
                   for name, member in self._open_members.items()}
        feed_out = 0.0
        if self.feed and len(self.solver._ram_faces):
            # with the paste through the feed face, at its composition there
            rf, rc = self.solver._ram_faces, self.solver._ram_cell
            q_feed = np.einsum("ij,ij->i", open_density[rc], self._normals[rf]) * \
                self.solver._ram_sign * self._areas[rf] * self.depth
            out += np.bincount(rc, q_feed, n)
            feed_out = float(q_feed.sum())
        return out, by_name, feed_out

    def _solve(self, phi_k, source, T, gas):
        """p* with suction capped at the cavitation pressure; the gas made per cell.

        An active set: a cell whose pressure would fall below the cavitation
        pressure p_cav, or that holds gas, is pinned at p_cav and the liquid
        it cannot get becomes gas (``made`` > 0); where liquid flows into a
        pinned cell its gas collapses (``made`` < 0), and a cell whose gas
        would collapse entirely is released (its liquid fills the voids and
        its pressure rises above p_cav). Without a cavitation pressure no gas
        forms and ``made`` is None.
        """
        p_cav = self.settings.cavitation_pressure
        slope = np.zeros(self.map.n_cells)
        src = source.copy()
        self._pin_slope = slope
        if p_cav is None:
            return self.solver.solve(phi_k, source=src, dt=T), None
        active = self.solver.active
        vol = self.map.cell_volumes
        tiny = 1e-12 * vol
        pinned = active & (gas > tiny)
        released = np.zeros(self.map.n_cells, bool)
        k = None
        for rounds in range(1, 13):
            # released cells take the liquid that fills their gas
            fill = np.where(released, gas / (vol * T), 0.0)
            if pinned.any():
                if k is None:
                    k = self.solver.cell_permeability(phi_k)
                penalty = 1e8 * k[active].max() / (self.mu * self.map.areas.min())
                slope = np.where(pinned, -penalty, 0.0)
                src = np.where(pinned, source + penalty * p_cav, source - fill)
                p = self.solver.solve(phi_k, source=src, dt=T, source_slope=slope)
            else:
                slope = np.zeros(self.map.n_cells)
                src = source - fill
                p = self.solver.solve(phi_k, source=src, dt=T)
            made = np.where(pinned, (src - source + slope * p) * vol * T, 0.0)
            gone = pinned & (gas + made < -tiny)
            low = active & (p < p_cav - 1e-12 * max(1.0, abs(p_cav))) & ~pinned
            if (not low.any() and not gone.any()) or rounds == 12:
                break           # (the last round keeps the cells p was solved with)
            pinned = (pinned | low) & ~gone
            released |= gone
            released &= ~pinned
        self._pin_slope = slope
        # gas made (> 0) or collapsed (< 0) per cell over the interval [d^3]
        made = np.where(pinned, made, 0.0) - np.where(released, gas, 0.0)
        return p, made

    def _response_fraction(self, a, w1, vs1, active):
        """Per cell, 1/phi as the drag makes its particles respond [-].

        A uniform gradient g held for T changes sphere i's velocity by
        (T/rho_p) g sum_c w_ic/phi_c (the drag, phi_c = V_s/V_cell), and the
        cell's mapped velocity by the solid-weighted mean of that over the
        spheres it holds: sum_i w_ic V_i sum_c' w_ic'/phi_c' / V_s,c. In a
        uniform paste this is 1/phi; in a cell the spheres only reach with
        their kernels' tails (beside the ram face, at the paste's edge) it
        is about what their own cells give, where 1/phi of the near-empty
        cell was up to 1000 (docs/coupling.md, "The corrector's mobility").
        Cells without solid: 0.
        """
        held = active & (vs1 > 0)
        inverse = np.divide(self.map.cell_volumes, vs1, out=np.zeros_like(vs1), where=held)
        per_sphere = w1.gather(inverse)
        return _ratio(w1.spread(a["volume"] * per_sphere), vs1, held)

    def _correct(self, inverse_phi, active, p_star, p_old, source, T):
        """Implicit scheme: the pressure that keeps the *next* interval's motion admissible.

        The source s_n of the interval just ended comes from the mean solid
        velocity over it; with the accelerations of the last two intervals
        the velocity at the end of the next one is predicted,
        s_pred = s_n + 1.5 (s_n - s_(n-1)), and the new pressure p = p_old + dp
        solves

            A_k p + A_2 (p - p_old) + D_m p_old = A_k p* + V (s_pred - s_n),

        A_k the Darcy operator (two-point, k/mu), M = T/(rho_p phi) the
        velocity a pressure gradient held for T gives a particle (1/phi as
        the drag makes the cell's spheres feel it: ``inverse_phi``, from
        :meth:`_response_fraction`) and A_2 the
        two-point operator of M: the particles' expected response. A_G =
        sum_j G_j^T V M G_j is the part of it they can feel through the
        Green-Gauss gradient the drag uses (:mod:`pastex.coupling.mobility`)
        and D = A_2 - A_G >= 0 the part they cannot (the odd-even mode
        entirely). The pressure carried over from the last step keeps the
        particles where the fluid allows; in modes no particle motion undoes
        nothing would remove it, and at small k noise piles up there without
        bound (on a long die at k x 0.01 it grew 40-fold and the run lost
        atoms). D_m = D (A^-1 D)^(m-1), A = A_k + A_2, damps those modes to
        zero with weight r^m per mode (r = d/(a_k + a_2): 1 for the odd-even
        mode, ~(kappa h)^2/4 for smooth ones), m = ``coupling.unfelt_filter``
        (0, the default, leaves D_m out); m = 1 holds the long small-k die
        but also damps the resolved pressure of a coarse mesh (the DEM column
        consolidated 57% too fast at N = 20); m = 3-6 are accurate there but
        noisier than either at N = 10 and k <= 1e-4 d^2. In dp::

            (A_k + A_2) dp = A_k (p* - p_old) - D_m p_old + V (s_pred - s_n).

        docs/coupling.md: without the prediction the particles' inertia makes
        the correction overshoot, growing by sqrt(2) a step.

        Returns the corrected pressure (before the cavitation cap) and A_G,
        through which the caller remembers the change it applies.
        """
        s = self.solver                 # its domain and ram face are this step's already
        p_old = np.where(active, p_old, 0.0)
        prev = self._source_prev
        lag, response = self._response(T)
        predicted = source if prev is None else source + lag * (source - prev)
        residual = s._matrix @ (p_star - p_old) + \
            s.cell_volumes * np.where(active, predicted - source, 0.0)
        effect = self._effect_prev
        if effect is not None and prev is not None:
            # the last correction acted for one interval only: half of its
            # velocity change is not in s_n yet (a_n T = du + dg_n T/(2 rho))
            residual = residual - 0.5 * lag * np.where(active, effect, 0.0)
        k = s._solution["k"]            # this step's k(phi), already clamped
        mobility = self.settings.mobility_factor * response * inverse_phi / self.density
        n = self.map.n_cells
        zero = np.zeros(n)
        slope = -s.storage / T if self._storage_scale else zero
        # cells pinned at the cavitation pressure: the same penalty as in
        # p*'s solve, whose matrix (s._matrix, in the residual) carries it:
        # p = p* = p_cav there, and a paste whose seepage faces are all
        # closed stays anchored
        slope = slope + self._pin_slope

        def assemble(conductance_k):     # homogeneous problem, storage as a slope
            with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
                return s._assemble(np.where(active, conductance_k, 1.0), zero, slope, zero)[0]

        a_k = assemble(k)
        a_2 = self._mobility_operator(self.mu * mobility)
        # A = A_k + A_2 on the solver's fixed pattern (its banded factor needs it)
        a_total = sp.csr_matrix((a_k.data + a_2.data, a_k.indices, a_k.indptr), shape=a_k.shape)
        a_felt = self.corrector.operator(mobility)          # A_G
        solve = s.factorized(a_total)
        m = self.settings.unfelt_filter
        if m > 0:
            # D_m p_old = D (A^-1 D)^(m-1) p_old with D = A_2 - A_G = A - A_k - A_G
            # (A and A_k carry the same cavitation penalty, which cancels): per mode r^m
            # times D, r = d/(a_k + a_2) in [0, 1] (1 for the odd-even mode,
            # ~(kappa h)^2/4 for smooth ones)
            def unfelt(v):
                return a_total @ v - a_k @ v - a_felt @ v

            q = unfelt(p_old)
            for _ in range(m - 1):
                q = unfelt(solve(np.where(active, q, 0.0)))
            residual = residual - q
        dp = solve(np.where(active, residual, 0.0))
        return p_old + dp, a_felt

    def _mobility_operator(self, conductance):
        """Two-point operator A_2 of the skeleton's mobility (times mu) on this step's domain.

        Like the Darcy operator but with every face that holds pressure on
        the solid at dp = 0, seepage faces closed or open: the solid feels
        the outside pressure through a closed face's menisci although no
        liquid crosses it.
        """
        s = self.solver
        ext = s._ext_active
        zero = np.zeros(self.map.n_cells)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            return s._assemble(np.where(s.active, conductance, 1.0), zero, zero, zero,
                               fixed=ext[s.holds_pressure(ext)])[0]

    def _response(self, T):
        """Predictor weight and velocity response time of the particles over T.

        Free particles: a force held for T changes the velocity by F T/m and
        the acceleration persists (weight 1.5, response T). With a background
        drag of relaxation time tau the velocity saturates at F tau/m: the
        response is tau (1 - exp(-T/tau)) and the acceleration of the last
        interval decays by exp(-T/tau) before the next.
        """
        tau = self.damping_time
        if not tau:
            return 1.5, T
        decay = math.exp(-T / tau)
        return 1.5 * decay, tau * (1.0 - decay)

    # ------------------------------------------------------------ outputs
    @property
    def pressure(self):
        """Applied pore pressure per pressure cell [force/d^2]."""
        return self._applied

    @property
    def volume_fraction(self):
        """Mapped volume fraction per pressure cell at the last step [-]."""
        return self._phi

    def pore_pressure_at(self, points):
        """Applied pore pressure at points (the containing pressure cell) [force/d^2]."""
        cells = self.solver.locate(np.asarray(points, float))
        return np.where(self.solver.active[cells], self._applied[cells], 0.0)

    def ram_pore_force(self) -> float:
        """Pore-pressure force on the ram or piston face [force] (0 if drained)."""
        if (self.moving is None or self.moving.drained or len(self.solver._ram_faces) == 0
                or self.solver._solution is None):      # nothing solved yet: p = 0
            return 0.0
        return self.solver.boundary_pressure("ram") * self.moving.area

    def initial_volume_fraction(self, cells) -> float:
        """Mapped volume fraction of a set of cells at the first coupling step [-]."""
        if self.initial is None:
            return math.nan
        avail = float(self.initial["available"][cells].sum())
        return float(self.initial["solid"][cells].sum()) / avail if avail > 0 else math.nan

    def current_volume_fraction(self, cells) -> float:
        """Mapped volume fraction of a set of cells at the last coupling step [-]."""
        if self._vs is None:
            return math.nan
        avail = float(self._avail[cells].sum())
        return float(self._vs[cells].sum()) / avail if avail > 0 else math.nan

    def extruded_fraction(self, name="outlet") -> float:
        """Accumulated solid / (solid + liquid) volume through an open boundary [-].

        The composition a dried and weighed extrudate sample gives; gas the
        extrudate carries (cavitated voids) is reported apart
        (``extrudate_gas_share_*``).
        """
        e = self.extruded.get(name)
        if not e or e["solid"] + e["fluid"] <= 0:
            return math.nan
        return e["solid"] / (e["solid"] + e["fluid"])

    def _feed_summary(self) -> dict:
        """The feed face's position and totals (force drive), else nothing."""
        if not self.feed:
            return {}
        return {"feed_face_x": float(self.moving.position()),
                "solid_fed_total": self.totals["solid_in"],
                "fluid_out_feed_total": self.totals["fluid_out_feed"]}

    def summary(self) -> dict:
        """Run-level coupling facts for summary.json."""
        rows = self.rows
        extruded = {f"extrudate_volume_fraction_{name}": self.extruded_fraction(name)
                    for name in self.open_boundaries}
        for name in self.open_boundaries:
            e = self.extruded[name]
            total = e["solid"] + e["fluid"] + e["gas"]
            extruded[f"extrudate_gas_share_{name}"] = e["gas"] / total if total > 0 else 0.0
        if self.passive:
            # what the uncoupled model does to the fluid it does not conserve
            return {"coupling": False, "fluid_tracked": True, "coupling_steps": len(rows),
                    "fluid_out_total": self.totals["fluid_out"],
                    "fluid_injected_total": self.totals["fluid_injected"],
                    "solid_out_total": self.totals["solid_out"], **self._feed_summary(),
                    "fluid_created_total": self.cumulative_error, **extruded}
        err = [abs(r["balance_error_relative"]) for r in rows]
        return {"coupling": True, "coupling_scheme": self.settings.scheme,
                "coupling_interval": self.interval, "coupling_steps": len(rows),
                "pressure_cells": self.map.n_cells, "kernel_width": self.map.kernel_width,
                "fluid_balance_error_max_relative": max(err) if err else 0.0,
                "fluid_balance_error_cumulative": self.cumulative_error,
                "fluid_out_total": self.totals["fluid_out"],
                "fluid_injected_total": self.totals["fluid_injected"],
                "cavitated_volume_total": self.totals["cavitated"],
                "gas_out_total": self.totals["gas_out"],
                "seepage_fallback_inflow_total": self.totals["seepage_fallback_inflow"],
                "gas_volume_final": float(self._last_gas.sum()) if self._last_gas is not None
                else 0.0,
                "solid_out_total": self.totals["solid_out"],
                **self._feed_summary(),
                **extruded,
                "pressure_solver_time_s": float(sum(r["solver_time_s"] for r in rows)),
                "pressure_solver_iterations": int(sum(r["solver_iterations"] for r in rows))}


def _picklable(attributes: dict, skip=()) -> dict:
    """The entries of an object's ``__dict__`` that pickle (the rest is rebuilt)."""
    import pickle

    out = {}
    for k, v in attributes.items():
        if k in skip:
            continue
        try:
            pickle.dumps(v, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:   # closures, LAMMPS handles, FiPy's solver objects
            continue
        out[k] = v
    return out
