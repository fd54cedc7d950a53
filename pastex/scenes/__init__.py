"""pastex.scenes."""
