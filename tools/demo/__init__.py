"""Demos run from a checkout (`make demo-yield`)."""
