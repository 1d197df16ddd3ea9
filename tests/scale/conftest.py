"""One Ray cluster for the whole session (ray.cluster_utils.Cluster: a 2-CPU head node, so the
node-loss test can add and remove a node), shared by every test that asks for `ray_cluster`.

Tests that use it carry ``xdist_group("ray")`` (pyproject runs xdist with --dist loadgroup), so
under ``pytest -n 2`` they all land in one worker and one cluster starts, not two.
"""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session")
def ray_cluster():
    ray = pytest.importorskip("ray", reason="the scale extra (ray) is not installed")
    from ray.cluster_utils import Cluster

    from flightcore.engine import RAY_ENV_DEFAULTS

    for k, v in {**RAY_ENV_DEFAULTS, "RAY_AUTH_MODE": "disabled"}.items():
        os.environ.setdefault(k, v)
    cluster = Cluster(
        initialize_head=True, head_node_args={"num_cpus": 2, "num_gpus": 0, "include_dashboard": False}
    )
    ray.init(address=cluster.address, log_to_driver=False, configure_logging=False)
    try:
        yield cluster
    finally:
        ray.shutdown()
        cluster.shutdown()
