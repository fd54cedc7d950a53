"""pastex.coupling."""
