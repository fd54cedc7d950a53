"""pastex.geometries."""
