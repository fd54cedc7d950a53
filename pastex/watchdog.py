"""Watchdogs: a run that goes wrong stops at once and says what, when and what to change.

Each scene checks its particles once per output interval (die), stress sample
(rheometer) or time-series row (column) with a :class:`Watchdog`, on arrays
gathered from LAMMPS, and runs its LAMMPS steps and pressure solves inside
:meth:`Watchdog.guard`. A check that fails raises :class:`WatchdogTripped`
(a :class:`~pastex.errors.RunFailed`: exit 3 from the CLI), whose message
names what happened, the step and simulated time, and the case keys most
likely to cure it. docs/watchdogs.md lists the checks and why each threshold
is what it is.

The checks, in order:

non_finite
    a position, velocity or spin that is not a finite number.
kinetic
    a particle that travels more than :data:`STEP_TRAVEL_BOUND` of the mean
    diameter per step (no contact can be resolved then), or a mean kinetic
    energy per particle above :data:`KINETIC_FACTOR` times the drive's
    natural scale ``m v_s^2 / 2`` (the scene supplies ``v_s``).
lost
    a particle outside the region its walls hold (the scene says where it
    may be; extrudate past the die exit is not lost).
overlap
    a pair overlapping by more than ``overlap_bound`` times the mean
    diameter (``watchdog.max_overlap`` of the case, default
    :data:`OVERLAP_BOUND`). Pairs of two frozen (wall) spheres are not
    counted.

Two failures found while running are translated too, by :meth:`Watchdog.guard`:
LAMMPS losing atoms or stopping on out-of-range coordinates
(:class:`~pastex.errors.LammpsUnstable`), and a pore-pressure solve that
diverged (:class:`~pastex.errors.PressureDiverged`).

A later checkpoint writer asks :meth:`Watchdog.healthy_at` whether the
interval that ended at a step passed every check before it writes.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from pastex.case import param
from pastex.errors import LammpsUnstable, PressureDiverged, RunFailed

#: largest overlap a_i + a_j - r_ij allowed by default, in mean diameters [-]: soft
#: but healthy runs reach 0.15 (docs/watchdogs.md); at 0.25 (0.31 d in the die, more
#: than a wall sphere's radius) paste squeezes between wall spheres and through itself
OVERLAP_BOUND = 0.25
#: farthest a particle may travel in one step, in mean diameters [-]
STEP_TRAVEL_BOUND = 0.05
#: mean kinetic energy per particle allowed, in units of the drive's m v_s^2/2 [-]
KINETIC_FACTOR = 1.0e4

#: the checks, in the order they are made, and the translated failures
KINDS = ("non_finite", "kinetic", "lost", "overlap", "pressure", "unstable")

_WHAT = {
    "non_finite": "non-finite particle state (the run is unstable)",
    "kinetic": "runaway kinetic energy (the run is unstable)",
    "lost": "particles lost",
    "overlap": "particle overlap beyond the bound (contacts too soft for the forces, or "
               "the run is unstable)",
    "pressure": "the pore-pressure solve diverged",
    "unstable": "atoms out of range",
}

#: fixes that hold in every scene; a scene adds its own keys (drive, coupling)
DEFAULT_FIXES = {
    "non_finite": "lower time.dt (or time.lubrication_safety, or raise "
                  "time.contact_resolution)",
    "kinetic": "lower time.dt (or time.lubrication_safety, or raise "
               "time.contact_resolution)",
    "overlap": "raise contact.stiffness or lower time.dt; a bound too tight for "
               "soft particles is watchdog.max_overlap",
    "lost": "lower time.dt (or time.lubrication_safety)",
    "pressure": "shorten coupling.interval or use coupling.scheme = 'implicit'",
    "unstable": "lower time.dt (or time.lubrication_safety)",
}


@dataclass(frozen=True)
class WatchdogSection:
    """Health checks of the run (docs/watchdogs.md): one that fails stops it with exit 3."""

    max_overlap: float = param(OVERLAP_BOUND, "-", "largest overlap a_i + a_j - r_ij allowed "
                               "between two particles (or a particle and a wall sphere), in "
                               "mean particle diameters: a deeper one stops the run (exit 3) "
                               "with the likely fix; checked once per interval (die), sample "
                               "(rheometer) or row (column)", lo=0, lo_open=True, hi=1.0)


class WatchdogTripped(RunFailed):
    """A watchdog check failed: the run stops (exit 3).

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    step : int
        Step of the scene's run at which it was found [-].
    time : float
        Simulated time then [time].
    detail : str
        What was measured.
    fix : str
        The likely cure, naming case keys.
    """

    def __init__(self, kind, step, time, detail, fix, scene="run"):
        self.kind, self.step, self.time = kind, int(step), float(time)
        self.detail, self.fix, self.scene = detail, fix, scene
        super().__init__(f"watchdog ({kind}): {_WHAT[kind]} at step {self.step} "
                         f"(t = {self.time:.6g}) of the {scene}: {detail}. Likely fix: {fix}")

    def __reduce__(self):
        # rebuilt from its fields, not its message: a sweep's or study's worker
        # process hands it to the parent by pickle, and an exception that
        # cannot be rebuilt there breaks the whole pool (every other run fails)
        return (type(self), (self.kind, self.step, self.time, self.detail, self.fix,
                             self.scene))


@dataclass(frozen=True)
class Health:
    """What one check measured.

    Attributes
    ----------
    step : int
        Scene step [-].
    time : float
        Simulated time [time].
    healthy : bool
        Whether every check passed.
    max_overlap : float
        Largest pair overlap over the mean diameter [-].
    max_step_travel : float
        Largest ``|v| dt`` over the mean diameter [-].
    kinetic_ratio : float
        Mean kinetic energy per particle over the drive's scale [-].
    """

    step: int
    time: float
    healthy: bool
    max_overlap: float = 0.0
    max_step_travel: float = 0.0
    kinetic_ratio: float = 0.0


@dataclass(frozen=True)
class Box:
    """A LAMMPS box: corner, edges, tilts and periodicity.

    Attributes
    ----------
    lo, hi : (3,) arrays
        Corners [length].
    tilt : (3,) array
        xy, xz, yz [length].
    periodic : (3,) bool array
        Periodic along x, y, z.
    """

    lo: np.ndarray
    hi: np.ndarray
    tilt: np.ndarray = field(default_factory=lambda: np.zeros(3))
    periodic: np.ndarray = field(default_factory=lambda: np.ones(3, bool))

    @classmethod
    def of(cls, lmp) -> "Box":
        """The box of a LAMMPS instance."""
        lo, hi, xy, yz, xz, periodic, _ = lmp.extract_box()
        return cls(np.array(lo, float), np.array(hi, float), np.array([xy, xz, yz], float),
                   np.array(periodic, bool))

    def matrix(self) -> np.ndarray:
        """Edge vectors as columns, ``x = lo + H s`` [length]."""
        (lx, ly, lz), (xy, xz, yz) = self.hi - self.lo, self.tilt
        return np.array([[lx, xy, xz], [0.0, ly, yz], [0.0, 0.0, lz]])


def max_overlap(x, radius, box: Box, frozen=None):
    """Largest overlap ``a_i + a_j - r_ij`` over the pairs of a (triclinic) box.

    Periodic directions are handled with explicit images of the particles
    within reach of a face (any tilt); pairs of two frozen spheres are
    skipped.

    Parameters
    ----------
    x : (N, 3) array
        Positions [length].
    radius : (N,) array
        Radii [length].
    box : Box
        The box (only its periodic directions matter).
    frozen : (N,) bool array, optional
        Spheres whose mutual overlaps are not counted (walls).

    Returns
    -------
    overlap : float
        The largest overlap [length]; 0 without touching pairs.
    pair : (int, int) or None
        Indices of that pair in ``x``.
    """
    from scipy.spatial import cKDTree

    x = np.asarray(x, float)
    radius = np.asarray(radius, float)
    n = len(x)
    if n < 2:
        return 0.0, None
    frozen = np.zeros(n, bool) if frozen is None else np.asarray(frozen, bool)
    cut = 2.0 * float(radius.max())
    h = box.matrix()
    s = np.linalg.solve(h, (x - box.lo).T).T
    per = np.asarray(box.periodic, bool)
    s[:, per] -= np.floor(s[:, per])
    # reach of the cutoff in fractional units: cut over each face's spacing
    volume = abs(np.linalg.det(h))
    cols = h.T
    spacing = np.array([volume / np.linalg.norm(np.cross(cols[(i + 1) % 3], cols[(i + 2) % 3]))
                        for i in range(3)])
    reach = cut / spacing
    index = [np.arange(n)]
    frac = [s]
    shifts = np.array(np.meshgrid(*[(-1, 0, 1) if p else (0,) for p in per],
                                  indexing="ij")).reshape(3, -1).T
    for shift in shifts:
        if not shift.any():
            continue
        near = np.ones(n, bool)
        for i in np.flatnonzero(shift):
            near &= s[:, i] < reach[i] if shift[i] > 0 else s[:, i] > 1.0 - reach[i]
        if near.any():
            index.append(np.flatnonzero(near))
            frac.append(s[near] + shift)
    index = np.concatenate(index)
    pos = box.lo + np.concatenate(frac) @ h.T
    pairs = cKDTree(pos).query_pairs(cut, output_type="ndarray")
    if len(pairs) == 0:
        return 0.0, None
    i, j = index[pairs[:, 0]], index[pairs[:, 1]]
    keep = (i != j) & ~(frozen[i] & frozen[j])
    if not keep.any():
        return 0.0, None
    pairs, i, j = pairs[keep], i[keep], j[keep]
    gap = np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
    overlap = radius[i] + radius[j] - gap
    k = int(np.argmax(overlap))
    if not overlap[k] > 0.0:
        return 0.0, None
    return float(overlap[k]), (int(i[k]), int(j[k]))


def _listed(words) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    return " and ".join(filter(None, [", ".join(words[:-1]), words[-1]]))


class Watchdog:
    """The health checks of one run (see the module docstring).

    Parameters
    ----------
    scene : str
        Name used in messages (``die``, ``rheometer``, ``column``).
    dt : float
        Time step [time].
    diameter : float
        Mean diameter of the moving particles [length]: the unit of the
        overlap and travel bounds.
    speed_scale : float
        The drive's natural particle speed v_s [length/time] (die: the die
        velocity estimate; rheometer: the shear rate times half the box;
        column: the elastic wave's particle speed); ``inf`` or 0 disables the
        kinetic-energy bound (the travel bound stays).
    overlap_bound : float
        Largest overlap over ``diameter`` [-] (``inf``: no overlap check).
    fixes : dict, optional
        Kind -> fix text, added before the defaults of :data:`DEFAULT_FIXES`.
    escaped : callable, optional
        ``escaped(x, previous) -> {wall name: (N,) bool}``: the particles
        that are outside their walls, from the positions ``x`` (N, 3) of the
        moving particles now and at the last check (``previous``, NaN rows
        for particles new since) [length].
    engine : ParticleEngine, optional
        For :meth:`check_engine` and the steps :meth:`guard` reports.
    moving_types : sequence of int, optional
        LAMMPS atom types of the particles integrated by the scene (the
        others are frozen walls, which are in the overlap check only).
    """

    def __init__(self, scene, dt, diameter, speed_scale, *, overlap_bound=OVERLAP_BOUND,
                 fixes=None, escaped: Callable | None = None, engine=None, moving_types=None):
        self.scene = scene
        self.dt = float(dt)
        self.diameter = float(diameter)
        self.speed_scale = float(speed_scale)
        self.overlap_bound = float(overlap_bound)
        self.fixes = dict(DEFAULT_FIXES)
        for kind, text in (fixes or {}).items():
            self.fixes[kind] = f"{text}; or {DEFAULT_FIXES[kind]}" if text else DEFAULT_FIXES[kind]
        self.escaped = escaped
        self.engine = engine
        self.moving_types = None if moving_types is None else tuple(moving_types)
        #: every check's record, in order
        self.history: list[Health] = []
        self._failed = False
        self._prev_ids = np.zeros(0, np.int64)
        self._prev_x = np.zeros((0, 3))

    # -- the checkpoint writer's questions -----------------------------------
    @property
    def last_healthy(self) -> Health | None:
        """The last check that passed (None before the first)."""
        for h in reversed(self.history):
            if h.healthy:
                return h
        return None

    def healthy_at(self, step: int) -> bool:
        """Whether the run's last check was at ``step``, passed, and nothing failed since."""
        return (not self._failed and bool(self.history) and self.history[-1].healthy
                and self.history[-1].step == int(step))

    def saved(self) -> dict:
        """What a checkpoint keeps of the watchdog: its records and the last positions."""
        return {"history": list(self.history), "prev_ids": self._prev_ids.copy(),
                "prev_x": self._prev_x.copy()}

    def restore(self, saved: dict) -> None:
        """Continue from :meth:`saved` (a resumed run: the travel check goes on as before)."""
        self.history = list(saved["history"])
        self._prev_ids = np.asarray(saved["prev_ids"])
        self._prev_x = np.asarray(saved["prev_x"])
        self._failed = False

    # -- checks ------------------------------------------------------------------
    def trip(self, kind, step, time, detail):
        """Record a failure and return the :class:`WatchdogTripped` to raise."""
        self._failed = True
        return WatchdogTripped(kind, step, time, detail, self.fixes[kind], scene=self.scene)

    def check_engine(self, step, time, x_of=None) -> Health:
        """:meth:`check` on the engine's atoms (box, types and masses from LAMMPS).

        Parameters
        ----------
        step : int
            Scene step [-].
        time : float
            Simulated time [time].
        x_of : dict, optional
            Arrays already gathered this step (``eng.atoms`` names) to reuse.
        """
        names = ("x", "v", "omega", "radius", "rmass", "type", "id")
        a = dict(x_of or {})
        need = [k for k in names if k not in a]
        if need:
            a.update(self.engine.atoms(*need))
        moving = (np.ones(len(a["type"]), bool) if self.moving_types is None
                  else np.isin(a["type"], self.moving_types))
        return self.check(step, time, x=a["x"], v=a["v"], omega=a["omega"],
                          radius=a["radius"], mass=a["rmass"], ids=a["id"], moving=moving,
                          box=Box.of(self.engine.lmp))

    def check_finite(self, step, time, x, v, ids, omega=None) -> None:
        """Raise :class:`WatchdogTripped` (``non_finite``) if any ``x``, ``v`` or
        ``omega`` (N, 3) is not finite; the cheap check, fit for every sample.

        Parameters
        ----------
        step : int
            Scene step [-].
        time : float
            Simulated time [time].
        x, v : (N, 3) arrays
            Positions [length] and velocities [length/time].
        ids : (N,) int array
            Atom IDs, to name the first bad one.
        omega : (N, 3) array, optional
            Spins [1/time].
        """
        arrays = [("position", x), ("velocity", v)]
        if omega is not None:
            arrays.append(("spin", omega))
        finite = [np.isfinite(arr).all(axis=1) for _, arr in arrays]
        bad = ~np.logical_and.reduce(finite)
        if not bad.any():
            return
        k = int(np.flatnonzero(bad)[0])
        what = [name for (name, _), ok in zip(arrays, finite) if not ok[k]]
        raise self.trip("non_finite", step, time,
                        f"{int(bad.sum())} particle(s) with a non-finite "
                        f"{_listed(what)} (atom {int(ids[k])} first)")

    def check(self, step, time, *, x, v, omega, radius, mass, ids, moving, box) -> Health:
        """Check one snapshot; raise :class:`WatchdogTripped` on the first failure.

        Parameters
        ----------
        step : int
            Scene step [-].
        time : float
            Simulated time [time].
        x, v, omega : (N, 3) arrays
            Positions [length], velocities [length/time], spins [1/time].
        radius, mass : (N,) arrays
            Radii [length], masses [mass].
        ids : (N,) int array
            Atom IDs (to follow particles between checks).
        moving : (N,) bool array
            Particles the scene integrates (the others are frozen walls).
        box : Box
            The simulation box.

        Returns
        -------
        Health
            The record of a check that passed (also appended to :attr:`history`).
        """
        moving = np.asarray(moving, bool)
        d = self.diameter
        self.check_finite(step, time, x, v, ids, omega)
        vm = v[moving]
        speed = np.linalg.norm(vm, axis=1) if len(vm) else np.zeros(1)
        travel = float(speed.max()) * self.dt / d
        ratio = self._kinetic_ratio(vm, omega[moving], mass[moving], radius[moving])
        if travel > STEP_TRAVEL_BOUND:
            k = int(np.flatnonzero(moving)[np.argmax(speed)])
            raise self.trip("kinetic", step, time,
                            f"atom {int(ids[k])} moves {travel:.3g} mean diameters per step "
                            f"(|v| = {float(speed.max()):.3g}; bound {STEP_TRAVEL_BOUND:g}): "
                            "its contacts cannot be resolved")
        if ratio > KINETIC_FACTOR:
            raise self.trip("kinetic", step, time,
                            f"the mean kinetic energy per particle is {ratio:.3g} times the "
                            f"drive's scale m v_s^2/2 (v_s = {self.speed_scale:.3g}; bound "
                            f"{KINETIC_FACTOR:g})")
        if self.escaped is not None:
            xm, idm = x[moving], np.asarray(ids)[moving]
            walls = self.escaped(xm, self._previous(idm))
            for wall, mask in walls.items():
                if np.any(mask):
                    k = int(np.flatnonzero(mask)[0])
                    p = xm[k]
                    raise self.trip("lost", step, time,
                                    f"{int(np.sum(mask))} particle(s) through the {wall} (atom "
                                    f"{int(idm[k])} first, at x = {p[0]:.4g}, y = {p[1]:.4g}, "
                                    f"z = {p[2]:.4g})")
            order = np.argsort(idm)
            self._prev_ids, self._prev_x = idm[order], xm[order]
        overlap = 0.0
        if math.isfinite(self.overlap_bound):
            delta, pair = max_overlap(x, radius, box, frozen=~moving)
            overlap = delta / d
            if overlap > self.overlap_bound:
                i, j = pair
                who = "two particles" if moving[i] and moving[j] else "a particle and a wall"
                raise self.trip("overlap", step, time,
                                f"atoms {int(ids[i])} and {int(ids[j])} ({who}) overlap "
                                f"by {overlap:.3g} mean diameters (bound "
                                f"{self.overlap_bound:g} = watchdog.max_overlap)")
        health = Health(int(step), float(time), True, overlap, travel, ratio)
        self.history.append(health)
        return health

    def _kinetic_ratio(self, v, omega, mass, radius) -> float:
        """Mean kinetic energy per particle (translation + spin of solid spheres)
        over ``mean(m) v_s^2 / 2`` [-]; 0 without particles or without a scale."""
        if len(v) == 0:
            return 0.0
        scale = 0.5 * float(np.mean(mass)) * self.speed_scale ** 2
        if not (scale > 0 and math.isfinite(scale)):
            return 0.0
        ke = 0.5 * mass * np.einsum("ij,ij->i", v, v) \
            + 0.2 * mass * radius ** 2 * np.einsum("ij,ij->i", omega, omega)
        return float(np.mean(ke)) / scale

    def _previous(self, ids):
        """Positions at the last check of the particles ``ids`` (NaN rows: new since)."""
        out = np.full((len(ids), 3), np.nan)
        if len(self._prev_ids) == 0:
            return out
        k = np.clip(np.searchsorted(self._prev_ids, ids), 0, len(self._prev_ids) - 1)
        known = self._prev_ids[k] == ids
        out[known] = self._prev_x[k[known]]
        return out

    # -- failures found while running ---------------------------------------------
    @contextmanager
    def guard(self, step, time):
        """Translate LAMMPS instabilities and diverged pressure solves inside the block.

        Parameters
        ----------
        step : int
            The scene's step when the block starts [-].
        time : float
            Simulated time then [time].

        Raises
        ------
        WatchdogTripped
            ``lost`` or ``unstable`` for :class:`~pastex.errors.LammpsUnstable`,
            ``pressure`` for :class:`~pastex.errors.PressureDiverged`, at the
            step LAMMPS had reached.
        """
        n0 = self._lammps_step()
        try:
            yield
        except (LammpsUnstable, PressureDiverged) as exc:
            n1 = self._lammps_step()
            done = n1 - n0 if n0 is not None and n1 is not None else 0
            at_step, at_time = int(step) + done, float(time) + done * self.dt
            reason = str(exc)
            if isinstance(exc, PressureDiverged):
                kind = "pressure"
            else:
                kind = exc.kind
                reason = f"LAMMPS stopped the run as unstable ({exc.lammps_message})"
            raise self.trip(kind, at_step, at_time, reason) from exc

    def _lammps_step(self):
        if self.engine is None or self.engine.lmp is None:
            return None
        try:
            return int(self.engine.lmp.extract_global("ntimestep"))
        except Exception:   # an instance LAMMPS has given up on
            return None
