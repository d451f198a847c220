"""Pure-numpy master core."""
