"""Controllers on the EKF estimate of `sitl run` (issue 13): `python -m tools.reports.controller_report`.

Flies whole vehicles in process (no sockets): plant at 1 kHz, px4-sitl sensor noise, the EKF,
the commander flying a MAVLink mission, the controller under test. Two sets:

* survey: the Table 6.1 survey (`sitl.missions.thesis_survey_mission`, the mission `sitl run`
  flies for the thesis), full plant, no wind, seeds 0-5, fuzzy-stsmc against the fixed-gain
  STSMC (issue 13's must-show);
* held-out: a 6 m square at 2 m/s in 3 m/s gusty wind (from 250 deg, gusts 1 m/s rms), every
  controller (fuzzy-stsmc, stsmc, smc, pid), both plants, seed 21. No search ever flew these
  seeds, missions or winds.

Per flight: the true position's tracking error while flying the mission (RMS and max, m;
`sitl.flight_log.tracking_error`, AUTO_MISSION rows) and the chattering of U1-U4 (total
variation per second of the commands logged at `LOG_RATE_HZ`, over the same rows). Writes JSON
(`--out`, default docs/reproduction_ekf.json) and its tables as Markdown beside it
(docs/reproduction_ekf.md); `python -m tools.reports.reproduce --ekf FILE` puts the verdicts into
docs/reproduction.md. `--jobs N` flies N vehicles at once (one process each).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from sitl.config import AppConfig, WindConfig

LOG_RATE_HZ = 250.0
SURVEY_SEEDS = (0, 1, 2, 3, 4, 5)
SURVEY_CONTROLLERS = ("fuzzy-stsmc", "stsmc")
HELD_OUT_SEEDS = (21,)
HELD_OUT_CONTROLLERS = ("fuzzy-stsmc", "stsmc", "smc", "pid")
HELD_OUT_WIND = WindConfig(3.0, 250.0, 1.0)
SURVEY_LIMIT_S = 260.0


def fly_mission(
    controller: str, plant: str, seed: int, mission: str, wind: WindConfig = WindConfig()
) -> dict[str, Any]:
    """One in-process flight; returns its tracking error and chattering (module docstring)."""
    from flightcore.api.vehicle import FlightMode
    from flightcore.metrics import total_variation_per_s
    from sitl.app import VehicleApp
    from sitl.flight_log import tracking_error
    from sitl.missions import square_mission, thesis_survey_mission

    cfg = AppConfig(
        speed=0.0,
        seed=seed,
        controller=controller,
        plant=plant,
        network=False,
        status_interval_s=0.0,
        estimator="ekf",
        sensor_noise="px4-sitl",
        wind=wind,
        log_rate_hz=LOG_RATE_HZ,
    )
    app = VehicleApp(cfg, status_stream=None, record=True)
    t0 = time.process_time()
    with app:
        app.run_until(3.0)  # EKF alignment
        frame = app.commander.frame
        items = thesis_survey_mission(frame) if mission == "survey" else square_mission(frame, 6.0)
        app.commander.set_mission(items)
        if app.commander.start_mission().result != 0:
            raise RuntimeError(f"{controller}: mission refused")
        app.run_until(SURVEY_LIMIT_S if mission == "survey" else 40.0, until=lambda: not app.commander.armed)
    log = app.log_arrays()
    err = tracking_error(log, FlightMode.AUTO_MISSION)
    names = [str(n) for n in log["mode_names"]]
    sel = log["mode"] == names.index(FlightMode.AUTO_MISSION.name)
    finite = np.isfinite(log["u"]).all(axis=1)
    tv = np.atleast_1d(total_variation_per_s(log["t"][sel & finite], log["u"][sel & finite]))  # per input
    return {
        "controller": controller,
        "plant": plant,
        "seed": seed,
        "mission": mission,
        "rms_m": err.rms_m,
        "max_m": err.max_m,
        "tv_per_s": [float(v) for v in tv],
        "nonfinite_u_rows": int((sel & ~finite).sum()),
        "finished": not app.commander.armed,
        "cpu_s": time.process_time() - t0,
    }


def _fly_job(job: tuple) -> dict[str, Any]:
    return fly_mission(*job)


def run(quick: bool = False, say: Callable[[str], None] = print, jobs_n: int = 1) -> dict[str, Any]:
    rows: list[dict[str, Any]] = []
    seeds = SURVEY_SEEDS[:1] if quick else SURVEY_SEEDS
    jobs = [(c, "full", s, "survey", WindConfig()) for s in seeds for c in SURVEY_CONTROLLERS]
    jobs += [
        (c, p, s, "square", HELD_OUT_WIND)
        for p in ("full", "thesis")
        for s in (HELD_OUT_SEEDS[:1] if quick else HELD_OUT_SEEDS)
        for c in HELD_OUT_CONTROLLERS
    ]
    if jobs_n > 1:
        from multiprocessing import get_context

        pool = get_context("spawn").Pool(jobs_n)
        results: Iterator[dict[str, Any]] = pool.imap(_fly_job, jobs)
    else:
        pool, results = None, map(_fly_job, jobs)
    for k, r in enumerate(results, 1):
        rows.append(r)
        say(
            f"[{k:2d}/{len(jobs)}] {r['mission']:6s} {r['plant']:6s} seed {r['seed']:2d} "
            f"{r['controller']:12s} rms {r['rms_m']:.3f} m  TV/s "
            + " ".join(f"{v:.3g}" for v in r["tv_per_s"])
            + f"  ({r['cpu_s']:.0f} s cpu)"
        )
    if pool is not None:
        pool.close()
        pool.join()
    return {
        "log_rate_hz": LOG_RATE_HZ,
        "survey_seeds": list(seeds),
        "held_out_seeds": list(HELD_OUT_SEEDS[:1] if quick else HELD_OUT_SEEDS),
        "held_out_wind": {
            "speed_m_s": HELD_OUT_WIND.speed_m_s,
            "from_deg": HELD_OUT_WIND.from_deg,
            "gust_m_s": HELD_OUT_WIND.gust_m_s,
        },
        "quick": quick,
        "flights": rows,
    }


def survey_verdict(data: dict[str, Any]) -> dict[str, Any]:
    """fuzzy-stsmc against stsmc on the survey: per seed and the medians."""
    by = {(r["controller"], r["seed"]): r for r in data["flights"] if r["mission"] == "survey"}
    seeds = sorted({s for _, s in by})
    out: dict[str, Any] = {"seeds": seeds, "per_seed": []}
    for s in seeds:
        f, b = by.get(("fuzzy-stsmc", s)), by.get(("stsmc", s))
        if f and b:
            out["per_seed"].append(
                {
                    "seed": s,
                    "rms_fuzzy": f["rms_m"],
                    "rms_stsmc": b["rms_m"],
                    "tv_fuzzy": f["tv_per_s"],
                    "tv_stsmc": b["tv_per_s"],
                }
            )
    ps = out["per_seed"]
    if ps:
        out["rms_median"] = {c: statistics.median(p[f"rms_{c}"] for p in ps) for c in ("fuzzy", "stsmc")}
        out["tv_median"] = {
            c: [statistics.median(p[f"tv_{c}"][i] for p in ps) for i in range(4)] for c in ("fuzzy", "stsmc")
        }
        out["rms_wins"] = sum(p["rms_fuzzy"] <= p["rms_stsmc"] for p in ps)
        out["tv_wins"] = [sum(p["tv_fuzzy"][i] <= p["tv_stsmc"][i] for p in ps) for i in range(4)]
    return out


EKF_BEGIN = "<!-- EKF section: python -m tools.reports.controller_report -->"
EKF_END = "<!-- end of EKF section -->"


def _update_report(report: Path, data: dict[str, Any]) -> None:
    """Put the EKF section into the reproduction report between its markers (appended before
    "How the gains were chosen" when the report has none), so the report holds the flights of
    both generators whichever ran last."""
    from tools.reports.reproduce import ekf_markdown

    block = f"{EKF_BEGIN}\n{ekf_markdown(data)}{EKF_END}"
    text = report.read_text()
    if EKF_BEGIN in text and EKF_END in text:
        a, rest = text.split(EKF_BEGIN, 1)
        text = a + block + rest.split(EKF_END, 1)[1]
    else:
        anchor = "## How the gains were chosen"
        text = (
            text.replace(anchor, block + "\n\n" + anchor, 1) if anchor in text else text + "\n" + block + "\n"
        )
    report.write_text(text)


def ekf_page(data: dict[str, Any]) -> str:
    """docs/reproduction_ekf.md: the report's EKF section under its own title
    (docs/templates/controller_ekf.md)."""
    from tools.reports.reproduce import ekf_markdown
    from tools.templates import render

    body = ekf_markdown(data).split("\n", 1)[1]  # the section without its heading line
    return render("controller_ekf.md", ekf_body=body).removesuffix("\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m tools.reports.controller_report", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--out", type=Path, default=Path("docs/reproduction_ekf.json"))
    ap.add_argument("--quick", action="store_true", help="one seed of each set (smoke run)")
    ap.add_argument("--jobs", type=int, default=1, help="vehicles flown at once (processes)")
    ap.add_argument(
        "--report",
        type=Path,
        default=Path("docs/reproduction.md"),
        help="reproduction report whose EKF section to update (if it exists)",
    )
    args = ap.parse_args(argv)
    data = run(args.quick, say=lambda m: print(m, file=sys.stderr, flush=True), jobs_n=max(1, args.jobs))
    data["survey_verdict"] = survey_verdict(data)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=1, default=float))
    md = args.out.with_suffix(".md")
    md.write_text(ekf_page(data))
    print(f"wrote {args.out} and {md}", file=sys.stderr)
    if args.report is not None and args.report.exists():
        _update_report(args.report, data)
        print(f"updated the EKF section of {args.report}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
