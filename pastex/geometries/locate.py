"""Locating points in the cells of a tensor-product quad mesh, vectorised.

The die meshes of :mod:`pastex.geometries.die_mesh` are axis-aligned
rectangles on a (possibly graded) tensor grid with cells missing outside the
L-shaped domain; a point is located by two binary searches and a table look-up.
"""

from __future__ import annotations

import numpy as np

from pastex.errors import InputError


class TensorCellLocator:
    """Cell index of points in a tensor-product quad mesh.

    Parameters
    ----------
    mesh : meshio.Mesh
        Mesh whose first cell block is ``quad`` with axis-aligned cells.
    """

    def __init__(self, mesh):
        quads = mesh.cells[0].data
        if mesh.cells[0].type != "quad":
            raise InputError("a tensor cell locator needs a quad mesh")
        pts = np.asarray(mesh.points)[:, :2]
        corners = pts[quads]                       # (n, 4, 2)
        lo, hi = corners.min(axis=1), corners.max(axis=1)
        self.x_nodes = np.unique(np.concatenate([lo[:, 0], hi[:, 0]]))
        self.y_nodes = np.unique(np.concatenate([lo[:, 1], hi[:, 1]]))
        ix = np.searchsorted(self.x_nodes, lo[:, 0])
        iy = np.searchsorted(self.y_nodes, lo[:, 1])
        if not (np.allclose(self.x_nodes[ix + 1], hi[:, 0]) and
                np.allclose(self.y_nodes[iy + 1], hi[:, 1])):
            raise InputError("mesh is not a tensor-product grid of axis-aligned quads")
        self.table = np.full((len(self.x_nodes) - 1, len(self.y_nodes) - 1), -1, np.int64)
        self.table[ix, iy] = np.arange(len(quads))
        self.centers = 0.5 * (lo + hi)
        self.areas = np.prod(hi - lo, axis=1)
        self.n_cells = len(quads)

    def locate(self, points: np.ndarray) -> np.ndarray:
        """Cell index of each point (n, >=2); -1 outside the mesh."""
        x, y = points[:, 0], points[:, 1]
        ix = np.searchsorted(self.x_nodes, x, side="right") - 1
        iy = np.searchsorted(self.y_nodes, y, side="right") - 1
        ok = (ix >= 0) & (ix < self.table.shape[0]) & (iy >= 0) & (iy < self.table.shape[1])
        out = np.full(len(x), -1, np.int64)
        out[ok] = self.table[ix[ok], iy[ok]]
        return out
