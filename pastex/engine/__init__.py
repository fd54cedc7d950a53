"""pastex.engine."""
