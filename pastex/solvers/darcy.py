"""Darcy pore-pressure solver on a meshed extruder domain (DESIGN section 4).

Equation, per unit mixture volume (seed-independent, DESIGN section 4)::

    S dp/dt - div( k(phi)/mu grad p ) = s + s_p p

* p       pore pressure [pressure]
* S       storage, (1 - phi)/K_f for a compressible fluid [1/pressure]; 0 for
          an incompressible one (then every call is a steady elliptic solve)
* k(phi)  permeability [length^2] from a pluggable model, clamped to k_range
* mu      fluid (Darcy) viscosity [pressure time]
* s       source = -div u_s [1/time]: positive where the solid converges
          (compaction squeezes fluid out), negative where it dilates
* s_p     optional implicit source slope d s / d p [1/(pressure time)], <= 0:
          the linearised response of the skeleton to the pore pressure (an
          elastic skeleton of oedometric modulus E_oed stepped with dt gives
          s_p = -1/(E_oed dt)); it lets a caller treat that coupling
          implicitly while the fluid stays incompressible.

The Darcy flux is q = -(k/mu) grad p [length/time]; boundary flows are
volume flows [length^3/time]. A planar mesh is a slab of unit depth: face
"areas" are edge lengths x 1 and cell "volumes" are areas x 1.

Discretisation: cell-centred finite volumes with two-point fluxes on the FiPy
mesh geometry, T_f = A_f / (mu (d_1/k_1 + d_2/k_2)) (the harmonic face
average of k weighted by the cell-to-face normal distances d_i), fixed
pressures imposed at the face (distance d_1), implicit (backward) Euler in
time. Second order in p on orthogonal (rectangular, smoothly graded) meshes.

Linear algebra: the matrix is assembled directly from the FiPy mesh geometry
into a fixed CSR pattern (no Python loop over cells or faces). It is
symmetric positive definite and solved by conjugate gradients preconditioned
with the factorisation (SuperLU, up to 4e5 cells) or the algebraic multigrid
hierarchy (pyamg Ruge-Stuben, above) of an *earlier* matrix: while k
changes slowly from call to call the old preconditioner stays good, and it is
rebuilt when the extra iterations it has cost since its construction exceed
its construction time. Measured in ``benchmarks/darcy_speed.py`` (see
``docs/darcy.md``): this beats FiPy's default solve by about 5x at 1e5 cells.
``linear_solver="fipy"`` runs the same problem through FiPy's own terms and
default solver (reference and cross-check).
"""

import time
import warnings

import meshio
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

from pastex.errors import InputError, PressureDiverged, RunFailed
from pastex.parallel import agree
from pastex.solvers.fipy_mesh import to_fipy_mesh
from pastex.solvers.permeability import ConstantPermeability, KozenyCarman

__all__ = ["DarcySolver", "FixedPressure", "SeepageFace", "NoFlux", "PrescribedFlux",
           "PermeabilityClampWarning", "MeshConsistencyWarning", "KozenyCarman",
           "ConstantPermeability"]

#: Name under which the edge of the active region (the ram face) is reported.
RAM = "ram"

# Up to this many unknowns a sparse LU factorisation of an earlier matrix is
# the preconditioner (exact while k is unchanged, ~7 CG iterations after a
# 5% change of k); above it AMG. Measured per call, LU-PCG beats AMG-PCG at
# 1e4, 1e5 and 3e5 cells (441 vs 555 ms at 3e5), but its factors grow as
# N log N (69 MB at 1e5, 248 MB at 3e5 cells) and its factorisation as
# N^1.5: the switch bounds memory (docs/darcy.md).
_LU_MAX_CELLS = 400000
#: below this many unknowns a fresh factorisation per call (tens of
#: microseconds: ``linear_solver="lu"``) beats CG preconditioned with an old
#: one; couplers with a few hundred pressure cells solve twice per step
DIRECT_MAX_CELLS = 3000
#: ``linear_solver="lu"`` uses a banded Cholesky factorisation while
#: n (bandwidth + 1)^2 stays below this (a few milliseconds at most)
_BANDED_MAX_WORK = 4.0e6


_BLAS_LIMITED = False


def band_layout(pattern, max_work=None):
    """Where each CSR entry of a symmetric pattern goes in a lower banded store.

    The Darcy matrices are symmetric positive definite (two-point fluxes, a
    fixed pressure or storage in every piece), so a small one is solved by a
    banded Cholesky factorisation in the reverse Cuthill-McKee order of its
    fixed pattern: for the few hundred cells of a coupler's mesh that costs
    tens of microseconds where a general sparse LU costs hundreds. Returns
    None when the band is too wide for that to pay (n (width + 1)^2 above
    ``max_work``, default ``_BANDED_MAX_WORK``).
    """
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    pattern = sp.csr_matrix(pattern)
    n = pattern.shape[0]
    order = np.asarray(reverse_cuthill_mckee(pattern, symmetric_mode=True))
    rank = np.empty(n, np.int64)
    rank[order] = np.arange(n)
    rows = np.repeat(np.arange(n), np.diff(pattern.indptr))
    r, c = rank[rows], rank[pattern.indices]
    width = int(np.abs(r - c).max()) if len(r) else 0
    if n * (width + 1) ** 2 > (_BANDED_MAX_WORK if max_work is None else max_work):
        return None
    lower = r >= c
    return {"order": order, "width": width, "slots": np.flatnonzero(lower),
            "at": (r[lower] - c[lower], c[lower]), "n": n}


def factor_band(layout, matrix):
    """Banded Cholesky factor on ``layout``'s pattern: ``solve(rhs)``, or None if not SPD."""
    from scipy.linalg import LinAlgError, cho_solve_banded, cholesky_banded

    ab = np.zeros((layout["width"] + 1, layout["n"]))
    ab[layout["at"]] = matrix.data[layout["slots"]]
    try:
        factor = cholesky_banded(ab, lower=True, check_finite=False)
    except LinAlgError:
        return None
    order = layout["order"]

    def solve(rhs):
        out = np.empty(len(order))
        out[order] = cho_solve_banded((factor, True), rhs[order], check_finite=False)
        return out

    return solve


def limit_blas_threads(threads: int = 1) -> None:
    """Pin the BLAS/LAPACK thread pools of this process to ``threads``, once.

    The pressure solve is sparse (CG, SuperLU, AMG): BLAS threads buy it
    nothing, and at the default thread count they fight LAMMPS for the cores
    (measured on 2 cores: 139-463 ms per 1e4-cell solve instead of 13-18 ms).
    pastex pins them itself rather than relying on the user's environment.
    """
    global _BLAS_LIMITED
    if _BLAS_LIMITED:
        return
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:      # declared dependency; keep working without it
        return
    threadpool_limits(limits=threads, user_api="blas")
    _BLAS_LIMITED = True


class PermeabilityClampWarning(UserWarning):
    """k(phi) fell outside ``k_range`` in some cells and was clamped."""


class MeshConsistencyWarning(UserWarning):
    """The mesh is not K-orthogonal: two-point fluxes carry an O(1) error.

    A two-point flux is consistent only where the line joining two cell
    centres is normal to their shared face (rectangles, graded or not).
    Triangles with centroids and skewed quads break this; the error does not
    shrink with refinement (measured in tests/test_darcy_solver.py).
    """


#: largest tolerated angle [rad] between a face normal and the line joining
#: the centres of its two cells
_MAX_NON_ORTHOGONALITY = 1e-3


class FixedPressure:
    """Fixed pore pressure on a boundary (die exit, free surface, drained ram).

    Parameters
    ----------
    pressure : float or callable, optional
        p [pressure]; a callable ``pressure(x, y)`` gets face-centre
        coordinates [length] and returns one value per face. Default 0.
    """

    def __init__(self, pressure=0.0):
        self.pressure = pressure

    def values(self, x, y):
        """Pressure [pressure] at the face centres (x, y)."""
        if callable(self.pressure):
            v = np.broadcast_to(np.asarray(self.pressure(x, y), float),
                                np.shape(x))
        else:
            v = np.full(np.shape(x), float(self.pressure))
        if not np.all(np.isfinite(v)):
            raise InputError("FixedPressure: pressure is not finite")
        return v

    def __repr__(self):
        return f"FixedPressure({self.pressure!r})"


class NoFlux:
    """Impermeable boundary (walls, an undrained ram): q . n = 0."""

    def __repr__(self):
        return "NoFlux()"


class PrescribedFlux:
    """Prescribed fluid inflow through a boundary (an inlet).

    Give exactly one of the two.

    Parameters
    ----------
    flow_rate : float, optional
        Total inflow [length^3/time] (per unit depth for a planar mesh),
        spread uniformly (by face area) over the boundary's faces.
    flux_density : float or callable, optional
        Inflow per unit area, -q . n [length/time] with n the outward
        normal; a callable ``flux_density(x, y)`` gets face centres.
    """

    def __init__(self, flow_rate=None, flux_density=None):
        if (flow_rate is None) == (flux_density is None):
            raise InputError("PrescribedFlux: give exactly one of flow_rate "
                             "and flux_density")
        self.flow_rate = flow_rate
        self.flux_density = flux_density

    def values(self, x, y, areas):
        """Inflow density [length/time] at faces with centres (x, y)."""
        if self.flow_rate is not None:
            v = np.full(np.shape(x), float(self.flow_rate) / np.sum(areas))
        elif callable(self.flux_density):
            v = np.broadcast_to(np.asarray(self.flux_density(x, y), float),
                                np.shape(x))
        else:
            v = np.full(np.shape(x), float(self.flux_density))
        if not np.all(np.isfinite(v)):
            raise InputError("PrescribedFlux: flux is not finite")
        return v

    def __repr__(self):
        if self.flow_rate is not None:
            return f"PrescribedFlux(flow_rate={self.flow_rate!r})"
        return f"PrescribedFlux(flux_density={self.flux_density!r})"


class SeepageFace(FixedPressure):
    """A free surface to air: fluid seeps out at ``pressure``, none is drawn in.

    The Signorini condition of a seepage face: on each face either the pore
    pressure equals ``pressure`` and fluid flows out, or no fluid crosses
    and the pressure inside is at or below it (menisci in the surface hold
    the suction). The solve finds which faces are which (an active set: a
    face is open while the pressure of its cell is above ``pressure``). A
    die exit into air is one; a :class:`FixedPressure` exit is a reservoir
    that also feeds fluid back into a paste in suction.

    Parameters
    ----------
    pressure : float or callable, optional
        p [pressure] of the surroundings (gauge); as in :class:`FixedPressure`.
    """

    def __repr__(self):
        return f"SeepageFace({self.pressure!r})"


_CONDITIONS = (FixedPressure, NoFlux, PrescribedFlux)
#: rounds of the seepage faces' active set per solve (it settles in 1-3)
_SEEPAGE_ROUNDS = 12
_NOFLUX, _FIXED, _FLUX = 0, 1, 2


class DarcySolver:
    """Pore pressure of the fluid in a deforming particle skeleton.

    Each call of :meth:`solve` (from a coupler, every coupling step):
    volume fraction -> k(phi), clamped -> face transmissibilities -> matrix
    (fixed sparsity) -> preconditioned CG -> cell pressure; outputs
    (:meth:`gradient`, :meth:`gradient_at`, :meth:`face_flux`,
    :meth:`boundary_flow`, :meth:`write`) then refer to that solution.

    Parameters
    ----------
    mesh : meshio.Mesh
        Planar quad and/or triangle mesh with boundary names as ``cell_sets``
        of a ``line`` block (the convention of
        :mod:`pastex.geometries.die_mesh`).
    viscosity : float
        Fluid viscosity mu [pressure time].
    permeability : callable, optional
        Permeability model ``k(phi)`` [length^2]; default
        ``KozenyCarman(1.0)``.
    storage : float or array, optional
        S [1/pressure], per cell or uniform; 0 (default) for an
        incompressible fluid.
    boundaries : dict of str -> condition, optional
        Boundary name -> :class:`FixedPressure`, :class:`NoFlux` or
        :class:`PrescribedFlux`. Default ``{"outlet": FixedPressure(0.0)}``.
        Exterior faces not named here are no-flux. Sets given here must not
        overlap.
    k_range : (float, float), optional
        Clamp k into [kmin, kmax] [length^2]; default the model's
        ``default_range``. A :class:`PermeabilityClampWarning` is issued when
        it triggers.
    initial_pressure : float or array, optional
        p at t = 0 [pressure], used by the first time step when S > 0.
    linear_solver : {"auto", "direct", "amg", "lu", "fipy"}, optional
        "auto": LU-preconditioned CG up to 4e5 cells, AMG above; "lu": a
        fresh factorisation every call, banded Cholesky where the band is
        narrow, else sparse LU (small meshes);
        "fipy": FiPy's terms and default solver (reference, slower).
    rtol : float, optional
        Relative residual of the iterative solve, ||b - A p|| / ||b||.

    Raises
    ------
    InputError
        Unknown boundary names, bad parameters (the message names them).
    """

    def __init__(self, mesh, viscosity, permeability=None, storage=0.0,
                 boundaries=None, k_range=None, initial_pressure=0.0,
                 linear_solver="auto", rtol=1e-10):
        if not (np.isfinite(viscosity) and viscosity > 0):
            raise InputError(f"viscosity must be positive, got {viscosity!r}")
        self.viscosity = float(viscosity)
        self.permeability = (KozenyCarman(1.0) if permeability is None
                             else permeability)
        if not callable(self.permeability):
            raise InputError(f"permeability must be a model k(phi), got "
                             f"{self.permeability!r}")
        if linear_solver not in ("auto", "direct", "amg", "fipy", "lu"):
            raise InputError(f"linear_solver must be auto, direct, amg, lu or "
                             f"fipy, got {linear_solver!r}")
        self.linear_solver = linear_solver
        self.rtol = float(rtol)
        limit_blas_threads()

        self.mesh = mesh
        self._fipy = to_fipy_mesh(mesh)
        fm = self._fipy.mesh
        n = self.n_cells = fm.numberOfCells
        self.cell_centers = np.asarray(fm.cellCenters).T.copy()
        self.cell_volumes = np.asarray(fm.cellVolumes, dtype=float).copy()
        self.face_centers = np.asarray(fm.faceCenters).T.copy()
        #: Unit face normals (from the first to the second cell of the face;
        #: outward on the boundary), shape (n_faces, 2).
        self.face_normals = np.ma.getdata(fm.faceNormals).T.copy()
        self.face_areas = np.asarray(fm._faceAreas, dtype=float).copy()
        fcid = fm.faceCellIDs
        self._c1 = np.asarray(fcid.data[0], dtype=np.int64)
        mask2 = np.ma.getmaskarray(fcid)[1]
        self._c2 = np.where(mask2, -1, fcid.data[1]).astype(np.int64)
        self._interior = np.flatnonzero(~mask2)
        self._exterior = np.flatnonzero(mask2)
        c1, c2 = self._c1, self._c2
        nrm = self.face_normals
        # Normal cell-to-face distances: the two-point flux is consistent for
        # orthogonal meshes, and these keep it exact for graded rectangles.
        self._d1 = np.abs(np.einsum("ij,ij->i", nrm, self.face_centers
                                    - self.cell_centers[c1]))
        self._d2 = np.zeros_like(self._d1)
        fi = self._interior
        self._d2[fi] = np.abs(np.einsum("ij,ij->i", nrm[fi],
                                        self.cell_centers[c2[fi]]
                                        - self.face_centers[fi]))
        if np.any(self._d1 <= 0) or np.any(self._d2[fi] <= 0):
            raise InputError("mesh has a cell centre on one of its faces; "
                             "cells are degenerate")
        link = self.cell_centers[c2[fi]] - self.cell_centers[c1[fi]]
        cos = np.abs(np.einsum("ij,ij->i", link, nrm[fi])) / np.linalg.norm(link, axis=1)
        #: largest angle [rad] between a face normal and its centre link
        self.non_orthogonality = (float(np.arccos(np.clip(cos.min(), -1.0, 1.0)))
                                  if len(fi) else 0.0)
        if self.non_orthogonality > _MAX_NON_ORTHOGONALITY:
            warnings.warn(
                f"mesh is not orthogonal (largest angle between a face normal and "
                f"the line joining its cell centres: "
                f"{np.degrees(self.non_orthogonality):.2g} degrees): two-point "
                f"fluxes are inconsistent there and the error does not shrink "
                f"with refinement; use rectangles (graded if needed)",
                MeshConsistencyWarning, stacklevel=2)

        self.boundary_faces = dict(self._fipy.boundaries)
        #: incremented whenever the active region or the boundary kinds change
        self.domain_version = 0
        self._setup_boundaries({"outlet": FixedPressure(0.0)}
                               if boundaries is None else boundaries)

        s = np.broadcast_to(np.asarray(storage, dtype=float), (n,)).copy()
        if not np.all(np.isfinite(s)) or np.any(s < 0):
            raise InputError("storage must be finite and >= 0 [1/pressure]")
        self.storage = s

        kr = self.permeability.default_range if k_range is None else k_range
        kmin, kmax = (float(kr[0]), float(kr[1]))
        if not (0 <= kmin < kmax):
            raise InputError(f"k_range must satisfy 0 <= kmin < kmax, got "
                             f"{k_range!r}")
        self.k_range = (kmin, kmax)

        p0 = np.broadcast_to(np.asarray(initial_pressure, float), (n,))
        if not np.all(np.isfinite(p0)):
            raise InputError("initial_pressure is not finite")
        self.pressure = p0.copy()
        self.time = 0.0

        # Fixed CSR pattern: off-diagonals (c1, c2), (c2, c1) of interior
        # faces, then the diagonal; `_perm` maps that list to CSR order.
        rows = np.concatenate([c1[fi], c2[fi], np.arange(n)])
        cols = np.concatenate([c2[fi], c1[fi], np.arange(n)])
        order = sp.csr_matrix((np.arange(1, len(rows) + 1, dtype=float),
                               (rows, cols)), shape=(n, n))
        self._perm = order.data.astype(np.int64) - 1
        self._indices = order.indices.copy()
        self._indptr = order.indptr.copy()
        if len(self._perm) != len(rows):
            raise InputError("mesh has two faces between the same two cells")
        self._band = band_layout(order)

        self._tree = None
        self._loc = None
        self._precond = None
        self.active = None
        self._solution = None
        self.set_active(np.ones(n, dtype=bool))
        self.stats = {"solves": 0, "iterations": 0, "rebuilds": 0}
        self.n_clamped = 0
        self._clamp_warned = False

    # ------------------------------------------------------------------ setup
    def _setup_boundaries(self, boundaries):
        """Per-exterior-face condition kind and values."""
        self._anchored_ok = False
        self.domain_version += 1
        names = sorted(self.boundary_faces)
        listing = ", ".join(names) if names else "(none)"
        nf = len(self.face_areas)
        self._kind = np.full(nf, _NOFLUX, dtype=np.int8)
        #: faces of SeepageFace boundaries (open: _FIXED, closed: _NOFLUX)
        self._seepage = np.zeros(nf, bool)
        #: the last solve kept a seepage face open only to anchor the pressure
        self.seepage_forced = False
        self._p_b = np.zeros(nf)
        self._g_b = np.zeros(nf)
        owner = np.full(nf, -1, dtype=np.int64)
        self.boundaries = dict(boundaries)
        for index, (name, cond) in enumerate(self.boundaries.items()):
            if name not in self.boundary_faces:
                raise InputError(f"boundary {name!r} not found in mesh; "
                                 f"named boundaries: {listing}")
            if not isinstance(cond, _CONDITIONS):
                raise InputError(f"boundary {name!r}: condition must be "
                                 f"FixedPressure, NoFlux or PrescribedFlux, "
                                 f"got {cond!r}")
            faces = self.boundary_faces[name]
            taken = owner[faces]
            if np.any(taken >= 0):
                other = list(self.boundaries)[int(taken[taken >= 0][0])]
                raise InputError(f"boundaries {other!r} and {name!r} share "
                                 f"faces; give each face one condition")
            owner[faces] = index
            x, y = self.face_centers[faces].T
            if isinstance(cond, FixedPressure):
                self._kind[faces] = _FIXED
                self._p_b[faces] = cond.values(x, y)
                self._seepage[faces] = isinstance(cond, SeepageFace)
            elif isinstance(cond, PrescribedFlux):
                self._kind[faces] = _FLUX
                self._g_b[faces] = cond.values(x, y, self.face_areas[faces])

    def set_active(self, mask, ram=None):
        """Mark cells active; the edge of the active region gets ``ram``.

        Parameters
        ----------
        mask : bool array, shape (n_cells,)
            True for cells that hold paste. Inactive cells (behind an
            advancing ram) are dropped from the system; their pressure is
            reported as 0 and their boundary conditions are ignored.
        ram : condition, optional
            Condition on interior faces between active and inactive cells,
            reported as boundary ``"ram"``: :class:`NoFlux` (default,
            impermeable ram), :class:`FixedPressure` (drained ram) or
            :class:`PrescribedFlux`.
        """
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.n_cells,):
            raise InputError(f"active mask must have one entry per cell "
                             f"({self.n_cells}), got shape {mask.shape}")
        if not mask.any():
            raise InputError("active mask leaves no active cell")
        ram = NoFlux() if ram is None else ram
        if not isinstance(ram, _CONDITIONS):
            raise InputError(f"ram condition must be FixedPressure, NoFlux or "
                             f"PrescribedFlux, got {ram!r}")
        if (getattr(self, "active", None) is not None
                and np.array_equal(mask, self.active)
                and repr(ram) == repr(self.ram)):
            # A coupler calls this every step: keep the preconditioner when
            # the ram has not crossed a cell centre.
            return
        fi = self._interior
        a1, a2 = mask[self._c1[fi]], mask[self._c2[fi]]
        edge = a1 != a2
        self.active = mask
        self.ram = ram
        self._ram_faces = fi[edge]
        # The active cell of each ram face, its distance to the face, and the
        # sign turning the face normal into the active region's outward one.
        first = a1[edge]
        self._ram_cell = np.where(first, self._c1[self._ram_faces],
                                  self._c2[self._ram_faces])
        self._ram_d = np.where(first, self._d1[self._ram_faces],
                               self._d2[self._ram_faces])
        self._ram_sign = np.where(first, 1.0, -1.0)
        x, y = self.face_centers[self._ram_faces].T
        self._ram_kind = _NOFLUX
        self._ram_p = np.zeros(len(x))
        self._ram_g = np.zeros(len(x))
        if isinstance(ram, FixedPressure) and len(x):
            self._ram_kind, self._ram_p = _FIXED, ram.values(x, y)
        elif isinstance(ram, PrescribedFlux) and len(x):
            self._ram_kind = _FLUX
            self._ram_g = ram.values(x, y, self.face_areas[self._ram_faces])
        # Faces with both cells active, and their position among the
        # interior faces (the CSR pattern's order).
        self._both_pos = np.flatnonzero(a1 & a2)
        self._both_faces = fi[self._both_pos]
        ext = self._exterior
        self._ext_active = ext[mask[self._c1[ext]]]
        self._face_sets()
        # Changing the domain changes the matrix structure: new
        # preconditioner; outputs of the last solve refer to the old domain.
        self._precond = None
        self._solution = None
        self._pieces = None
        self._anchored_ok = False
        self.domain_version += 1
        self.pressure = np.where(mask, self.pressure, 0.0)

    def _face_sets(self):
        """Active exterior faces by kind (after the domain or a seepage face changed)."""
        kinds = self._kind[self._ext_active]
        self._fixed_faces = self._ext_active[kinds == _FIXED]
        self._flux_faces = self._ext_active[kinds == _FLUX]

    def _update_seepage(self, pressure, transient=False, source_slope=None) -> bool:
        """Open the seepage faces whose cell is above the outside pressure, close the rest.

        Returns whether any face changed. An open face with its cell below
        the outside pressure would draw fluid in; a closed one with its cell
        above would hold fluid back at a pressure the surface cannot sustain.
        If every face of a piece without another anchor would close, the
        one nearest to opening stays open and :attr:`seepage_forced` is set:
        the pressure of an undrained piece with no storage is otherwise
        undefined, and that face feeds it the fluid it draws (the coupler
        counts it as ``seepage_fallback_inflow``).
        """
        faces = self._seepage_faces()
        if not len(faces):
            return False
        excess = pressure[self._c1[faces]] - self._p_b[faces]
        want = np.where(excess > 0.0, _FIXED, _NOFLUX).astype(np.int8)
        old = self._kind[faces].copy()
        self._kind[faces] = want
        self._face_sets()
        self.seepage_forced = False
        if not transient and not self._anchors_every_piece(source_slope):
            want[int(np.argmax(excess))] = _FIXED
            self.seepage_forced = True
        self._kind[faces] = old
        return self._set_seepage_kinds(faces, want)

    def _loose_pieces(self, source_slope=None):
        """Labels of the active region's pieces and those with no fixed pressure.

        A piece is anchored by a fixed-pressure face, a drained ram face or a
        cell with a negative source slope (a pinned cell).
        """
        count, label = self._components()
        anchored = np.zeros(count, bool)
        anchored[label[self._c1[self._fixed_faces]]] = True
        if self._ram_kind == _FIXED and len(self._ram_faces):
            anchored[label[self._ram_cell]] = True
        if source_slope is not None:
            anchored[label[self.active & (source_slope < 0)]] = True
        piece = np.unique(label[self.active])
        return label, piece[~anchored[piece]]

    def _anchors_every_piece(self, source_slope=None) -> bool:
        return len(self._loose_pieces(source_slope)[1]) == 0

    def _seepage_faces(self):
        """Active seepage faces (face indices), open or closed."""
        return self._ext_active[self._seepage[self._ext_active]]

    def _set_seepage_kinds(self, faces, kinds) -> bool:
        """Open (_FIXED) or close (_NOFLUX) seepage faces; whether any changed.

        A change alters the matrix: the anchoring check, the preconditioner
        and the domain version (the coupler's cached operators) are renewed.
        """
        changed = not np.array_equal(self._kind[faces], kinds)
        self._kind[faces] = kinds
        self._face_sets()
        if changed:
            self._anchored_ok = False
            self._precond = None
            self.domain_version += 1
        return changed

    def holds_pressure(self, faces):
        """Whether exterior ``faces`` put their fixed pressure on the solid.

        Fixed-pressure faces, and seepage faces open or closed (a closed
        one's menisci hold the suction inside against the pressure outside).
        """
        return (self._kind[faces] == _FIXED) | self._seepage[faces]

    @property
    def seepage_open(self):
        """Seepage faces (face indices) open to outflow at the last solve."""
        faces = self._seepage_faces()
        return faces[self._kind[faces] == _FIXED]

    def set_ram_distance(self, distance):
        """Distance [length] from each ram cell's centre to the real ram face.

        :meth:`set_active` puts the ram condition on the mesh faces between
        active and inactive cells; a ram or piston moving through the fixed
        mesh lies somewhere between them. A drained ram's two-point
        transmissibility then uses this distance (floored at 1e-3 of the
        half cell), so the fluid drains at the face where it really is.
        """
        d = np.broadcast_to(np.asarray(distance, float), (len(self._ram_faces),))
        if not np.all(np.isfinite(d)) or np.any(d < 0):
            raise InputError("ram distance must be finite and >= 0 [length]")
        geometric = np.where(self._ram_sign > 0, self._d1[self._ram_faces],
                             self._d2[self._ram_faces])
        self._ram_d = np.maximum(d, 1e-3 * geometric)

    def set_ram_position(self, x_ram, ram=None):
        """Deactivate cells whose centre lies behind a ram at x = ``x_ram``.

        Parameters
        ----------
        x_ram : float
            Ram face position along the flow direction x [length]; the ram
            condition sits on the cell faces nearest to it.
        ram : condition, optional
            See :meth:`set_active`.
        """
        self.set_active(self.cell_centers[:, 0] > x_ram, ram=ram)

    # ------------------------------------------------------------ validation
    def _cell_field(self, values, name):
        v = np.asarray(values, dtype=float)
        if v.ndim == 0:
            v = np.full(self.n_cells, float(v))
        if v.shape != (self.n_cells,):
            raise InputError(f"{name} must have one value per cell "
                             f"({self.n_cells}), got shape {v.shape}")
        return v

    def _check_finite(self, v, name):
        bad = ~np.isfinite(v) & self.active
        if bad.any():
            raise InputError(f"{name} has {int(bad.sum())} non-finite "
                             f"value(s), first at cell {int(np.argmax(bad))}")

    def cell_permeability(self, volume_fraction):
        """Clamped permeability [length^2] of each cell.

        Parameters
        ----------
        volume_fraction : float or array
            Solid volume fraction phi per cell, in (0, 1) on active cells.

        Returns
        -------
        numpy.ndarray
            k per cell (1 on inactive cells, which take no part).
        """
        phi = self._cell_field(volume_fraction, "volume_fraction")
        self._check_finite(phi, "volume_fraction")
        out = self.active & ((phi <= 0) | (phi >= 1))
        if out.any():
            i = int(np.argmax(out))
            raise InputError(f"volume_fraction must lie in (0, 1); "
                             f"{int(out.sum())} cell(s) outside, e.g. cell "
                             f"{i} has {phi[i]!r}")
        with np.errstate(all="ignore"):
            k = np.asarray(self.permeability(np.where(self.active, phi, 0.5)),
                           dtype=float)
        k = np.broadcast_to(k, (self.n_cells,))
        bad = self.active & ~(np.isfinite(k) & (k > 0))
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(f"permeability model {self.permeability!r} gave "
                             f"{int(bad.sum())} non-positive or non-finite "
                             f"value(s), e.g. k = {k[i]!r} at cell {i}")
        kmin, kmax = self.k_range
        clamped = self.active & ((k < kmin) | (k > kmax))
        self.n_clamped = int(clamped.sum())
        if self.n_clamped:
            # once per solver: a coupled run evaluates k every coupling step,
            # and a nearly empty cell at the exit repeated it thousands of
            # times; stats["clamped_evaluations"] counts them all
            self.stats["clamped_evaluations"] = self.stats.get("clamped_evaluations", 0) + 1
            if not self._clamp_warned:
                self._clamp_warned = True
                warnings.warn(
                    f"permeability clamped to [{kmin:.3g}, {kmax:.3g}] "
                    f"[length^2] in {self.n_clamped} of {int(self.active.sum())} "
                    f"active cells (volume_fraction {phi[clamped].min():.3g} to "
                    f"{phi[clamped].max():.3g}); warned once, later evaluations are "
                    "counted in stats['clamped_evaluations']", PermeabilityClampWarning,
                    stacklevel=3)
            k = np.clip(k, kmin, kmax)
        return np.where(self.active, k, 1.0)

    # ---------------------------------------------------------------- solve
    def _components(self):
        """Connected pieces of the active region: (count, label per cell)."""
        if self._pieces is None:
            from scipy.sparse.csgraph import connected_components

            fi = self._both_faces
            graph = sp.coo_matrix((np.ones(len(fi)), (self._c1[fi], self._c2[fi])),
                                  shape=(self.n_cells, self.n_cells))
            self._pieces = connected_components(graph, directed=False)
        return self._pieces

    def _check_anchored(self, transient, source_slope):
        """Every connected active piece needs a fixed pressure (or storage).

        Without one the pressure of that piece is defined only up to a
        constant and the solve returns garbage (~1e17) instead of failing.
        """
        if transient:
            return
        plain = not np.any(source_slope < 0)
        if plain and self._anchored_ok:
            return                  # same active region, checked already
        label, loose = self._loose_pieces(source_slope)
        if len(loose):
            cells = np.flatnonzero((label == loose[0]) & self.active)
            x, y = self.cell_centers[cells].mean(axis=0)
            named = [n for n, c in self.boundaries.items() if isinstance(c, FixedPressure)]
            raise InputError(
                f"active region {int(loose[0])} ({len(cells)} cells around x = {x:.4g}, "
                f"y = {y:.4g}; {len(loose)} such region(s) in all) touches no fixed-pressure "
                f"boundary ({', '.join(named) or 'none given'}) and has no storage: its "
                "pressure is defined only up to a constant. Connect it to the die exit, "
                "drain it, or deactivate it")
        self._anchored_ok = plain

    def solve(self, volume_fraction, source=0.0, dt=None, source_slope=None,
              permeability=None):
        """Solve for the pore pressure.

        S = 0: the steady elliptic problem. S > 0: one implicit Euler step
        of size ``dt`` from the current pressure.

        Parameters
        ----------
        volume_fraction : float or array, shape (n_cells,)
            Solid volume fraction phi, in (0, 1) on active cells.
        source : float or array, shape (n_cells,)
            s = -div u_s [1/time] per cell (volume of fluid expelled per unit
            volume and time; positive under compaction).
        dt : float, optional
            Time step [time]; required when S > 0 anywhere.
        source_slope : float or array, optional
            s_p = d s / d p [1/(pressure time)], <= 0, treated implicitly.
        permeability : array, shape (n_cells,), optional
            Per-cell k [length^2] used instead of the model's k(phi) (a
            coupler's effective permeability); positive and finite on active
            cells.

        Returns
        -------
        numpy.ndarray, shape (n_cells,)
            Cell pressure [pressure] (0 in inactive cells).

        Raises
        ------
        InputError
            Bad fields (named), missing dt, or a problem with no fixed
            pressure and no storage (pressure defined up to a constant).
        RunFailed
            The linear solve did not converge or gave non-finite values.
        """
        if permeability is not None:
            k_given = self._cell_field(permeability, "permeability")
            bad = self.active & ~(np.isfinite(k_given) & (k_given > 0))
            if bad.any():
                raise InputError(f"permeability must be positive and finite on active "
                                 f"cells; {int(bad.sum())} cell(s) are not")
            k = np.where(self.active, k_given, 1.0)
        else:
            k = self.cell_permeability(volume_fraction)
        s = self._cell_field(source, "source")
        self._check_finite(s, "source")
        sp_ = (np.zeros(self.n_cells) if source_slope is None
               else self._cell_field(source_slope, "source_slope"))
        self._check_finite(sp_, "source_slope")
        if np.any(sp_[self.active] > 0):
            raise InputError("source_slope must be <= 0 (a destabilising "
                             "positive slope makes the problem ill-posed)")
        transient = bool(np.any(self.storage[self.active] > 0))
        if transient:
            if dt is None or not (np.isfinite(dt) and dt > 0):
                raise InputError(f"dt must be a positive time step when "
                                 f"storage > 0, got {dt!r}")
            s_dt = self.storage / dt
        else:
            s_dt = np.zeros(self.n_cells)

        act = self.active
        if not transient and self._seepage.any() and not self._anchors_every_piece(sp_):
            # the faces closed at the last solve leave nothing to anchor this
            # one (its pinned cells are gone): start from all faces open
            faces = self._seepage_faces()
            self._set_seepage_kinds(faces, np.full(len(faces), _FIXED, np.int8))
        for rounds in range(1, _SEEPAGE_ROUNDS + 1):
            fix, flx = self._fixed_faces, self._flux_faces
            # every connected piece needs a fixed pressure (the whole domain
            # without one is the case of a single piece)
            self._check_anchored(transient, sp_)
            matrix, rhs, parts, p = self._solve_once(k, s, sp_, s_dt, dt, transient)
            # seepage faces: open where the cell is above the outside
            # pressure, closed elsewhere; the last round keeps its faces so
            # that p always belongs to the faces reported
            if rounds == _SEEPAGE_ROUNDS or not self._update_seepage(p, transient, sp_):
                break
        self.stats["seepage_rounds"] = self.stats.get("seepage_rounds", 0) + rounds - 1
        self._p_old = self.pressure
        self.pressure = np.where(act, p, 0.0)
        self._matrix = matrix
        self._solution = dict(k=k, phi=self._cell_field(volume_fraction,
                                                        "volume_fraction"),
                              source=s, source_slope=sp_, s_dt=s_dt,
                              fix=fix, flx=flx, **parts)
        if transient:
            self.time += dt
        self.stats["solves"] += 1
        self._grad = None
        return self.pressure

    def _solve_once(self, k, s, sp_, s_dt, dt, transient):
        """Assemble and solve with the current face kinds: (matrix, rhs, parts, p)."""
        # Overflow (absurd k/mu) shows up as non-finite entries, caught below.
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            matrix, rhs, parts = self._assemble(k, s, sp_, s_dt)
        data = matrix.data
        if not (np.all(np.isfinite(data)) and np.all(np.isfinite(rhs))):
            raise PressureDiverged("Darcy matrix or right-hand side is non-finite "
                                   "(overflow: k/mu too large for the cell sizes); "
                                   "narrow k_range or rescale units")
        try:
            if self.linear_solver == "fipy":
                p = self._solve_fipy(k, s, sp_, dt, transient)
            else:
                p = self._solve_linear(matrix, rhs)
        except (RuntimeError, ArithmeticError) as err:
            if isinstance(err, RunFailed):
                raise
            raise PressureDiverged(f"Darcy linear solve failed: {err}") from err
        if not np.all(np.isfinite(p)):
            raise PressureDiverged("Darcy solve produced non-finite pressures; "
                                   "check k_range, viscosity and dt")
        return matrix, rhs, parts, p

    def _assemble(self, k, source, source_slope, storage_dt, fixed=None):
        """Matrix and right-hand side of one solve (vectorised).

        Two-point transmissibilities: interior faces with both cells active
        get the series resistance of the two half cells (harmonic face
        average of k); fixed-pressure faces the half cell's. Rows of
        inactive cells are the identity with a zero right-hand side.
        ``fixed``: the exterior faces to treat as fixed-pressure faces
        instead of the current ones (e.g. every face that holds pressure on
        the solid, :meth:`holds_pressure`).

        Returns
        -------
        (scipy.sparse.csr_matrix, numpy.ndarray, dict)
            The matrix, the right-hand side, and the transmissibilities
            ``fi``, ``t_int``, ``t_fix``, ``t_ram`` for the flux outputs.
        """
        n, mu, vol = self.n_cells, self.viscosity, self.cell_volumes
        c1, c2 = self._c1, self._c2
        areas = self.face_areas
        fi = self._both_faces
        t_int = areas[fi] / (mu * (self._d1[fi] / k[c1[fi]]
                                   + self._d2[fi] / k[c2[fi]]))
        fix = self._fixed_faces if fixed is None else fixed
        flx = self._flux_faces
        t_fix = areas[fix] * k[c1[fix]] / (mu * self._d1[fix])
        rf, rc = self._ram_faces, self._ram_cell
        if self._ram_kind == _FIXED:
            t_ram = areas[rf] * k[rc] / (mu * self._ram_d)
        else:
            t_ram = np.zeros(len(rf))
        diag = (np.bincount(c1[fi], t_int, n) + np.bincount(c2[fi], t_int, n)
                + np.bincount(c1[fix], t_fix, n) + np.bincount(rc, t_ram, n)
                + vol * (storage_dt - source_slope))
        rhs = (vol * (source + storage_dt * self.pressure)
               + np.bincount(c1[fix], t_fix * self._p_b[fix], n)
               + np.bincount(c1[flx], areas[flx] * self._g_b[flx], n)
               + np.bincount(rc, t_ram * self._ram_p, n))
        if self._ram_kind == _FLUX:
            rhs += np.bincount(rc, areas[rf] * self._ram_g, n)
        diag = np.where(self.active, diag, 1.0)
        rhs = np.where(self.active, rhs, 0.0)
        off = np.zeros(len(self._interior))
        off[self._both_pos] = -t_int
        data = np.concatenate([off, off, diag])[self._perm]
        matrix = sp.csr_matrix((data, self._indices, self._indptr),
                               shape=(n, n))
        return matrix, rhs, {"fi": fi, "t_int": t_int, "t_fix": t_fix,
                             "t_ram": t_ram}

    def factorized(self, matrix):
        """``solve(rhs)`` for a matrix on this solver's pattern, factorised once.

        Banded Cholesky where the pattern allows (:func:`band_layout`), else
        a sparse LU; for several right-hand sides with one matrix (the
        coupler's corrector and its filter).
        """
        if self._band is not None:
            solve = factor_band(self._band, matrix)
            if solve is not None:
                return solve
        lu = spla.splu(matrix.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
        return lu.solve

    def _solve_linear(self, matrix, rhs):
        """CG preconditioned by an earlier matrix's LU or AMG hierarchy."""
        norm_b = np.linalg.norm(rhs)
        if norm_b == 0.0:
            return np.zeros_like(rhs)
        method = self.linear_solver
        if method == "auto":
            method = "direct" if self.n_cells <= _LU_MAX_CELLS else "amg"
        if method == "lu":
            return self.factorized(matrix)(rhs)
        pc = self._precond
        if pc is not None and pc["method"] != method:
            pc = None
        if pc is not None and method == "direct" and np.array_equal(
                pc["data"], matrix.data):
            # Unchanged matrix: the factorisation solves it exactly.
            return pc["lu"].solve(rhs)
        if pc is None or pc["stale"]:
            pc = self._build_preconditioner(matrix, method)
            if method == "direct":
                return pc["lu"].solve(rhs)
        x0 = np.where(self.active, self.pressure, 0.0)
        for attempt in range(2):
            iterations = [0]

            def count(_):
                iterations[0] += 1

            t0 = time.perf_counter()
            p, info = spla.cg(matrix, rhs, x0=x0, rtol=self.rtol,
                              atol=0.0, maxiter=500, M=pc["op"],
                              callback=count)
            elapsed = time.perf_counter() - t0
            self.stats["iterations"] += iterations[0]
            if info == 0 and np.all(np.isfinite(p)):
                break
            if attempt == 0:
                pc = self._build_preconditioner(matrix, method)
                if method == "direct":
                    return pc["lu"].solve(rhs)
        else:
            raise PressureDiverged(f"Darcy CG did not converge to rtol={self.rtol} "
                                   f"in 500 iterations (info={info}); k may vary "
                                   f"too much within the mesh: narrow k_range")
        if pc["fresh_its"] is None:
            pc["fresh_its"] = iterations[0]
            pc["t_it"] = elapsed / max(iterations[0], 1)
        # Rebuild once the extra iterations a stale preconditioner has cost
        # exceed what building a new one costs (within 2x of the optimum).
        pc["extra"] += max(iterations[0] - pc["fresh_its"], 0) * pc["t_it"]
        # timed: on several MPI ranks rank 0's choice holds for all (pastex.parallel)
        pc["stale"] = agree(pc["extra"] > pc["setup_time"])
        return p

    def _build_preconditioner(self, matrix, method):
        t0 = time.perf_counter()
        if method == "direct":
            lu = spla.splu(matrix.tocsc(), permc_spec="MMD_AT_PLUS_A",
                           diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
            op = spla.LinearOperator(matrix.shape, matvec=lu.solve)
            pc = {"lu": lu}
        else:
            import pyamg
            # Forward Gauss-Seidel before, backward after: a symmetric
            # V-cycle (valid for CG) at half the cost of symmetric sweeps.
            ml = pyamg.ruge_stuben_solver(
                matrix,
                presmoother=("gauss_seidel", {"sweep": "forward"}),
                postsmoother=("gauss_seidel", {"sweep": "backward"}))
            op = ml.aspreconditioner(cycle="V")
            pc = {"ml": ml}
        pc.update(method=method, op=op, data=matrix.data.copy(),
                  setup_time=time.perf_counter() - t0, fresh_its=None,
                  t_it=0.0, extra=0.0, stale=False)
        self._precond = pc
        self.stats["rebuilds"] += 1
        return pc

    def _solve_fipy(self, k, s, s_p, dt, transient):
        """The same problem through FiPy's terms and default solver."""
        import fipy

        if not self.active.all():
            raise InputError("linear_solver='fipy' does not support inactive "
                             "cells; use 'auto'")
        fm = self._fipy.mesh
        var = fipy.CellVariable(mesh=fm, value=self.pressure.copy())
        coeff = fipy.FaceVariable(mesh=fm, value=0.0)
        kf = np.zeros(len(self.face_areas))
        fi = self._interior
        c1, c2 = self._c1, self._c2
        d = self._d1 + self._d2
        kf[fi] = d[fi] / (self._d1[fi] / k[c1[fi]] + self._d2[fi] / k[c2[fi]])
        ext = self._exterior
        kf[ext] = k[c1[ext]]
        coeff.setValue(kf / self.viscosity)
        fix = ext[self._kind[ext] == _FIXED]
        if len(fix):
            faces = np.zeros(len(kf), bool)
            faces[fix] = True
            var.constrain(fipy.FaceVariable(mesh=fm, value=self._p_b),
                          where=faces)
        flux_faces = np.zeros(len(kf))
        flx = ext[self._kind[ext] == _FLUX]
        flux_faces[flx] = self._g_b[flx]
        boundary_flux = fipy.FaceVariable(
            mesh=fm, rank=1, value=flux_faces * self.face_normals.T)
        eq = (fipy.DiffusionTerm(coeff=coeff)
              + fipy.CellVariable(mesh=fm, value=s)
              + fipy.ImplicitSourceTerm(coeff=fipy.CellVariable(
                  mesh=fm, value=s_p))
              + boundary_flux.divergence)
        if transient:
            eq = fipy.TransientTerm(
                coeff=fipy.CellVariable(mesh=fm, value=self.storage)) == eq
            eq.solve(var=var, dt=dt)
        else:
            eq = (eq == 0)
            eq.solve(var=var)
        return np.asarray(var.value, dtype=float).copy()

    # -------------------------------------------------------------- outputs
    def _need_solution(self):
        if self._solution is None:
            raise RunFailed("no pressure solved yet: call solve() first")
        return self._solution

    def face_pressure(self):
        """Pore pressure [pressure] on every face (flux-continuous value).

        Interior faces get the value that makes the two half-cell fluxes
        equal; boundary faces their fixed value or the value their flux
        implies (seepage faces, open or closed, the outside pressure: a
        closed one's menisci hold the suction); faces of inactive cells 0,
        ram faces per ram condition.
        """
        sol = self._need_solution()
        p, k, mu = self.pressure, sol["k"], self.viscosity
        c1, c2 = self._c1, self._c2
        pf = np.zeros(len(self.face_areas))
        fi = self._both_faces
        w1 = k[c1[fi]] / self._d1[fi]
        w2 = k[c2[fi]] / self._d2[fi]
        pf[fi] = (w1 * p[c1[fi]] + w2 * p[c2[fi]]) / (w1 + w2)
        ext = self._ext_active
        kind = self._kind[ext]
        pc = p[c1[ext]]
        # a seepage face holds the outside pressure whether open or closed:
        # closed, its menisci carry the suction inside and pull on the solid
        pf[ext] = np.where(
            self.holds_pressure(ext), self._p_b[ext],
            pc + np.where(kind == _FLUX, self._g_b[ext] * mu * self._d1[ext]
                          / k[c1[ext]], 0.0))
        rf, rc = self._ram_faces, self._ram_cell
        if self._ram_kind == _FIXED:
            pf[rf] = self._ram_p
        else:
            pf[rf] = p[rc] + self._ram_g * mu * self._ram_d / k[rc]
        return pf

    def set_pressure(self, pressure):
        """Replace the cell pressure [pressure] (e.g. a coupler's corrected one).

        Later outputs (:meth:`gradient`, :meth:`face_pressure`) use it with
        the permeability of the last solve; :meth:`face_flux` and
        :meth:`volume_balance` then describe this pressure, not the solve's.
        """
        p = self._cell_field(pressure, "pressure")
        self._check_finite(p, "pressure")
        self._need_solution()
        self.pressure = np.where(self.active, p, 0.0)
        self._grad = None

    def gradient(self):
        """Pressure gradient [pressure/length] at cell centres, (n_cells, 2).

        Green-Gauss from :meth:`face_pressure`, so that the sum of
        ``cell_volumes * gradient`` equals the boundary integral of p n: the
        total drag on a fixed bed is the pressure drop times the area.
        Inactive cells get 0.
        """
        if self._grad is None:
            pf = self.face_pressure()
            c1, c2 = self._c1, self._c2
            vec = (pf * self.face_areas)[:, None] * self.face_normals
            n = self.n_cells
            g = np.empty((n, 2))
            fi = self._interior
            for j in range(2):
                g[:, j] = (np.bincount(c1, vec[:, j], n)
                           - np.bincount(c2[fi], vec[fi, j], n))
            g /= self.cell_volumes[:, None]
            g[~self.active] = 0.0
            self._grad = g
        return self._grad

    def _locator(self):
        """Edge half-planes of every cell and a bucket grid of candidates.

        Each cell is the intersection of four half-planes
        A x + B y + C >= 0 (counter-clockwise edges; triangles repeat their
        first edge). The bucket grid (about one bucket per cell) lists, per
        bucket, the cells whose bounding box overlaps it.
        """
        if self._loc is not None:
            return self._loc
        cells, verts = self._fipy.cells, self._fipy.points
        tri = cells[:, 3] < 0
        a = cells.copy()
        b = np.roll(cells, -1, axis=1)
        b[tri, 2] = cells[tri, 0]
        a[tri, 3], b[tri, 3] = cells[tri, 0], cells[tri, 1]
        x0, y0 = verts[a, 0], verts[a, 1]
        ex, ey = verts[b, 0] - x0, verts[b, 1] - y0
        # Relative tolerance so that points on an edge count as inside.
        slack = 1e-12 * (ex ** 2 + ey ** 2)
        planes = np.stack([-ey, ex, ey * x0 - ex * y0 + slack], axis=2)
        corner = verts[np.where(cells >= 0, cells, cells[:, :1])]
        lo, hi = corner.min(axis=1), corner.max(axis=1)
        origin = lo.min(axis=0)
        extent = hi.max(axis=0) - origin
        size = np.sqrt(np.prod(extent) / self.n_cells)
        shape = np.maximum(np.ceil(extent / size).astype(np.int64), 1)
        i_lo = np.clip(((lo - origin) / size).astype(np.int64), 0, shape - 1)
        i_hi = np.clip(((hi - origin) / size).astype(np.int64), 0, shape - 1)
        span = i_hi - i_lo + 1
        counts = span[:, 0] * span[:, 1]
        owner = np.repeat(np.arange(self.n_cells), counts)
        offset = np.arange(counts.sum()) - np.repeat(np.cumsum(counts)
                                                     - counts, counts)
        bx = i_lo[owner, 0] + offset % span[owner, 0]
        by = i_lo[owner, 1] + offset // span[owner, 0]
        bucket = by * shape[0] + bx
        order = np.argsort(bucket, kind="stable")
        ptr = np.zeros(shape[0] * shape[1] + 1, dtype=np.int64)
        np.add.at(ptr, bucket + 1, 1)
        self._loc = dict(planes=planes, origin=origin, size=size, shape=shape,
                         ptr=np.cumsum(ptr), members=owner[order])
        return self._loc

    def _contains(self, pts, cells):
        """True where pts[i] lies in cell cells[i] (boundary included)."""
        planes = self._locator()["planes"][cells]          # (m, 4, 3)
        side = (planes[..., 0] * pts[:, 0, None]
                + planes[..., 1] * pts[:, 1, None] + planes[..., 2])
        return np.all(side >= 0.0, axis=1)

    def locate(self, points, guess=None):
        """Index of the cell containing each point (vectorised).

        Parameters
        ----------
        points : array, shape (m, 2) or (m, 3)
            Coordinates [length] (z ignored).
        guess : int array, shape (m,), optional
            Cells to try first (e.g. the previous step's result for
            particles, which rarely leave their cell between steps).

        Returns
        -------
        numpy.ndarray of int, shape (m,)
            Cell index; points outside the mesh get their nearest cell.
        """
        pts = np.asarray(points, dtype=float)[:, :2]
        loc = self._locator()
        result = np.full(len(pts), -1, dtype=np.int64)
        todo = np.arange(len(pts))
        if guess is not None:
            guess = np.asarray(guess, dtype=np.int64)
            ok = (guess >= 0) & (guess < self.n_cells)
            ok[ok] = self._contains(pts[ok], guess[ok])
            result[ok] = guess[ok]
            todo = np.flatnonzero(~ok)
        # Candidates from the bucket grid, tried one rank at a time.
        ij = np.floor((pts[todo] - loc["origin"]) / loc["size"]).astype(
            np.int64)
        inside_grid = np.all((ij >= 0) & (ij < loc["shape"]), axis=1)
        todo, ij = todo[inside_grid], ij[inside_grid]
        bucket = ij[:, 1] * loc["shape"][0] + ij[:, 0]
        first, n_cand = loc["ptr"][bucket], np.diff(loc["ptr"])[bucket]
        rank = 0
        while len(todo):
            live = n_cand > rank
            todo, first, n_cand = todo[live], first[live], n_cand[live]
            if len(todo) == 0:
                break
            cand = loc["members"][first + rank]
            hit = self._contains(pts[todo], cand)
            result[todo[hit]] = cand[hit]
            todo, first, n_cand = todo[~hit], first[~hit], n_cand[~hit]
            rank += 1
        lost = np.flatnonzero(result < 0)
        if len(lost):
            # Outside the mesh: the nearest cell centre.
            if self._tree is None:
                self._tree = cKDTree(self.cell_centers)
            result[lost] = self._tree.query(pts[lost], k=1)[1]
        return result

    def gradient_at(self, points, cells=None):
        """Pressure gradient [pressure/length] at arbitrary points, (m, 2).

        The gradient of the containing cell (piecewise constant, first
        order); points outside the mesh take the nearest cell's value.

        Parameters
        ----------
        points : array, shape (m, 2) or (m, 3)
            Coordinates [length].
        cells : int array, shape (m,), optional
            Containing cells from :meth:`locate` (skips the search).
        """
        if cells is None:
            cells = self.locate(points)
        return self.gradient()[cells]

    def face_flux(self):
        """Darcy volume flow [length^3/time] through every face.

        Positive along :attr:`face_normals` (first to second cell; outward on
        the boundary). Ram faces carry the flow out of the active region
        along the face normal's sign convention too.
        """
        sol = self._need_solution()
        p = self.pressure
        c1, c2 = self._c1, self._c2
        flow = np.zeros(len(self.face_areas))
        fi = sol["fi"]
        flow[fi] = sol["t_int"] * (p[c1[fi]] - p[c2[fi]])
        fix, flx = sol["fix"], sol["flx"]
        flow[fix] = sol["t_fix"] * (p[c1[fix]] - self._p_b[fix])
        flow[flx] = -self.face_areas[flx] * self._g_b[flx]
        rf = self._ram_faces
        out = self._ram_outflow(sol)
        flow[rf] = self._ram_sign * out
        return flow

    def _ram_outflow(self, sol):
        rf, rc = self._ram_faces, self._ram_cell
        if self._ram_kind == _FIXED:
            return sol["t_ram"] * (self.pressure[rc] - self._ram_p)
        return -self.face_areas[rf] * self._ram_g

    def boundary_pressure(self, name):
        """Area-averaged pore pressure on a named boundary [pressure].

        Parameters
        ----------
        name : str
            A boundary set of the mesh (active faces only), or ``"ram"``.

        Returns
        -------
        float
            Mean face pressure (e.g. the inlet pressure of a pressure-drop
            measurement; times the area it is the fluid's force on a ram).
        """
        self._need_solution()
        if name == RAM:
            faces = self._ram_faces
        elif name in self.boundary_faces:
            faces = self.boundary_faces[name]
            faces = faces[self.active[self._c1[faces]]]
        else:
            raise InputError(f"boundary {name!r} not found in mesh; named "
                             f"boundaries: "
                             f"{', '.join(sorted(self.boundary_faces))}")
        if len(faces) == 0:
            raise InputError(f"boundary {name!r} has no active face")
        a = self.face_areas[faces]
        return float(np.sum(self.face_pressure()[faces] * a) / np.sum(a))

    def boundary_flow(self, name):
        """Net fluid volume flow out through a named boundary [length^3/time].

        Parameters
        ----------
        name : str
            A boundary set of the mesh, or ``"ram"`` for the edge of the
            active region. Faces of inactive cells do not count.

        Returns
        -------
        float
            Outward flow (negative for an inlet).
        """
        return self.boundary_flows([name])[name]

    def boundary_flows(self, names):
        """:meth:`boundary_flow` of several boundaries from one face-flux evaluation.

        Returns
        -------
        dict of str -> float
            Outward flow [length^3/time] per name.
        """
        sol = self._need_solution()
        flow = None
        out = {}
        for name in names:
            if name == RAM:
                out[name] = float(self._ram_outflow(sol).sum())
                continue
            if name not in self.boundary_faces:
                raise InputError(f"boundary {name!r} not found in mesh; named "
                                 f"boundaries: "
                                 f"{', '.join(sorted(self.boundary_faces))}")
            if flow is None:
                flow = self.face_flux()
            faces = self.boundary_faces[name]
            out[name] = float(flow[faces[self.active[self._c1[faces]]]].sum())
        return out

    def volume_balance(self):
        """Terms of the fluid volume balance of the last solve.

        Returns
        -------
        dict
            ``outflow``: net outward flow over all exterior and ram faces;
            ``production``: integral of (s + s_p p - S dp/dt) over active
            cells [length^3/time]. They agree to solver tolerance.
        """
        sol = self._need_solution()
        flow = self.face_flux()
        ext = self._ext_active
        out = flow[ext].sum() + self._ram_outflow(sol).sum()
        a = self.active
        v = self.cell_volumes
        prod = np.sum((v * (sol["source"] + sol["source_slope"] * self.pressure
                            - sol["s_dt"] * (self.pressure - self._p_old)))[a])
        return {"outflow": float(out), "production": float(prod)}

    def write(self, path):
        """Write the cell fields through meshio (format from the suffix).

        Fields: ``pore_pressure`` [pressure], ``pressure_gradient``
        [pressure/length] (3 components, z = 0), ``volume_fraction``,
        ``permeability`` [length^2], ``active`` (1/0). ``.vtu``, ``.vtk``
        and ``.xdmf`` (needs h5py) are readable by ParaView.
        """
        sol = self._need_solution()
        grad = np.column_stack([self.gradient(), np.zeros(self.n_cells)])
        fields = {"pore_pressure": self.pressure,
                  "pressure_gradient": grad,
                  "volume_fraction": sol["phi"],
                  "permeability": sol["k"],
                  "active": self.active.astype(float)}
        blocks = [b for b in self.mesh.cells if b.type in ("quad", "triangle")]
        bounds = np.cumsum([0] + [len(b.data) for b in blocks])
        cell_data = {name: [v[bounds[i]:bounds[i + 1]]
                            for i in range(len(blocks))]
                     for name, v in fields.items()}
        pts = np.asarray(self.mesh.points, float)
        if pts.shape[1] == 2:
            pts = np.column_stack([pts, np.zeros(len(pts))])
        out = meshio.Mesh(pts, [(b.type, b.data) for b in blocks],
                          cell_data=cell_data)
        if str(path).lower().endswith((".xdmf", ".xmf")):
            try:
                import h5py  # noqa: F401 - meshio's XDMF writer needs it
            except ImportError as err:
                raise InputError(f"writing {path}: XDMF output through "
                                 f"meshio needs the h5py package; install "
                                 f"it or write .vtu") from err
        meshio.write(str(path), out)
