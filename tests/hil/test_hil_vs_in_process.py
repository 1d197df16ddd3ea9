"""HIL over TCP flies like the same flight in-process (LoopbackPort: same simulated vehicle,
seed and autopilot, no wire), and two TCP flights with one seed give bit-identical logs.
(The 30 s spiral numbers in docs/hil_results.md come from `python -m tools.reports.hil_study`.)"""

from __future__ import annotations

import numpy as np
import pytest

from tools.reports.hil_study import fly, itae_by_axis


@pytest.mark.slow
def test_tcp_tracking_within_10_percent_of_in_process():
    tcp = fly("thesis", "spiral-cylinder", 8.0, transport="tcp", controller="stsmc", settle_s=2.0)
    loop = fly("thesis", "spiral-cylinder", 8.0, transport="loopback", controller="stsmc", settle_s=2.0)
    a, b = itae_by_axis(tcp), itae_by_axis(loop)
    for axis in ("x", "y", "z", "psi"):
        assert a[axis] == pytest.approx(b[axis], rel=0.10), axis
    assert tcp.autopilot_counters["replies"] == tcp.autopilot_counters["sensors"] == 2501
    # one step per reply (the last reply steps once more after the autopilot stops)
    assert tcp.server_counters["lockstep_steps"] == 2501 and tcp.server_counters["timeout_steps"] == 0


@pytest.mark.slow
def test_two_tcp_flights_with_one_seed_are_bit_identical():
    a = fly("thesis", "spiral-cylinder", 2.0, transport="tcp", controller="stsmc", seed=5, settle_s=1.0)
    b = fly("thesis", "spiral-cylinder", 2.0, transport="tcp", controller="stsmc", seed=5, settle_s=1.0)
    for k in a.client:
        assert np.array_equal(a.client[k], b.client[k], equal_nan=True), k
    for k in a.truth:
        assert np.array_equal(a.truth[k], b.truth[k]), k
    c = fly("thesis", "spiral-cylinder", 2.0, transport="tcp", controller="stsmc", seed=6, settle_s=1.0)
    assert not np.array_equal(a.truth["position"], c.truth["position"])  # the seed matters
