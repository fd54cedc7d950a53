"""pastex.geometries."""

from pastex.geometries.die_mesh import rectangle_mesh, square_entry_die_mesh

__all__ = ["square_entry_die_mesh", "rectangle_mesh"]
