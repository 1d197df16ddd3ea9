"""Benchmark: fuzzy evaluations per second, ours (`fast.FastScheduler`) against scikit-fuzzy's
`ControlSystemSimulation`, measured side by side in one run on the same systems and inputs.

    python -m benchmarks.fuzzy [--json]

`benchmarks.suite` (make bench) imports `fuzzy_benchmark()` and prints its rows with the rest.
Inputs are fresh uniform random floats over the whole universe, so skfuzzy's cache never hits
(a control loop never repeats an input exactly). Each figure is the median of `repeats` timings.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import time
import warnings
from typing import Any

from flightcore.fuzzy.config import FuzzyConfig, load_config
from flightcore.fuzzy.fast import FastScheduler, fast_schedulers
from flightcore.fuzzy.systems import SkfuzzyScheduler


def _rate_ours(fast: FastScheduler, xs: list[float], repeats: int) -> float:
    ev = fast.evaluate3 if len(fast.spec.outputs) == 3 else fast.evaluate2
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for x in xs:
            ev(x)
        rates.append(len(xs) / (time.perf_counter() - t0))
    return statistics.median(rates)


def _rate_skfuzzy(sk: SkfuzzyScheduler, xs: list[float], repeats: int) -> float:
    sim, name = sk.sim, sk.spec.input.name
    outs = sk.spec.output_names
    rates = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # skfuzzy 0.5 on NumPy >= 2.4
        for r in range(repeats):
            chunk = xs[r::repeats]
            t0 = time.perf_counter()
            for x in chunk:
                sim.input[name] = x
                sim.compute()
                for o in outs:
                    sim.output[o]
            rates.append(len(chunk) / (time.perf_counter() - t0))
    return statistics.median(rates)


def fuzzy_benchmark(
    config: FuzzyConfig | None = None,
    repeats: int = 5,
    n_skfuzzy: int = 300,
    n_ours: int = 100_000,
    systems: tuple[str, ...] = ("x-pid", "x-st"),
    quick: bool = False,
) -> list[dict[str, Any]]:
    """One row per system: evaluations/s (median of `repeats`) for ours and for skfuzzy, ratio.

    quick: 3 repeats of 100 skfuzzy / 20,000 own evaluations (a smoke run of `make bench`)."""
    if quick:
        repeats, n_skfuzzy, n_ours = 3, 100, 20_000
    cfg = config if config is not None else load_config()
    fast = fast_schedulers(cfg)
    rows = []
    # The shipped universe, and a coarse 101-point one (skfuzzy's cost grows with the universe;
    # ours does not), so the ratio is not an artefact of a fine grid.
    cases = [(name, cfg.universe_points) for name in systems] + [(systems[0], 101)]
    for name, points in cases:
        f = fast[name]
        sk = SkfuzzyScheduler(f.spec, points)
        rng = random.Random(12345)
        lo, hi = f.spec.input.lo, f.spec.input.hi
        xs_sk = [rng.uniform(lo, hi) for _ in range(n_skfuzzy * repeats)]
        xs_ours = [rng.uniform(lo, hi) for _ in range(n_ours)]
        ours = _rate_ours(f, xs_ours, repeats)
        ref = _rate_skfuzzy(sk, xs_sk, repeats)
        rows.append(
            {
                "benchmark": f"fuzzy {name} (1 in, {len(f.spec.outputs)} out, "
                f"{len(f.spec.input.labels)} rules)",
                "skfuzzy_universe_points": points,
                "ours_evals_per_s": ours,
                "skfuzzy_evals_per_s": ref,
                "ours_us_per_eval": 1e6 / ours,
                "skfuzzy_us_per_eval": 1e6 / ref,
                "ratio": ours / ref,
                "target_ratio": 500.0,
                "ok": ours / ref >= 500.0,
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="fuzzy evaluator benchmark (ours vs scikit-fuzzy)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = fuzzy_benchmark()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    from tabulate import tabulate

    print(
        tabulate(
            [
                [
                    r["benchmark"],
                    r["skfuzzy_universe_points"],
                    f"{r['ours_evals_per_s']:,.0f}",
                    f"{r['skfuzzy_evals_per_s']:,.0f}",
                    f"{r['ratio']:,.0f}x",
                    "yes" if r["ok"] else "NO",
                ]
                for r in rows
            ],
            headers=["system", "skfuzzy universe", "ours evals/s", "skfuzzy evals/s", "ratio", ">= 500x"],
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
