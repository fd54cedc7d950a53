"""The planar square-entry die (seed figure 6.1) for particles and fluid.

One geometry object yields both the LAMMPS setup (frozen wall particles, the
box, regions for insertion and outlet) and the fluid-domain mesh
(:func:`pastex.geometries.die_mesh.square_entry_die_mesh`), so the pressure
solver and the particles share one domain.

Coordinates: flow along +x; the barrel spans x in [0, barrel_length],
|y| <= W0/2; the die land x in [barrel_length, barrel_length + die_length],
|y| <= W/2; the depth z in [0, depth] is periodic. Walls are layers of frozen
spheres of diameter ``wall_diameter`` on a hexagonal lattice (area fraction
0.91 of touching spheres: "bumpy" walls, seed section 6.2.2) whose surfaces lie
on the nominal wall planes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pastex.errors import InputError


@dataclass(frozen=True)
class SquareEntryDie:
    """Planar square-entry die.

    Parameters
    ----------
    barrel_width : float
        W0 [d].
    barrel_length : float
        Inlet (x = 0) to die entry [d].
    die_width : float
        W [d].
    die_length : float
        Die land length L [d].
    depth : float
        Periodic depth in z [d].
    wall_diameter : float
        Diameter of the frozen wall spheres [d].
    """

    barrel_width: float
    barrel_length: float
    die_width: float
    die_length: float
    depth: float
    wall_diameter: float = 0.5

    def validate(self, prefix: str = "die", largest: float = 1.5) -> None:
        """Raise InputError for impossible geometry (names the key)."""
        for key in ("barrel_width", "barrel_length", "die_width", "die_length", "depth"):
            v = getattr(self, key)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{prefix}.{key} = {v!r} must be a positive length")
        if self.die_width >= self.barrel_width:
            raise InputError(f"{prefix}.die_width = {self.die_width} must be smaller than "
                             f"{prefix}.barrel_width = {self.barrel_width}")
        if self.die_width < 3 * largest:
            raise InputError(f"{prefix}.die_width = {self.die_width} is below 3 large "
                             f"diameters ({3 * largest:g} d): the entry would clog")
        if self.depth < largest:
            raise InputError(f"{prefix}.depth = {self.depth} must be at least one large "
                             f"particle diameter ({largest:g} d)")

    @property
    def x_entry(self) -> float:
        """x of the die entry plane [d]."""
        return self.barrel_length

    @property
    def x_exit(self) -> float:
        """x of the die exit [d]."""
        return self.barrel_length + self.die_length

    @property
    def contraction_ratio(self) -> float:
        """W0 / W [-]."""
        return self.barrel_width / self.die_width

    # -- fluid mesh --------------------------------------------------------
    def fluid_mesh(self, cell_size: float, grading: float | None = None):
        """Quad mesh of the fluid domain with named boundary sets (meshio)."""
        from pastex.geometries.die_mesh import square_entry_die_mesh

        return square_entry_die_mesh(self.barrel_width, self.barrel_length, self.die_width,
                                     self.die_length, cell_size, grading=grading)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Whether points (n, >=2) lie in the barrel or the die land."""
        x, y = points[:, 0], np.abs(points[:, 1])
        barrel = (x >= 0) & (x <= self.x_entry) & (y <= 0.5 * self.barrel_width)
        die = (x > self.x_entry) & (x <= self.x_exit) & (y <= 0.5 * self.die_width)
        return barrel | die

    # -- walls ---------------------------------------------------------------
    def _layer(self, u0: float, u1: float, n_axis: int, plane: float, u_axis: int) -> np.ndarray:
        """Hexagonal layer of wall spheres on a plane, spanning u in [u0, u1] and z."""
        dw = self.wall_diameter
        nz = max(1, int(round(self.depth / dw)))
        dz = self.depth / nz  # whole number of rows across the periodic depth
        row = dz * math.sqrt(3.0) / 2.0
        nu = max(1, int(math.floor((u1 - u0) / row)) + 1)
        iu, iz = np.meshgrid(np.arange(nu), np.arange(nz), indexing="ij")
        u = u0 + iu * (u1 - u0) / max(1, nu - 1) if nu > 1 else np.full_like(iu, u0, float)
        z = (iz + 0.5 * (iu % 2)) * dz
        pts = np.zeros((iu.size, 3))
        pts[:, u_axis] = np.ravel(u)
        pts[:, n_axis] = plane
        pts[:, 2] = np.mod(np.ravel(z), self.depth)
        return pts

    def wall_sites(self, back_wall: bool = True, x_back: float = 0.0) -> np.ndarray:
        """Centres of the frozen wall spheres (n, 3) [d].

        Parameters
        ----------
        back_wall : bool
            Close the barrel at ``x_back`` (force drive); a ram drive has its
            own moving plate instead.
        x_back : float
            Upstream end of the barrel walls [d] (a ram starts behind x = 0).
        """
        r = 0.5 * self.wall_diameter
        h0, h = 0.5 * self.barrel_width, 0.5 * self.die_width
        xe, xx = self.x_entry, self.x_exit
        layers = []
        for s in (1.0, -1.0):
            layers.append(self._layer(x_back - r, xe + r, 1, s * (h0 + r), 0))   # barrel
            layers.append(self._layer(h + r, h0 + r, 0, xe + r, 1) * [1, s, 1])   # entry face
            layers.append(self._layer(xe + r, xx, 1, s * (h + r), 0))            # die land
        if back_wall:
            layers.append(self._layer(-h0 - r, h0 + r, 0, x_back - r, 1))
        return np.concatenate(layers)

    def ram_sites(self, x_face: float) -> np.ndarray:
        """Centres of the ram plate spheres (face at ``x_face``) [d]."""
        r = 0.5 * self.wall_diameter
        h0 = 0.5 * self.barrel_width
        return self._layer(-h0 + r, h0 - r, 0, x_face - r, 1)

    def box(self, x_back: float = 0.0) -> tuple[tuple[float, float], ...]:
        """LAMMPS box bounds ((xlo, xhi), (ylo, yhi), (zlo, zhi)) [d]."""
        pad = 2.0 * self.wall_diameter + 1.0
        h0 = 0.5 * self.barrel_width
        return ((x_back - pad, self.x_exit + max(4.0, self.die_width)),
                (-h0 - pad, h0 + pad), (0.0, self.depth))


#: presets: small dies for tests and the seed's dimensions (seed figure 6.1)
PRESETS = {
    "small": dict(barrel_width=24.0, barrel_length=36.0, die_width=8.0, die_length=8.0, depth=3.0),
    "medium": dict(barrel_width=32.0, barrel_length=48.0, die_width=8.0, die_length=16.0, depth=3.0),
    "seed": dict(barrel_width=100.0, barrel_length=300.0, die_width=20.0, die_length=160.0, depth=5.0),
}
