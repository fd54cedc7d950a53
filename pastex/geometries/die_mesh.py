"""Quad meshes of the planar square-entry die and of rectangles (meshio).

Boundary-set convention (the single one pastex uses)
----------------------------------------------------
A pastex fluid mesh is a :class:`meshio.Mesh` whose cell blocks are the 2D
cells (``"quad"`` and/or ``"triangle"``) followed by one ``"line"`` block of
boundary edges. Boundary names travel in ``mesh.cell_sets``:
``mesh.cell_sets[name]`` is a list with one integer index array per cell block;
the entries of the 2D blocks are empty and the entry of the ``"line"`` block
lists the edges of that boundary. This is what meshio itself produces when it
reads Gmsh physical groups, so a mesh made in Gmsh and read with
``meshio.read`` follows the same convention. Sets may overlap (``walls`` is
the union of the finer wall sets).

Coordinates of the die: flow along +x; the barrel spans
x in [0, barrel_length], y in [-W0/2, W0/2]; the die land spans
x in [barrel_length, barrel_length + die_length], y in [-W/2, W/2]. Lengths are
in any consistent unit (particle diameters d in pastex cases).

Named boundary sets of :func:`square_entry_die_mesh`:

``inlet``       x = 0 (the ram face / feed)
``outlet``      x = barrel_length + die_length (the die exit)
``barrel_wall`` y = +-W0/2, 0 < x < barrel_length
``entry_wall``  x = barrel_length, W/2 < |y| < W0/2 (the square entry)
``die_wall``    y = +-W/2, barrel_length < x < barrel_length + die_length
``walls``       the union of the three wall sets
"""

import math

import meshio
import numpy as np

from pastex.errors import InputError

__all__ = ["square_entry_die_mesh", "rectangle_mesh", "boundary_edges"]


def segment_cells(length, cell_size) -> int:
    """Cells on a straight segment of ``length`` [length]: ceil(length / cell_size)."""
    return max(1, math.ceil(length / cell_size - 1e-9))


def _segment_nodes(start, end, cell_size, refine, grading):
    """Node coordinates of one straight segment, optionally graded.

    Parameters
    ----------
    start, end : float
        Segment ends [length].
    cell_size : float
        Mean cell size [length]; the segment gets ceil(length / cell_size)
        cells.
    refine : {None, "start", "end", "both"}
        Where the cells are smallest.
    grading : float or None
        Ratio of the largest to the smallest cell of the segment (>= 1).

    Returns
    -------
    numpy.ndarray
        Increasing node coordinates, ends included.
    """
    length = end - start
    if length <= 0.0:
        return np.array([start])
    n = segment_cells(length, cell_size)
    t = np.linspace(0.0, 1.0, n + 1)
    if grading is not None and grading > 1.0 and refine is not None:
        # Smooth map t -> f(t) with f'(t) = 1 -+ a cos(.): the size ratio is
        # (1 + a)/(1 - a). A smooth map keeps the cell-centred scheme's
        # second order on a refined family (sizes change by O(h^2) per cell).
        a = (grading - 1.0) / (grading + 1.0)
        if refine == "start":
            t = t - a / math.pi * np.sin(math.pi * t)
        elif refine == "end":
            t = t + a / math.pi * np.sin(math.pi * t)
        elif refine == "both":
            t = t - a / (2.0 * math.pi) * np.sin(2.0 * math.pi * t)
        else:
            raise ValueError(f"unknown refine {refine!r}")
    nodes = start + length * t
    nodes[0], nodes[-1] = start, end
    return nodes


def _join(*segments):
    """Concatenate node arrays of adjacent segments, dropping shared ends."""
    out = [segments[0]]
    for seg in segments[1:]:
        out.append(seg[1:])
    return np.concatenate(out)


def boundary_edges(quads):
    """Edges that belong to exactly one cell.

    Parameters
    ----------
    quads : (n, 4) int array
        Counter-clockwise cell vertex ids.

    Returns
    -------
    (m, 2) int array
        Boundary edges, oriented as in their cell (domain on the left).
    """
    edges = np.concatenate([quads[:, [i, (i + 1) % 4]] for i in range(4)])
    key = np.sort(edges, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True,
                                   return_counts=True)
    return edges[counts[inverse.ravel()] == 1]


def _tensor_quads(x_nodes, y_nodes, keep):
    """Quads of a tensor grid, keeping cells whose centre passes ``keep``.

    Returns the used points (z = 0 appended) and renumbered CCW quads.
    """
    nx = len(x_nodes) - 1
    xc = 0.5 * (x_nodes[1:] + x_nodes[:-1])
    yc = 0.5 * (y_nodes[1:] + y_nodes[:-1])
    ii, jj = np.meshgrid(np.arange(nx), np.arange(len(yc)), indexing="xy")
    ii, jj = ii.ravel(), jj.ravel()
    mask = keep(xc[ii], yc[jj])
    ii, jj = ii[mask], jj[mask]
    node = lambda i, j: j * (nx + 1) + i  # noqa: E731 - local index helper
    quads = np.stack([node(ii, jj), node(ii + 1, jj),
                      node(ii + 1, jj + 1), node(ii, jj + 1)], axis=1)
    used, quads = np.unique(quads, return_inverse=True)
    quads = quads.reshape(-1, 4)
    gx, gy = np.meshgrid(x_nodes, y_nodes, indexing="xy")
    points = np.stack([gx.ravel()[used], gy.ravel()[used],
                       np.zeros(len(used))], axis=1)
    return points, quads


def _mesh_with_sets(points, quads, classify):
    """Build the meshio.Mesh with a ``line`` block and named ``cell_sets``.

    ``classify(mid_x, mid_y, horizontal)`` returns {name: bool mask}.
    """
    lines = boundary_edges(quads)
    mid = 0.5 * (points[lines[:, 0], :2] + points[lines[:, 1], :2])
    d = points[lines[:, 1], :2] - points[lines[:, 0], :2]
    horizontal = np.abs(d[:, 1]) < np.abs(d[:, 0])
    sets = classify(mid[:, 0], mid[:, 1], horizontal)
    empty = np.zeros(0, dtype=int)
    cell_sets = {name: [empty, np.flatnonzero(m)] for name, m in sets.items()}
    return meshio.Mesh(points, [("quad", quads), ("line", lines)],
                       cell_sets=cell_sets)


def square_entry_die_mesh(barrel_width, barrel_length, die_width, die_length,
                          cell_size, grading=None):
    """Quad mesh of the planar square-entry die (barrel + die land).

    Parameters
    ----------
    barrel_width : float
        Barrel width W0 [length].
    barrel_length : float
        Barrel length, inlet to die entry [length].
    die_width : float
        Die land width W [length], 0 < W <= W0.
    die_length : float
        Die land length L [length].
    cell_size : float
        Mean cell edge length [length]; every straight segment of the
        outline gets ceil(segment / cell_size) cells.
    grading : float, optional
        Ratio (>= 1) of the largest to the smallest cell along each segment,
        the smallest cells at the die entry plane x = barrel_length and at
        y = +-W/2 (the re-entrant corners). ``None`` or 1: uniform cells.

    Returns
    -------
    meshio.Mesh
        Quads plus a ``line`` block of boundary edges, with the named sets
        ``inlet``, ``outlet``, ``barrel_wall``, ``entry_wall``, ``die_wall``
        and ``walls`` in ``cell_sets`` (see the module docstring).

    Raises
    ------
    InputError
        On non-positive sizes or a die wider than the barrel.
    """
    for name, value in [("barrel_width", barrel_width),
                        ("barrel_length", barrel_length),
                        ("die_width", die_width), ("die_length", die_length),
                        ("cell_size", cell_size)]:
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a positive length, got "
                             f"{value!r}")
    if die_width > barrel_width:
        raise InputError(f"die_width ({die_width}) must not exceed "
                         f"barrel_width ({barrel_width})")
    if grading is not None and not grading >= 1.0:
        raise InputError(f"grading must be >= 1 (largest/smallest cell), "
                         f"got {grading!r}")
    w0, w = 0.5 * barrel_width, 0.5 * die_width
    x_entry, x_end = barrel_length, barrel_length + die_length
    x_nodes = _join(
        _segment_nodes(0.0, x_entry, cell_size, "end", grading),
        _segment_nodes(x_entry, x_end, cell_size, "start", grading))
    y_nodes = _join(
        _segment_nodes(-w0, -w, cell_size, "end", grading),
        _segment_nodes(-w, w, cell_size, "both", grading),
        _segment_nodes(w, w0, cell_size, "start", grading))
    points, quads = _tensor_quads(
        x_nodes, y_nodes, lambda x, y: (x < x_entry) | (np.abs(y) < w))
    tol = 1e-9 * max(barrel_width, x_end)

    def classify(mx, my, horizontal):
        inlet = ~horizontal & (np.abs(mx) < tol)
        outlet = ~horizontal & (np.abs(mx - x_end) < tol)
        entry = ~horizontal & (np.abs(mx - x_entry) < tol)
        barrel = horizontal & (mx < x_entry)
        die = horizontal & (mx > x_entry)
        return {"inlet": inlet, "outlet": outlet, "barrel_wall": barrel,
                "entry_wall": entry, "die_wall": die,
                "walls": barrel | entry | die}

    return _mesh_with_sets(points, quads, classify)


def rectangle_mesh(width, height, nx, ny, origin=(0.0, 0.0)):
    """Uniform quad mesh of a rectangle (columns for Terzaghi, tests).

    Parameters
    ----------
    width, height : float
        Extent along x and y [length].
    nx, ny : int
        Number of cells along x and y.
    origin : (float, float)
        Lower-left corner [length].

    Returns
    -------
    meshio.Mesh
        Quads plus a ``line`` block with the named sets ``left`` (x = x0),
        ``right``, ``bottom`` (y = y0), ``top`` and ``walls``
        (= bottom + top, for channels along x).
    """
    if not (width > 0 and height > 0):
        raise InputError(f"width and height must be positive, got "
                         f"{width!r}, {height!r}")
    if int(nx) < 1 or int(ny) < 1:
        raise InputError(f"nx and ny must be >= 1, got {nx!r}, {ny!r}")
    x0, y0 = origin
    x_nodes = np.linspace(x0, x0 + width, int(nx) + 1)
    y_nodes = np.linspace(y0, y0 + height, int(ny) + 1)
    points, quads = _tensor_quads(x_nodes, y_nodes,
                                  lambda x, y: np.ones(len(x), bool))
    tol = 1e-9 * max(width, height)

    def classify(mx, my, horizontal):
        bottom = horizontal & (np.abs(my - y0) < tol)
        top = horizontal & (np.abs(my - y0 - height) < tol)
        return {"left": ~horizontal & (np.abs(mx - x0) < tol),
                "right": ~horizontal & (np.abs(mx - x0 - width) < tol),
                "bottom": bottom, "top": top, "walls": bottom | top}

    return _mesh_with_sets(points, quads, classify)
