"""pastex.bb."""
