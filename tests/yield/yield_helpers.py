"""Helpers shared by the yield/counting tests, imported relatively (`from .yield_helpers import ...`):
`yield` is a keyword, so `tests.yield` cannot be spelt in an import statement."""

from __future__ import annotations

import importlib.util

from survey.synthetic import CanopySpec


def clean_spec(**kw) -> CanopySpec:
    """Bare soil, no blur or leaves: every head is whole and separable (for exact seam tests)."""
    base = dict(
        leaf_cover=0.0,
        occluding_leaf_fraction=0.0,
        blur_sigma_px=(0.0, 0.0),
        brightness=(1.0, 1.0),
        noise_sigma=0.0,
        heads_per_m2=0.0,
    )
    base.update(kw)
    return CanopySpec(**base)


def vision_available() -> bool:
    # find_spec, not import: importing ultralytics before survey.counting.offline would let it
    # probe the network.
    return all(importlib.util.find_spec(m) is not None for m in ("torch", "ultralytics"))
