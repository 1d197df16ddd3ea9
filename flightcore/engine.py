"""Where batch work runs: in this process (`serial`, the embedded default, no engine at all) or on
Ray (`ray`: a local cluster the project starts, or an existing one by address / ``RAY_ADDRESS``).

One facade for both workloads (the Monte-Carlo sweep, `flightcore.sweep`, and batch counting,
`survey.batch`): the same worker function or class runs on either engine, so a row computed
serially is the row Ray computes. Ray is an optional dependency (the `scale` extra); the serial
engine never imports it.

Local clusters follow docs/scale.md: fixed ``num_cpus`` (default: this machine's), no dashboard,
no usage stats; `ray_session` reuses a cluster that is already up in this process (the test
suite's one-per-session cluster) and shuts down only one it started.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from itertools import islice
from typing import Any, TypeVar

ENGINES = ("serial", "ray")
# Set before a local cluster starts, unless the caller already set them (docs/scale.md).
RAY_ENV_DEFAULTS = {"RAY_USAGE_STATS_ENABLED": "0", "YOLO_OFFLINE": "1"}

T = TypeVar("T")
R = TypeVar("R")


class EngineError(RuntimeError):
    """The engine cannot run: Ray missing, bad engine name, cluster unreachable."""


def check_engine(name: str) -> str:
    if name not in ENGINES:
        raise EngineError(f"unknown engine {name!r}; engines: {', '.join(ENGINES)}")
    return name


def import_ray() -> Any:
    """The ray module, or an `EngineError` that says how to install it."""
    try:
        import ray
    except ImportError as exc:
        raise EngineError(
            f"--engine ray needs Ray: pip install -e '.[scale]' ({type(exc).__name__}: {exc})"
        ) from None
    return ray


@contextmanager
def ray_session(
    address: str | None = None, num_cpus: int | None = None, num_gpus: int | None = None
) -> Iterator[Any]:
    """Yield the ray module with a cluster connected: the one already initialised in this
    process, the one at `address` (``ray://host:10001`` or ``auto``; default ``RAY_ADDRESS``),
    or a new local one with `num_cpus` (default: every CPU here). Shuts down what it started."""
    ray = import_ray()
    if ray.is_initialized():
        yield ray
        return
    for k, v in RAY_ENV_DEFAULTS.items():
        os.environ.setdefault(k, v)
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address is None:  # a throw-away local cluster: no token to keep (docs/scale.md)
        os.environ.setdefault("RAY_AUTH_MODE", "disabled")
    logging.getLogger("ray.data").setLevel(logging.WARNING)
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    if address is None:  # a local cluster: its size is ours to fix
        kwargs.update(num_cpus=num_cpus or os.cpu_count() or 1, num_gpus=num_gpus or 0)
    try:
        # "local": always a new cluster. With address=None, ray.init attaches to whatever cluster
        # another process on this machine last started (/tmp/ray/ray_current_cluster) and then
        # refuses num_cpus; a shared machine's other jobs must never be joined by accident.
        ray.init(address="local" if address is None else address, **kwargs)
    except Exception as exc:  # ConnectionError, RuntimeError, ValueError from a bad address
        raise EngineError(
            f"cannot start or reach a Ray cluster{f' at {address}' if address else ''}: {exc}"
        ) from exc
    try:
        yield ray
    finally:
        ray.shutdown()


def cluster_cpus(ray: Any) -> int:
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def _apply(fn: Callable[[T], R], item: T) -> R:
    return fn(item)


def ray_map_unordered(
    ray: Any, fn: Callable[[T], R], items: Iterable[T], window: int | None = None, max_retries: int = 3
) -> Iterator[tuple[T, R]]:
    """(item, fn(item)) as each Ray task finishes, at most `window` in flight (default 4x the
    cluster's CPUs): bounded memory for any number of items. A task whose worker dies is retried
    up to `max_retries` times by Ray (system failures; exceptions raised by `fn` are not retried
    and propagate)."""
    remote = ray.remote(num_cpus=1, max_retries=max_retries)(_apply)
    fn_ref = ray.put(fn)  # shipped once, not with every task
    window = window or 4 * cluster_cpus(ray)
    it = iter(items)
    pending: dict[Any, T] = {}

    def submit(n: int) -> None:
        for item in islice(it, n):
            pending[remote.remote(fn_ref, item)] = item

    submit(window)
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            item = pending.pop(ref)
            yield item, ray.get(ref)
        submit(len(done))
