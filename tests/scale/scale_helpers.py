"""Helpers for the scale tests (a uniquely named module: `conftest` is ambiguous under xdist)."""

from __future__ import annotations


def register_by_value(module_name: str) -> None:
    """Ship this test module's functions to Ray workers by value: workers cannot import a test
    module (docs/scale.md)."""
    import sys

    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[module_name])
