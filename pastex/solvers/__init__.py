"""pastex.solvers."""
