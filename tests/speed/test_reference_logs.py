"""The flight core flies exactly as it did before the speed work (commit 53f28c6).

tests/speed/reference_logs.npz holds every 25th tick of a 3 s square flight (take-off and first
climb) of each controller on each plant, written by `python -m benchmarks.reference_logs` at that
commit. Every sampled value of today's flight must match to 1e-9 relative (1e-12 absolute for
values that are zero in the reference, e.g. the rates on the ground).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from benchmarks.reference_logs import CONTROLLERS, PLANTS, fly, sampled_table

FIXTURE = Path(__file__).with_name("reference_logs.npz")
RTOL = 1e-9
ATOL = 1e-12


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(FIXTURE) as data:
        return {k: data[k] for k in data.files}


def test_fixture_covers_every_controller_and_plant(reference: dict[str, np.ndarray]) -> None:
    assert sorted(reference) == sorted(f"{c}@{p}" for c in CONTROLLERS for p in PLANTS)
    for table in reference.values():
        assert table.shape[0] == 120 and np.isfinite(table).all()


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_flight_matches_reference(reference: dict[str, np.ndarray], controller: str, plant: str) -> None:
    want = reference[f"{controller}@{plant}"]
    got = sampled_table(fly(controller, plant))
    assert got.shape == want.shape
    bad = ~np.isclose(got, want, rtol=RTOL, atol=ATOL)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        pytest.fail(
            f"{controller} on {plant}: {int(bad.sum())} samples differ; first at sample "
            f"{row} column {col}: {got[row, col]!r} vs reference {want[row, col]!r}"
        )
