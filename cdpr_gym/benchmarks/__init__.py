"""Benchmark scripts behind `cdpr bench` and `cdpr hw bench`."""
