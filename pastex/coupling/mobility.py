"""The particles' response to a pressure change, as the implicit corrector sees it.

A pressure change dp pushes the particles with the cell-centred Green-Gauss
gradient ``G dp`` (what :meth:`~pastex.solvers.darcy.DarcySolver.gradient`
gives and the drag uses); over an interval they move by ``-M G dp`` (``M``
their mobility per cell) and the fluid source changes by the divergence of
that motion. Written with the adjoint of the same gradient::

    A_G = sum_j G_j^T diag(V_c M_c) G_j        (j = x, y),

symmetric positive semi-definite and, like the drag itself, blind to the
cell-scale odd-even ("checkerboard") mode, whose Green-Gauss gradient
vanishes. The corrector (:meth:`pastex.coupling.coupler.PoreCoupler._correct`)
uses it to tell the part of the pressure the particles feel from the part
they do not (docs/coupling.md).

The pattern of ``A_G`` and a table ``T`` with ``data(A_G) = T @ (V M)`` are
built once per active region; each step costs one sparse product.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["GradientMobility"]


class GradientMobility:
    """``A_G`` on a :class:`~pastex.solvers.darcy.DarcySolver`'s current domain.

    Parameters
    ----------
    solver : DarcySolver
        The coupler's pressure solver: its mesh, active region, boundary
        kinds and ram condition (a correction is the homogeneous problem:
        fixed-pressure faces hold dp = 0).
    """

    def __init__(self, solver):
        self.solver = solver
        self._key = None

    # -------------------------------------------------------------- setup
    def _face_interpolation(self):
        """P (n_faces, n_cells): face pressure of the homogeneous problem.

        Interior faces between active cells: the mean of the two cells;
        no-flux boundary and ram faces: the cell's value; fixed-pressure
        faces (and faces of inactive cells): 0.
        """
        from pastex.solvers.darcy import _FIXED

        s = self.solver
        n, nf = s.n_cells, len(s.face_areas)
        fi = s._both_faces
        ext = s._ext_active
        # fixed-pressure and seepage faces hold dp = 0 (a closed seepage face
        # still transmits the outside pressure to the solid)
        ext = ext[~s.holds_pressure(ext)]
        rows = [fi, fi, ext]
        cols = [s._c1[fi], s._c2[fi], s._c1[ext]]
        vals = [np.full(len(fi), 0.5), np.full(len(fi), 0.5), np.ones(len(ext))]
        if s._ram_kind != _FIXED and len(s._ram_faces):
            rows.append(s._ram_faces)
            cols.append(s._ram_cell)
            vals.append(np.ones(len(s._ram_faces)))
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(nf, n))

    def _gradients(self):
        """Green-Gauss gradient operators G_x, G_y (n_cells, n_cells), zero on inactive rows."""
        s = self.solver
        n, nf = s.n_cells, len(s.face_areas)
        P = self._face_interpolation()
        fi = s._interior
        scale = np.where(s.active, 1.0 / s.cell_volumes, 0.0)
        out = []
        for j in range(2):
            va = s.face_normals[:, j] * s.face_areas
            B = sp.csr_matrix((np.concatenate([va, -va[fi]]),
                               (np.concatenate([s._c1, s._c2[fi]]),
                                np.concatenate([np.arange(nf), fi]))), shape=(n, nf))
            G = (sp.diags(scale) @ B @ P).tocsr()
            G.eliminate_zeros()
            G.sort_indices()
            out.append(G)
        return out

    def _setup(self):
        s = self.solver
        n = s.n_cells
        a_all, b_all, c_all, coef_all = [], [], [], []
        for G in self._gradients():
            cnt = np.diff(G.indptr)
            row_of = np.repeat(np.arange(n), cnt)            # row of each entry
            reps = cnt[row_of]                              # partners of each entry
            e1 = np.repeat(np.arange(G.nnz), reps)
            first = np.repeat(G.indptr[row_of], reps)
            offs = np.arange(len(e1)) - np.repeat(np.cumsum(reps) - reps, reps)
            e2 = first + offs
            a_all.append(G.indices[e1])
            b_all.append(G.indices[e2])
            c_all.append(row_of[e1])
            coef_all.append(G.data[e1] * G.data[e2])
        a, b = np.concatenate(a_all), np.concatenate(b_all)
        keys = np.unique(a * n + b)
        rows = keys // n
        indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))])
        self._indices, self._indptr = keys % n, indptr
        self._table = sp.csr_matrix((np.concatenate(coef_all),
                                     (np.searchsorted(keys, a * n + b), np.concatenate(c_all))),
                                    shape=(len(keys), n))

    def _ensure(self):
        s = self.solver
        key = s.domain_version
        if key != self._key:
            self._setup()
            self._key = key

    # -------------------------------------------------------------- use
    def _csr(self, data):
        n = self.solver.n_cells
        return sp.csr_matrix((data, self._indices, self._indptr), shape=(n, n))

    def operator(self, mobility):
        """``A_G`` for a per-cell mobility M [length^2/(pressure time)] (CSR)."""
        self._ensure()
        s = self.solver
        return self._csr(self._table @ (np.where(s.active, s.cell_volumes * mobility, 0.0)))
