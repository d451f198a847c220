"""Analyses that are not the product's runtime: the seed paper's measurement protocol (protocol), its end-to-end
evaluation behind `cdpr paper` (evaluation), and the plots the commands draw (plots)."""
