"""Conversion of a pastex meshio mesh to a FiPy ``Mesh2D`` (no gmsh binary).

The meshio mesh follows the boundary-set convention of
:mod:`pastex.geometries.die_mesh`: 2D cell blocks (``quad``, ``triangle``)
plus ``line`` blocks whose cells are boundary edges named in
``mesh.cell_sets``. FiPy's ``Gmsh2D`` would need the gmsh binary even to read
a file, so the FiPy mesh is built from the arrays directly with
``Mesh2D(vertexCoords, faceVertexIDs, cellFaceIDs)``.
"""

from dataclasses import dataclass

import numpy as np

from pastex.errors import InputError
from pastex.parallel import import_fipy_serial

import_fipy_serial()
from fipy.meshes.mesh2D import Mesh2D  # noqa: E402 (FiPy serial on each rank)

__all__ = ["FipyMesh", "to_fipy_mesh"]

_CELL_TYPES = {"triangle": 3, "quad": 4}


@dataclass(frozen=True)
class FipyMesh:
    """A FiPy mesh with the boundary sets of the meshio mesh it came from.

    Attributes
    ----------
    mesh : fipy.meshes.mesh2D.Mesh2D
        The FiPy mesh; its cell order is the order of the 2D cell blocks of
        the meshio mesh, concatenated.
    boundaries : dict of str -> numpy.ndarray
        Boundary name -> sorted FiPy face ids (all exterior faces).
    cells : numpy.ndarray, shape (n_cells, 4)
        Counter-clockwise vertex ids of each cell, padded with -1 (triangles).
    points : numpy.ndarray, shape (n_points, 2)
        Vertex coordinates [length].
    block_sizes : list of (str, int)
        The 2D meshio cell blocks (type, count) in order, to write fields back.
    """

    mesh: Mesh2D
    boundaries: dict
    cells: np.ndarray
    points: np.ndarray
    block_sizes: list


def _edge_keys(a, b, n_points):
    """Orientation-free integer key of the edges (a, b)."""
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    return lo.astype(np.int64) * n_points + hi


def to_fipy_mesh(mesh):
    """Build a FiPy ``Mesh2D`` and its named boundary face sets.

    Parameters
    ----------
    mesh : meshio.Mesh
        Planar mesh (z, if present, must be constant) of ``quad`` and/or
        ``triangle`` cells, with boundary names as ``cell_sets`` on ``line``
        blocks.

    Returns
    -------
    FipyMesh

    Raises
    ------
    InputError
        If the mesh has no 2D cells, unsupported cell types, a non-planar
        z, or a named line that is not an exterior edge of the mesh.
    """
    points = np.asarray(mesh.points, dtype=float)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise InputError(f"mesh points must be (n, 2) or (n, 3), got shape "
                         f"{points.shape}")
    if points.shape[1] == 3:
        if np.ptp(points[:, 2]) > 1e-12 * max(1.0, np.ptp(points[:, :2])):
            raise InputError("mesh is not planar: z varies; pastex's Darcy "
                             "solver needs a 2D mesh in the x-y plane")
        points = points[:, :2]
    n_points = len(points)

    blocks, block_sizes = [], []
    for block in mesh.cells:
        if block.type in _CELL_TYPES:
            data = np.asarray(block.data, dtype=np.int64)
            pad = np.full((len(data), 4), -1, dtype=np.int64)
            pad[:, :data.shape[1]] = data
            blocks.append(pad)
            block_sizes.append((block.type, len(data)))
        elif block.type not in ("line", "vertex"):
            raise InputError(f"mesh cell type {block.type!r} is not "
                             f"supported; use quad or triangle cells")
    if not blocks:
        raise InputError("mesh has no 2D cells (quad or triangle)")
    cells = np.concatenate(blocks)
    n_cells = len(cells)
    nvert = np.where(cells[:, 3] < 0, 3, 4)

    # Make every cell counter-clockwise (shoelace sign), so containment tests
    # and edge orientations downstream can rely on it.
    x = points[np.where(cells >= 0, cells, cells[:, :1]), 0]
    y = points[np.where(cells >= 0, cells, cells[:, :1]), 1]
    area2 = np.zeros(n_cells)
    for i in range(4):
        j = (i + 1) % 4
        jj = np.where(j < nvert, j, 0)
        valid = i < nvert
        xi, yi = x[:, i], y[:, i]
        xj = x[np.arange(n_cells), jj]
        yj = y[np.arange(n_cells), jj]
        area2 += np.where(valid, xi * yj - xj * yi, 0.0)
    if np.any(area2 == 0.0):
        bad = int(np.flatnonzero(area2 == 0.0)[0])
        raise InputError(f"mesh cell {bad} has zero area")
    flip = area2 < 0
    if flip.any():
        tri = flip & (nvert == 3)
        quad = flip & (nvert == 4)
        cells[tri, :3] = cells[tri][:, ::-1][:, 1:]
        cells[quad] = cells[quad][:, ::-1]

    # Faces: unique edges over all cells.
    edge_a, edge_b, edge_cell = [], [], []
    for i in range(4):
        j = (i + 1) % 4
        sel = i < nvert
        b = np.where(j < nvert, cells[:, j % 4], cells[:, 0])
        edge_a.append(cells[sel, i])
        edge_b.append(b[sel])
        edge_cell.append(np.stack([np.flatnonzero(sel),
                                   np.full(sel.sum(), i)], axis=1))
    edge_a = np.concatenate(edge_a)
    edge_b = np.concatenate(edge_b)
    edge_cell = np.concatenate(edge_cell)
    keys = _edge_keys(edge_a, edge_b, n_points)
    unique_keys, first, face_of_edge, counts = np.unique(
        keys, return_index=True, return_inverse=True, return_counts=True)
    if counts.max() > 2:
        raise InputError("mesh is not conforming: an edge is shared by more "
                         "than two cells")
    face_vertex_ids = np.stack([edge_a[first], edge_b[first]])
    cell_face_ids = np.full((4, n_cells), -1, dtype=np.int64)
    cell_face_ids[edge_cell[:, 1], edge_cell[:, 0]] = face_of_edge
    cell_face_ids = np.ma.masked_less(cell_face_ids, 0)
    fmesh = Mesh2D(vertexCoords=points.T.copy(),
                   faceVertexIDs=face_vertex_ids,
                   cellFaceIDs=cell_face_ids)

    exterior = counts == 1
    boundaries = {}
    for name, per_block in (mesh.cell_sets or {}).items():
        ids = []
        for block, idx in zip(mesh.cells, per_block):
            idx = np.asarray(idx, dtype=np.int64)
            if block.type != "line" or idx.size == 0:
                continue
            lines = np.asarray(block.data, dtype=np.int64)[idx]
            k = _edge_keys(lines[:, 0], lines[:, 1], n_points)
            pos = np.searchsorted(unique_keys, k)
            pos = np.minimum(pos, len(unique_keys) - 1)
            found = unique_keys[pos] == k
            if not found.all():
                raise InputError(f"boundary {name!r}: {int((~found).sum())} "
                                 f"line(s) are not edges of the mesh cells")
            if not exterior[pos].all():
                raise InputError(f"boundary {name!r}: "
                                 f"{int((~exterior[pos]).sum())} line(s) are "
                                 f"interior edges, not on the boundary")
            ids.append(pos)
        # Empty sets are kept (a straight channel has no entry wall), so a
        # condition on them is valid and flows through them are zero.
        boundaries[name] = (np.unique(np.concatenate(ids)) if ids
                            else np.zeros(0, dtype=np.int64))
    return FipyMesh(fmesh, boundaries, cells, points, block_sizes)
