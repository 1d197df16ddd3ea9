"""The robustness section of docs/reproduction.md: a Monte-Carlo sweep of the four controllers.

    python -m tools.reports.robustness [--runs 200] [--engine serial|ray] [--doc docs/reproduction.md]

Flies `flightcore.sweep` on the spiral cylinder (Table 6.2, 30 s, thesis plant) with the true
mass, the mean wind, its direction and the gust level drawn per run (every controller flies
every run's conditions), then writes the percentile table, the ITAE-distribution and
failure-map figures and the crash counts into the report between the markers below (appended
the first time; `make reproduce` regenerates the rest of the report first). Resumable: the
rows live in --work (default out/robustness), so a killed run continues where it stopped.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from flightcore.sweep import SweepConfig, parse_vary, plot_sweep, run_sweep, summarize, summary_markdown
from tools.templates import render

CONTROLLERS = ("fuzzy-stsmc", "stsmc", "smc", "pid")
SCENARIO = "spiral-cylinder"
VARY = "mass=0.5:1.2,wind=0:6,wind_from=0:360,gust=0:2"
DEFAULT_RUNS = 200
START, END = "<!-- robustness:start -->", "<!-- robustness:end -->"


def record_timing(work: Path, engine: str, flown: int, wall_s: float) -> list[dict[str, Any]]:
    """Append this call's flights and wall time to work/timing.json (when it flew any); return
    every call's record, so the report states what the whole sweep cost."""
    path = work / "timing.json"
    calls: list[dict[str, Any]] = json.loads(path.read_text()) if path.exists() else []
    if flown:
        calls.append({"engine": engine, "flown": flown, "wall_s": wall_s})
        path.write_text(json.dumps(calls, indent=1))
    return calls


def section(
    config: SweepConfig, rows: list[dict[str, Any]], fig_rel: str, calls: list[dict[str, Any]], full_runs: int
) -> str:
    summary = summarize(rows, config.controllers)
    crashed = {s["controller"]: round(s["crashed_pct"] * s["flights"] / 100) for s in summary}
    ranges = ", ".join(f"{v.column} {v.low:g}-{v.high:g}" for v in config.vary)
    timing = "; ".join(
        f"{c['flown']} flights, {c['wall_s']:.0f} s wall on the {c['engine']} engine" for c in calls
    )
    smaller = (
        render("robustness_smaller.md", runs=config.runs, full_runs=full_runs) + "\n"
        if config.runs < full_runs
        else ""
    )
    body = render(
        "robustness.md",
        runs=config.runs,
        n_controllers=len(config.controllers),
        n_flights=len(rows),
        scenario=config.scenario,
        duration_s=config.resolved_duration_s(),
        plant=config.plant,
        seed=config.seed,
        ranges=ranges,
        timing=timing or "(no timing recorded)",
        smaller=smaller,
        summary_table=summary_markdown(summary),
        crashed=", ".join(f"{c} {n}" for c, n in crashed.items()),
        fig_rel=fig_rel,
    )
    # the template ends with a newline: one blank line before the end marker, as after each paragraph
    return f"{START}\n{body}\n{END}"


def splice(doc: Path, text: str) -> None:
    """Replace the marked section of `doc` (or append it)."""
    old = doc.read_text() if doc.exists() else ""
    if START in old and END in old:
        head, rest = old.split(START, 1)
        new = head + text + rest.split(END, 1)[1]
    else:
        new = old.rstrip("\n") + "\n\n" + text + "\n"
    doc.write_text(new)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m tools.reports.robustness", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--runs", type=int, default=DEFAULT_RUNS)
    ap.add_argument("--engine", choices=("serial", "ray"), default="serial")
    ap.add_argument("--cpus", type=int)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--doc", type=Path, default=Path("docs/reproduction.md"))
    ap.add_argument("--work", type=Path, default=Path("out/robustness"))
    args = ap.parse_args(argv)
    config = SweepConfig(SCENARIO, CONTROLLERS, args.runs, parse_vary(VARY), args.seed)
    work = args.work / f"seed{args.seed}"
    t0 = time.perf_counter()
    result = run_sweep(config, work, args.engine, cpus=args.cpus, progress=True)
    calls = record_timing(work, args.engine, result.flown, time.perf_counter() - t0)
    fig_dir = args.doc.parent / "figures"
    plot_sweep(result.rows, config, fig_dir, prefix="robustness")
    splice(args.doc, section(config, result.rows, fig_dir.name, calls, DEFAULT_RUNS))
    print(
        f"robustness: {len(result.rows)} flights ({result.flown} flown now), section written into {args.doc}",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
