"""Particles -> mesh: smooth kernel weights shared by every exchanged field.

One weight matrix ``W`` (cells x particles) maps solid volume, solid velocity
and per-particle stress onto the cells and spreads the pore-pressure drag
back onto the particles; :class:`KernelMap` builds it for the tensor-product
quad meshes of :mod:`pastex.geometries.die_mesh`.

Kernel
------
Each particle's volume is spread with a tensor-product triangular ("hat")
kernel of support ``kernel_width`` along x and y (half-width ``b``),
integrated exactly over every cell::

    w_ic = [F((x_hi - x_i)/b) - F((x_lo - x_i)/b)] [same in y]
    F(u) = (1 + u)^2 / 2 for -1 <= u <= 0,  1 - (1 - u)^2 / 2 for 0 <= u <= 1

so the weights are continuously differentiable in the particle position (no
jump when a particle crosses a face: the source ``d V_s / dt`` of the
pressure equation stays smooth, DESIGN section 4) and sum to one over an
unbounded grid. A kernel at least as wide as the largest particle keeps every
cell's volume fraction below that of the densest local packing; centre
binning into cells smaller than a particle does not (it reaches phi > 1).

Boundaries
----------
The grid is extended by ghost cells wide enough for the kernel. Kernel mass
that falls on a ghost is handled by what lies there:

* an impermeable boundary (wall, the inactive cells behind a ram or piston):
  the particle's weights on the real cells are scaled up so that this mass
  stays in the domain (solid volume cannot leave through a wall);
* an open boundary (the die exit): the mass has left the domain, which is how
  solid leaves through the outlet continuously while the particle crosses it;
  inactive cells can be open too (a feed zone: the paste behind a feed face
  has not entered the domain yet, and enters as it crosses the face);
* a periodic direction: the kernel wraps around.

So for each particle ``sum_c w_ic = 1 - (share beyond open boundaries)``,
and solid volume is conserved by construction.

The weights are computed by a compiled loop over the particles
(``pastex/engine/plugin/kernel_weights_pastex.cpp``, built with the LAMMPS
plugin); the NumPy implementation (``weights(..., native=False)``) is its
reference in the tests.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from pastex.errors import InputError, RunFailed

__all__ = ["KernelMap", "hat_cdf"]

_WALL, _OPEN = -1, -2
#: a particle is unmapped if more than this share of it neither reached a cell
#: nor left through an open boundary (round-off below it)
_LOST = 1e-9


def hat_cdf(u):
    """Cumulative share of the unit hat kernel on (-inf, u] [-]."""
    u = np.clip(u, -1.0, 1.0)
    return np.where(u <= 0.0, 0.5 * (1.0 + u) ** 2, 1.0 - 0.5 * (1.0 - u) ** 2)


def _max_wall_scale(x_nodes, y_nodes, half_width) -> float:
    """The largest factor by which a particle's kept kernel weights are scaled
    up for the mass its kernel puts on walls (:meth:`KernelMap.weights`).

    Every particle inside the paste keeps at least s1 / 2 of its kernel on
    cells: its centre lies at most half a cell behind the first active cell
    (by the ram face; the inactive cells behind it are walls), which leaves
    s1 = (1 - h / 2b)^2 / 2 on that axis, and on the side of a wall it keeps
    at least half along the other. The bound 2 / s1 is therefore never reached
    by such a particle, whose mass is conserved exactly; it caps the factor
    for a particle *outside* the mesh (an extruded sphere that wandered back
    beside the die's outer wall) whose kernel's tail reaches a cell, which the
    unbounded factor would otherwise put into that cell whole, in one step,
    the moment the tail touches it (docs/coupling.md, "Particles outside the
    mesh"). Infinite (no cap) if the kernel is too narrow for the bound
    (b <= h / 2).
    """
    h = max(float(np.diff(x_nodes).max()), float(np.diff(y_nodes).max()))
    s1 = 0.5 * (1.0 - min(1.0, 0.5 * h / half_width)) ** 2
    return 2.0 / s1 if s1 > 0.0 else math.inf


def _tensor_structure(mesh):
    """Node coordinates, (ix, iy) -> cell table and cell boxes of a quad mesh."""
    block = mesh.cells[0]
    if block.type != "quad":
        raise InputError("the particle-mesh mapping needs a mesh whose first cell block "
                         "is 'quad' (a tensor grid of axis-aligned rectangles)")
    pts = np.asarray(mesh.points, float)[:, :2]
    corners = pts[block.data]
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    x_nodes = np.unique(np.concatenate([lo[:, 0], hi[:, 0]]))
    y_nodes = np.unique(np.concatenate([lo[:, 1], hi[:, 1]]))
    ix = np.searchsorted(x_nodes, lo[:, 0])
    iy = np.searchsorted(y_nodes, lo[:, 1])
    if not (np.allclose(x_nodes[np.minimum(ix + 1, len(x_nodes) - 1)], hi[:, 0])
            and np.allclose(y_nodes[np.minimum(iy + 1, len(y_nodes) - 1)], hi[:, 1])):
        raise InputError("mesh is not a tensor-product grid of axis-aligned quads: the "
                         "particle-mesh mapping cannot use it")
    table = np.full((len(x_nodes) - 1, len(y_nodes) - 1), -1, np.int64)
    table[ix, iy] = np.arange(len(block.data))
    return x_nodes, y_nodes, table, lo, hi, ix, iy


def _extend(nodes, half_width, periodic):
    """Nodes with ghost intervals covering the kernel beyond both ends.

    Returns the extended nodes and, per extended interval, the index of the
    real interval it is (periodic wrap) or -1 (a ghost).
    """
    n = len(nodes) - 1
    real = np.arange(n)
    if periodic:
        period = nodes[-1] - nodes[0]
        copies = int(math.ceil(half_width / period)) + 1
        ext = [nodes[:-1] + k * period for k in range(-copies, copies)] + [
            nodes[-1:] + (copies - 1) * period]
        ext = np.concatenate(ext)
        return ext, np.tile(real, 2 * copies)
    h_lo, h_hi = nodes[1] - nodes[0], nodes[-1] - nodes[-2]
    g_lo = int(math.ceil(half_width / h_lo)) + 1
    g_hi = int(math.ceil(half_width / h_hi)) + 1
    ext = np.concatenate([nodes[0] - h_lo * np.arange(g_lo, 0, -1), nodes,
                          nodes[-1] + h_hi * np.arange(1, g_hi + 1)])
    index = np.concatenate([np.full(g_lo, -1), real, np.full(g_hi, -1)])
    return ext, index


def _axis_weights(pos, nodes, half_width):
    """1D kernel weights of each position on the intervals of ``nodes``.

    Returns
    -------
    (first, w)
        ``first`` (N,) index of the first interval touched; ``w`` (N, m) the
        weights of intervals first .. first + m - 1 (zero past the support or
        the grid).
    """
    n = len(nodes) - 1
    first = np.clip(np.searchsorted(nodes, pos - half_width, side="right") - 1, 0, n - 1)
    last = np.clip(np.searchsorted(nodes, pos + half_width, side="right") - 1, 0, n - 1)
    m = int((last - first).max()) + 1 if len(pos) else 1
    # the kernel's cumulative share at the m + 1 nodes bounding the intervals
    # (a node index past the grid repeats the last node: zero weight there)
    idx = np.minimum(first[:, None] + np.arange(m + 1), n)
    cdf = hat_cdf((nodes[idx] - pos[:, None]) * (1.0 / half_width))
    return first, np.diff(cdf, axis=1)


def _max_touched(nodes, half_width):
    """Most intervals of ``nodes`` that a support [p - b, p + b] can touch."""
    n = len(nodes) - 1
    start = np.arange(n)
    # worst case for a first interval j: p - b just below its upper node
    last = np.searchsorted(nodes, nodes[1:] + 2.0 * half_width, side="left") - 1
    return int(np.max(np.minimum(last, n - 1) - start + 1))


class KernelMap:
    """Kernel weights of particles on a tensor-product quad mesh.

    Parameters
    ----------
    mesh : meshio.Mesh
        Quad mesh on a tensor grid (missing cells allowed: the L-shaped die).
    kernel_width : float
        Support of the hat kernel along each axis [length]; at least the
        largest particle diameter (checked by the callers that know it).
    depth : float
        Extent in z of a planar (slab) domain [length]: cell volumes are
        areas x depth.
    open_region : callable, optional
        ``open_region(x, y) -> bool array``: where, outside the mesh, lies an
        open boundary through which solid leaves (the die exit). Everything
        else outside the mesh is an impermeable wall.
    periodic_x : bool
        The mesh spans one period in x (the column's sideways periodicity).
    """

    def __init__(self, mesh, kernel_width, depth=1.0, open_region=None, periodic_x=False):
        if not (np.isfinite(kernel_width) and kernel_width > 0):
            raise InputError(f"kernel_width must be a positive length, got {kernel_width!r}")
        self.x_nodes, self.y_nodes, table, lo, hi, ix, iy = _tensor_structure(mesh)
        #: (ix, iy) -> cell index (-1: no cell), and each cell's (ix, iy)
        self.table, self.cell_ix, self.cell_iy = table, ix, iy
        self.half_width = 0.5 * float(kernel_width)
        self.kernel_width = float(kernel_width)
        self.depth = float(depth)
        self.n_cells = table.max() + 1
        self.cell_lo, self.cell_hi = lo, hi
        self.centers = 0.5 * (lo + hi)
        self.areas = np.prod(hi - lo, axis=1)
        self.cell_volumes = self.areas * self.depth
        self.periodic_x = bool(periodic_x)
        self._ex, ix_real = _extend(self.x_nodes, self.half_width, self.periodic_x)
        self._ey, iy_real = _extend(self.y_nodes, self.half_width, False)
        # slot kind on the extended grid: cell index, _WALL or _OPEN
        ext = np.full((len(self._ex) - 1, len(self._ey) - 1), _WALL, np.int64)
        okx, oky = ix_real >= 0, iy_real >= 0
        ext[np.ix_(okx, oky)] = table[np.ix_(ix_real[okx], iy_real[oky])]
        if open_region is not None:
            xc = 0.5 * (self._ex[1:] + self._ex[:-1])
            yc = 0.5 * (self._ey[1:] + self._ey[:-1])
            gx, gy = np.meshgrid(xc, yc, indexing="ij")
            ghost = ext < 0
            is_open = np.asarray(open_region(gx[ghost], gy[ghost]), bool)
            kinds = ext[ghost]
            kinds[is_open] = _OPEN
            ext[ghost] = kinds
        self._slots = ext
        # the real cell nearest each wall ghost (its centre clamped into the
        # grid; -1 where there is none, as in the corner of an L-shaped
        # domain): a wall ghost beside an open inactive cell is open too
        xc = np.clip(0.5 * (self._ex[1:] + self._ex[:-1]), self.x_nodes[0], self.x_nodes[-1])
        yc = np.clip(0.5 * (self._ey[1:] + self._ey[:-1]), self.y_nodes[0], self.y_nodes[-1])
        jx = np.clip(np.searchsorted(self.x_nodes, xc) - 1, 0, len(self.x_nodes) - 2)
        jy = np.clip(np.searchsorted(self.y_nodes, yc) - 1, 0, len(self.y_nodes) - 2)
        jx = np.where(ix_real >= 0, ix_real, jx)      # periodic copies wrap
        jy = np.where(iy_real >= 0, iy_real, jy)
        nearest = table[jx[:, None], jy[None, :]]
        self._wall_nearest = np.where(ext == _WALL, nearest, -1)
        self._slot_cache = None
        self.max_scale = _max_wall_scale(self.x_nodes, self.y_nodes, self.half_width)
        #: entries per particle along x and y: the most intervals a support
        #: of 2 b can touch (the compiled kernel writes this many per particle)
        self._m = (_max_touched(self._ex, self.half_width), _max_touched(self._ey, self.half_width))

    # ------------------------------------------------------------------
    def weights(self, positions, active=None, native=True, inactive="wall"):
        """Weight matrix W (n_cells, N) of particles at ``positions``.

        Parameters
        ----------
        positions : (N, >=2) array
            Particle centres [length] (z ignored).
        active : bool array (n_cells,), optional
            Cells that hold paste.
        inactive : {"wall", "open"}
            What the inactive cells are: impermeable wall (behind a ram: the
            kernel mass there stays in the domain) or open (a feed zone: the
            mass there, and on the walls beside it, is outside the domain).

        Returns
        -------
        ParticleWeights
        native : bool
            Use the compiled kernel of the pastex plugin (the NumPy one, the
            reference, otherwise).
        """
        if inactive not in ("wall", "open"):
            raise ValueError(f"inactive must be 'wall' or 'open', got {inactive!r}")
        slots = self._slots_for(active, inactive)
        pos = np.asarray(positions, float)
        n = len(pos)
        x = pos[:, 0]
        if self.periodic_x:
            x0, period = self.x_nodes[0], self.x_nodes[-1] - self.x_nodes[0]
            x = x0 + np.mod(x - x0, period)
        if native and n:
            return self._weights_native(np.ascontiguousarray(x),
                                        np.ascontiguousarray(pos[:, 1]), slots)
        fx, wx = _axis_weights(x, self._ex, self.half_width)
        fy, wy = _axis_weights(pos[:, 1], self._ey, self.half_width)
        mx, my = wx.shape[1], wy.shape[1]
        ix = np.minimum(fx[:, None] + np.arange(mx), len(self._ex) - 2)
        iy = np.minimum(fy[:, None] + np.arange(my), len(self._ey) - 2)
        slot = slots[ix[:, :, None], iy[:, None, :]].reshape(n, -1)
        w = (wx[:, :, None] * wy[:, None, :]).reshape(n, -1)
        keep = slot >= 0
        w_kept = np.where(keep, w, 0.0)
        w_keep = w_kept.sum(axis=1)
        # wall mass stays in the domain: scale the kept weights up to the
        # particle's share that has not left through an open boundary
        w_stay = wx.sum(axis=1) * wy.sum(axis=1) - np.where(slot == _OPEN, w, 0.0).sum(axis=1)
        # (at most max_scale: a sphere outside the mesh whose kernel's tail
        # touches a cell brings its mass in gradually, not all at once)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(w_keep > 0, np.minimum(w_stay / w_keep, self.max_scale), 0.0)
        # one column per particle with a fixed number of entries (zeros where
        # the kernel left the cells): CSC straight from the arrays, no sort
        w_kept *= scale[:, None]
        rows = np.maximum(slot, 0).ravel()
        m = keep.shape[1] if n else 0
        matrix = sp.csc_matrix((w_kept.ravel(), rows, np.arange(0, n * m + 1, max(m, 1))[:n + 1]),
                               shape=(self.n_cells, n))
        return ParticleWeights(matrix, unmapped=(w_keep <= 0) & (w_stay > _LOST))

    def _weights_native(self, x, y, slots):
        """:meth:`weights` through ``pastex_kernel_weights`` (kernel_weights_pastex.cpp)."""
        from pastex.engine.plugin import native_library

        n = len(x)
        mx, my = self._m
        m = mx * my
        rows = np.empty(n * m, np.int64)
        data = np.empty(n * m)
        kept, stay = np.empty(n), np.empty(n)
        slots = np.ascontiguousarray(slots, dtype=np.int64)
        status = native_library().pastex_kernel_weights(
            n, x, y, self._ex, len(self._ex), self._ey, len(self._ey), slots,
            self.half_width, self.max_scale, mx, my, rows, data, kept, stay)
        if status == 1:
            raise InputError(f"kernel_width = {self.kernel_width:g} d spans more than 64 "
                             "cells: enlarge the cells")
        if status:
            raise RunFailed("kernel weights: a particle's kernel reached past the "
                            f"{mx} x {my} cells sized for it (a bug in pastex; please report)")
        matrix = sp.csc_matrix((data, rows, np.arange(0, n * m + 1, m)),
                               shape=(self.n_cells, n))
        return ParticleWeights(matrix, unmapped=(kept <= 0) & (stay > _LOST))

    def _slots_for(self, active, inactive="wall"):
        """The extended grid's slot table with inactive cells as wall or open (cached per mask)."""
        if active is None:
            return self._slots
        active = np.asarray(active, bool)
        cached = self._slot_cache
        if cached is not None and cached[1] == inactive and np.array_equal(cached[0], active):
            return cached[2]
        s = self._slots
        if inactive == "wall":
            table = np.where((s >= 0) & ~active[np.maximum(s, 0)], _WALL, s)
        else:
            # open inactive cells, and the wall beside them: paste there is
            # outside the domain, none of it is held in by a wall
            near = self._wall_nearest
            beside = (near >= 0) & ~active[np.maximum(near, 0)]
            table = np.where(((s >= 0) & ~active[np.maximum(s, 0)]) | beside, _OPEN, s)
        self._slot_cache = (active.copy(), inactive, table)
        return table

    def check_kernel(self, largest_diameter, key="coupling.kernel_width"):
        """Raise InputError if the kernel is narrower than the largest particle or a cell."""
        if self.kernel_width < largest_diameter - 1e-12:
            raise InputError(f"{key} = {self.kernel_width:g} d is below the largest particle "
                             f"diameter ({largest_diameter:g} d): cells would show volume "
                             "fractions above 1; widen the kernel or enlarge the cells")
        h = min(np.diff(self.x_nodes).min(), np.diff(self.y_nodes).min())
        if self.kernel_width < h - 1e-12:
            raise InputError(f"{key} = {self.kernel_width:g} d is narrower than the smallest "
                             f"cell ({h:g} d): the mapping would bin by cell, not smoothly")


class ParticleWeights:
    """The weights of one particle configuration (cells x particles).

    Attributes
    ----------
    matrix : scipy.sparse.csc_matrix, shape (n_cells, N)
    unmapped : bool array (N,)
        Particles whose kernel touched no active cell (lost or behind a ram).
    """

    def __init__(self, matrix, unmapped):
        self.matrix = matrix
        self.unmapped = unmapped

    def spread(self, values):
        """Sum over particles of weight x value per cell: (n_cells,) or (n_cells, k)."""
        return self.matrix @ np.asarray(values, float)

    def gather(self, cell_values):
        """Weighted sum over cells per particle: (N,) or (N, k)."""
        return self.matrix.T @ np.asarray(cell_values, float)

    def share_in_domain(self):
        """Per particle, the share of its volume on the mesh's cells [-]."""
        return np.asarray(self.matrix.sum(axis=0)).ravel()
