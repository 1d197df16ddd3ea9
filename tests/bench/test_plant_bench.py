"""plant_step_benchmark runs and reports both plants (no timing thresholds here)."""

from benchmarks.plant import plant_step_benchmark


def test_benchmark_reports_both_plants():
    res = plant_step_benchmark(steps=200, repeats=1)
    assert set(res) == {"thesis", "full"}
    assert all(v > 0 for v in res.values())
