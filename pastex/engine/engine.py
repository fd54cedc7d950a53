"""The particle engine: one LAMMPS instance behind a small interface.

Scenes (rheometer, die) and, later, the pore-pressure coupler talk to a
:class:`ParticleEngine` through a few methods (set up the force field, run
steps, read stresses and particle arrays), so each part can be tested alone.

Stress convention (DESIGN section 2): per region of volume V, summed once per
pair, ``sigma = -(1/V) sum_{i<j} r_ij (x) F_ij`` with ``r_ij = x_i - x_j`` and
``F_ij`` the force on i from j: tension positive, particle pressure
``P = -tr(sigma)/3 > 0`` under compression. LAMMPS's pressure tensor is
``+(1/V) sum r_ij F_ij``, so ``sigma = -P_lammps``.
"""

from __future__ import annotations

import threading
import weakref

import numpy as np

from pastex.engine.forcefield import (COHESION_PAIR_STYLE, PLUGIN_KINDS, PLUGIN_PAIR_STYLE,
                                      ContactModel, LubricationModel, pair_commands)
from pastex.engine.lmp import new_lammps
from pastex.errors import LammpsUnstable, RunFailed

# LAMMPS pressure vector order: pxx, pyy, pzz, pxy, pxz, pyz
_VOIGT = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))

#: stress parts reported apart, with the LAMMPS compute behind each
STRESS_PARTS = ("contact", "hydrodynamic", "kinetic", "pair_total")

#: every engine not yet closed, for :func:`stop_runs`
_LIVE: weakref.WeakSet = weakref.WeakSet()


def stop_runs() -> int:
    """End the LAMMPS run under way in every open engine at its next step.

    Safe to call from any thread while the main thread is inside a LAMMPS
    ``run`` (LAMMPS's ``lammps_force_timeout``: the run stops cleanly, as at
    a wall-time limit); every later run of those engines stops at once, so
    a signal handler's KeyboardInterrupt reaches Python within a step. The
    CLI calls it when SIGTERM or SIGINT arrives.

    Returns
    -------
    int
        How many engines were told to stop.
    """
    n = 0
    for engine in list(_LIVE):
        n += engine.stop_run()
    return n


def merge_cohesion(parts: dict) -> dict:
    """The stress parts with a ``cohesion`` part, if any, added into ``contact``.

    The pull-off forces of a cohesive contact act between touching (or
    nearly touching) surfaces: they are part of the contact stress, though
    LAMMPS computes them in a pair style of their own.
    """
    if "cohesion" not in parts:
        return parts
    out = dict(parts)
    out["contact"] = out["contact"] + out.pop("cohesion")
    return out


def voigt_to_tensor(p6) -> np.ndarray:
    """LAMMPS pressure vector (6,) -> symmetric stress tensor sigma = -P (3, 3)."""
    s = np.empty((3, 3))
    for k, (a, b) in enumerate(_VOIGT):
        s[a, b] = s[b, a] = -p6[k]
    return s


class ParticleEngine:
    """A LAMMPS instance with pastex's force field and stress computes.

    Parameters
    ----------
    log : path or None
        LAMMPS log file.
    screen : bool
        Echo LAMMPS output.
    """

    def __init__(self, log=None, screen=False):
        from pastex import parallel

        #: the MPI communicator of a run on several ranks (None on one)
        self.comm = parallel.world()
        self.nprocs = 1 if self.comm is None else self.comm.Get_size()
        self.lmp = new_lammps(log=log, screen=screen, comm=self.comm)
        #: held while the instance is closed or told to stop from another thread
        self._lock = threading.Lock()
        _LIVE.add(self)
        self._stress_ready = False
        self.cohesive = False
        self.lubrication: LubricationModel | None = None
        self.commands([
            "units lj",
            "atom_style sphere",
            "atom_modify map array",
            "comm_modify vel yes",
            "newton on",
        ])

    # -- commands ---------------------------------------------------------
    def command(self, cmd: str) -> None:
        """Issue one LAMMPS command; LAMMPS errors become RunFailed."""
        try:
            self.lmp.command(cmd)
        except Exception as exc:  # LAMMPS raises a generic Exception
            msg = str(exc)
            if "Lost atoms" in msg or "Out of range atoms" in msg or "Non-numeric" in msg:
                first = msg.splitlines()[0].strip()
                raise LammpsUnstable(
                    f"the run became unstable ({first}): lower "
                    "time.dt or time.lubrication_safety, or check the rate (reduced "
                    "shear rate << 1e-3)", lammps_message=first.removeprefix("ERROR: "),
                    kind=("lost" if "Lost atoms" in msg else
                          "non_finite" if "Non-numeric" in msg else "unstable")) from exc
            raise RunFailed(f"LAMMPS rejected {cmd!r}: {msg}") from exc

    def commands(self, cmds) -> None:
        """Issue several LAMMPS commands in order."""
        for c in cmds:
            self.command(c)

    def close(self) -> None:
        """Release the LAMMPS instance."""
        with self._lock:
            if self.lmp is not None:
                self.lmp.close()
                self.lmp = None
        _LIVE.discard(self)

    def stop_run(self) -> bool:
        """Make the run under way (and every later one) end at its next step.

        Callable from another thread (see :func:`stop_runs`); False when the
        instance is closed.
        """
        with self._lock:
            if self.lmp is None:
                return False
            self.lmp.force_timeout()
            return True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- force field -------------------------------------------------------
    def set_force_field(self, contact: ContactModel, lubrication: LubricationModel,
                        type_diameters: dict[int, float], wall_types=()) -> None:
        """Define (or redefine) the pair interactions and the stress computes."""
        if lubrication.kind in PLUGIN_KINDS or contact.needs_plugin:
            from pastex.engine import plugin

            self.commands(plugin.load_commands())
        self.commands(pair_commands(contact, lubrication, type_diameters, wall_types))
        self.lubrication = lubrication
        self.contact_style = contact.pair_style(tuple(wall_types))
        self._define_stress_computes(lubrication.kind, contact.cohesive)

    def _define_stress_computes(self, kind: str, cohesive: bool = False) -> None:
        if self._stress_ready:
            self.commands(["uncompute pastex_pc", "uncompute pastex_ph",
                           "uncompute pastex_pp"])
            if self.cohesive:
                self.command("uncompute pastex_pcoh")
        self.cohesive = cohesive
        if cohesive:
            # a part of its own; stress() and the scenes count it as contact
            self.command(f"compute pastex_pcoh all pressure NULL pair/hybrid {COHESION_PAIR_STYLE}")
        # the contacts are one sub-style of a hybrid when lubrication or cohesion is overlaid
        hybrid = kind != "none" or cohesive
        contact = f"pair/hybrid {self.contact_style}" if hybrid else "pair"
        self.command(f"compute pastex_pc all pressure NULL {contact}")
        if kind == "none":
            # no hydrodynamic part: a zero-valued stand-in keeps one code path
            self.command("compute pastex_ph all pressure NULL fix")
        else:
            sub = {"lammps_poly": "lubricate/poly"}.get(kind, PLUGIN_PAIR_STYLE)
            self.command(f"compute pastex_ph all pressure NULL pair/hybrid {sub}")
        self.command("compute pastex_pp all pressure NULL pair")
        if not self._stress_ready:
            # kinetic (velocity-fluctuation) stress about the streaming profile
            self.command("compute pastex_tdef all temp/deform")
            self.command("compute pastex_pk all pressure pastex_tdef ke")
        self._stress_ready = True

    def stress_computes(self) -> dict[str, str]:
        """LAMMPS compute IDs of each stress part (pressure-vector computes).

        With a cohesive contact there is a ``cohesion`` part, the pull-off
        forces, which the contact stress of a scene includes (see
        :func:`merge_cohesion`).
        """
        out = {"contact": "pastex_pc", "hydrodynamic": "pastex_ph",
               "kinetic": "pastex_pk", "pair_total": "pastex_pp"}
        if self.cohesive:
            out["cohesion"] = "pastex_pcoh"
        return out

    def stress(self) -> dict[str, np.ndarray]:
        """Current whole-box stress tensors sigma (3, 3) [force/length^2] by part,
        the cohesion counted in ``contact``."""
        from lammps import LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR

        out = {}
        for part, cid in self.stress_computes().items():
            vec = self.lmp.numpy.extract_compute(cid, LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR)
            out[part] = voigt_to_tensor(np.array(vec, dtype=float))
        return merge_cohesion(out)

    # -- running and state -------------------------------------------------
    def run(self, steps: int, setup: bool = True) -> None:
        """Advance ``steps`` steps (``setup=False`` skips LAMMPS's re-setup).

        LAMMPS's timing breakdown after the run is left out (``post no``; it
        prints one line of loop time): a scene runs in many short runs, and
        the breakdown of each would fill the log.
        """
        if steps <= 0:
            return
        self.command(f"run {int(steps)}" + ("" if setup else " pre no") + " post no")

    def squeeze_solver(self, fix_id: str, lubrication) -> dict:
        """The implicit squeeze's solver figures for a summary (fix ``fix_id``).

        Returns
        -------
        dict
            ``lubrication_squeeze`` ("explicit" or "implicit"),
            ``squeeze_iterations_per_step`` (conjugate-gradient iterations per
            solve over the run [-], None when explicit) and
            ``squeeze_solves_at_maxiter`` (solves that stopped at the
            iteration limit [-], None when explicit).
        """
        kind = lubrication.squeeze
        out = {"lubrication_squeeze": kind, "squeeze_iterations_per_step": None,
               "squeeze_solves_at_maxiter": None}
        if kind == "implicit":
            out["squeeze_iterations_per_step"] = float(
                self.lmp.numpy.extract_fix(fix_id, 0, 1, 3))
            out["squeeze_solves_at_maxiter"] = int(self.lmp.numpy.extract_fix(fix_id, 0, 1, 2))
        return out

    @property
    def natoms(self) -> int:
        """Number of particles in the simulation."""
        return int(self.lmp.get_natoms())

    def box(self):
        """(lo (3,), hi (3,), xy, xz, yz) of the simulation box [length]."""
        boxlo, boxhi, xy, yz, xz, _, _ = self.lmp.extract_box()
        return np.array(boxlo), np.array(boxhi), xy, xz, yz

    def volume(self) -> float:
        """Box volume [length^3]."""
        lo, hi, *_ = self.box()
        return float(np.prod(hi - lo))

    def atoms(self, *names: str) -> dict[str, np.ndarray]:
        """Copies of per-atom arrays (``x``, ``v``, ``omega``, ``radius``, ``type``, ``id``...).

        On one rank in LAMMPS's local order; on several, every rank's atoms
        on every rank, in ascending ID (:mod:`pastex.parallel`). Arrays of
        one call, and of calls with no run between them, are in one order.
        """
        n = self.lmp.extract_setting("nlocal")
        out = {}
        for name in names:
            arr = self.lmp.numpy.extract_atom(name)
            out[name] = np.array(arr[:n], copy=True)
        if self.comm is None:
            return out
        return self._gathered(out)

    def _gathered(self, local: dict) -> dict:
        from pastex.parallel import gather_rows

        n = self.lmp.extract_setting("nlocal")
        ids = np.array(self.lmp.numpy.extract_atom("id")[:n], copy=True)
        out = gather_rows(self.comm, ids, {k: v for k, v in local.items() if k != "id"})
        return {k: out[k] for k in local}     # "id" too, if asked for

    def fix_atoms(self, fix_id: str) -> np.ndarray:
        """A fix's per-atom array (rows in the order of :meth:`atoms`), a copy."""
        from lammps import LMP_STYLE_ATOM, LMP_TYPE_ARRAY

        n = self.lmp.extract_setting("nlocal")
        arr = self.lmp.numpy.extract_fix(fix_id, LMP_STYLE_ATOM, LMP_TYPE_ARRAY)
        local = np.array(arr[:n], copy=True)
        if self.comm is None:
            return local
        return self._gathered({"rows": local})["rows"]

    def _local_rows(self, ids):
        """(rows of this rank's atoms, rows of ``ids``) for the atoms both hold."""
        from pastex.parallel import rows_for

        n = self.lmp.extract_setting("nlocal")
        return rows_for(np.asarray(self.lmp.numpy.extract_atom("id")[:n]), ids)

    def set_atoms(self, name: str, ids, values) -> None:
        """Write ``values`` into the per-atom array ``name`` of the atoms ``ids``.

        Each rank writes the atoms it owns; atoms not in ``ids`` keep theirs.
        """
        mine, rows = self._local_rows(ids)
        arr = self.lmp.numpy.extract_atom(name)
        arr[mine] = np.asarray(values)[rows]

    def set_external_force(self, fix_id: str, ids, force) -> None:
        """The ``fix external pf/array`` force of the atoms ``ids`` [force], zero elsewhere.

        ``force`` has one row per ID and 1-3 columns (x, y, z; missing ones 0).
        """
        f = self.lmp.numpy.fix_external_get_force(fix_id)
        f[:] = 0.0
        if ids is None or len(ids) == 0:
            return
        force = np.asarray(force)
        mine, rows = self._local_rows(ids)
        f[mine, :force.shape[1]] = force[rows]

    def external_force(self, fix_id: str):
        """(ids, force (n, 3)) of the ``fix external pf/array`` array, every rank's atoms."""
        n = self.lmp.extract_setting("nlocal")
        f = np.array(self.lmp.numpy.fix_external_get_force(fix_id)[:n], copy=True)
        a = {"id": np.array(self.lmp.numpy.extract_atom("id")[:n], copy=True), "f": f}
        if self.comm is not None:
            a = self._gathered(a)
        return a["id"], a["f"]

    def sum_over_ranks(self, value: float) -> float:
        """A per-rank count or sum (a pair style's contact counters) over every rank."""
        if self.comm is None:
            return value
        return self.comm.allreduce(value)

    def max_overlap(self) -> float:
        """Largest particle overlap [length] (0 if none); orthogonal periodic boxes."""
        lo, hi, xy, xz, yz = self.box()
        if abs(xy) + abs(xz) + abs(yz) > 0:
            raise RunFailed("max_overlap needs an orthogonal box (tilt is nonzero)")
        a = self.atoms("x", "radius")
        return max_overlap(a["x"] - lo, a["radius"], hi - lo)


def max_overlap(x: np.ndarray, radius: np.ndarray, box: np.ndarray) -> float:
    """Largest overlap ``a_i + a_j - r_ij`` over pairs in a periodic box [length].

    Parameters
    ----------
    x : (N, 3) array
        Positions inside [0, box) [length].
    radius : (N,) array
        Radii [length].
    box : (3,) array
        Periodic box lengths [length].
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(np.mod(x, box), boxsize=box)
    pairs = tree.query_pairs(2.0 * radius.max(), output_type="ndarray")
    if len(pairs) == 0:
        return 0.0
    d = x[pairs[:, 0]] - x[pairs[:, 1]]
    d -= box * np.round(d / box)
    overlap = radius[pairs[:, 0]] + radius[pairs[:, 1]] - np.linalg.norm(d, axis=1)
    return float(max(0.0, overlap.max()))
