"""Controller registry: name -> factory(params, **options) -> Controller.

Built in: 'stsmc', 'smc' (`cascade.CascadeController`) and 'pid' (`pid.CascadePid`). A plug-in
package registers more names either when it is imported, by calling `register_controller`, or
by defining `register_controllers(register)`, which the registry calls after importing it.
The registry imports the optional plug-ins (`PLUGIN_MODULES`: the fuzzy package
`flightcore.fuzzy`, the 'fuzzy-stsmc' controller) lazily, the first time a name is not found
or the names are listed, so `flightcore sim --controller stsmc` never loads scikit-fuzzy.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from flightcore.control.base import Controller
from flightcore.control.cascade import CascadeController
from flightcore.control.pid import CascadePid
from flightcore.params import VehicleParams

Factory = Callable[..., Controller]

# The controller a vehicle flies unless told otherwise (`sitl run`, and the flight core's own
# vehicle entry points): the thesis's cascaded fuzzy STSMC (issue 13, docs/fuzzy.md).
DEFAULT_CONTROLLER = "fuzzy-stsmc"

# Optional modules that register controllers on import (missing ones are simply skipped).
PLUGIN_MODULES: tuple[str, ...] = ("flightcore.fuzzy",)

_FACTORIES: dict[str, Factory] = {}
_plugins_loaded = False


class UnknownControllerError(ValueError):
    """No controller is registered under that name."""


def register_controller(name: str, factory: Factory, *, replace: bool = False) -> None:
    """Register `factory(params, **options)` under `name` (lower-case, e.g. 'fuzzy-stsmc')."""
    if not isinstance(name, str) or not name or name != name.strip().lower():
        raise ValueError(f"controller name must be a non-empty lower-case string, got {name!r}")
    if not callable(factory):
        raise TypeError(f"factory for {name!r} must be callable, got {factory!r}")
    if name in _FACTORIES and not replace and _FACTORIES[name] is not factory:
        raise ValueError(f"controller {name!r} is already registered")
    _FACTORIES[name] = factory


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for module in PLUGIN_MODULES:
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            # only "the plug-in is not there (yet)"; a plug-in with a broken import is an error
            if exc.name is not None and module.startswith(exc.name):
                continue
            raise
        hook = getattr(mod, "register_controllers", None)
        if callable(hook):
            hook(register_controller)


def controller_names() -> tuple[str, ...]:
    """Every registered controller name (built-ins first, then plug-ins), loading plug-ins."""
    _load_plugins()
    return tuple(_FACTORIES)


def has_controller(name: str) -> bool:
    """Whether `name` is registered (loads the plug-ins only if it is not a built-in)."""
    if name not in _FACTORIES:
        _load_plugins()
    return name in _FACTORIES


def make_controller(name: str, params: VehicleParams, **options: Any) -> Controller:
    """Build the controller registered as `name` for the nominal vehicle `params`.

    options go to the factory (e.g. outer_rate_hz, inner_rate_hz, gains, axis_gains,
    gain_schedule for 'stsmc').
    """
    if name not in _FACTORIES:
        _load_plugins()
    if name not in _FACTORIES:
        raise UnknownControllerError(f"unknown controller {name!r}; available: {', '.join(_FACTORIES)}")
    return _FACTORIES[name](params, **options)


def _smc(params: VehicleParams, **options: Any) -> Controller:
    return CascadeController(params, "smc", **options)


def _stsmc(params: VehicleParams, **options: Any) -> Controller:
    return CascadeController(params, "stsmc", **options)


register_controller("stsmc", _stsmc)
register_controller("smc", _smc)
register_controller("pid", CascadePid)
