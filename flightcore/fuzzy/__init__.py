"""Fuzzy gain scheduling of the super-twisting SMC (thesis Section 4.4, Tables 4.1 and 4.2).

Modules:
  config    -- membership ranges (ranges.toml), validated at load (Kd's lowest set > 0, docs/thesis.md slip 4)
  systems   -- the 12 Mamdani systems defined with scikit-fuzzy (the reference definition)
  fast      -- exact evaluation tabulated for the 1 kHz loop (checked against scikit-fuzzy)
  schedule  -- FuzzyGainSchedule, the control.base.GainSchedule the STSMC calls every tick
  controller-- the 'fuzzy-stsmc' controller (STSMC cascade + FuzzyGainSchedule)
(The membership-function figures are drawn by `tools.docs.fuzzy_plots`, the evaluations/s against
ControlSystemSimulation measured by `benchmarks.fuzzy`: neither is runtime code.)

Importing this package does not import scikit-fuzzy (only `systems` needs it, lazily).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from flightcore.control.cascade import CascadeController
    from flightcore.params import VehicleParams


def _factory(params: VehicleParams, **options: Any) -> CascadeController:
    from flightcore.fuzzy.controller import make_fuzzy_stsmc

    return make_fuzzy_stsmc(params, **options)


def register_controllers(register: Callable[..., None]) -> None:
    """Hook called by `flightcore.control.registry`: registers 'fuzzy-stsmc'."""
    register("fuzzy-stsmc", _factory)
