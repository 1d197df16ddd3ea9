"""`make reproduce` / `python -m tools.reports.reproduce`: fly every scenario of the thesis's
Chapter 6 with smc, stsmc, fuzzy-stsmc and pid on the thesis plant and the full plant, and write
the reproduction report `docs/reproduction.md` (+ `docs/reproduction.json`, figures in
`docs/figures/`). Nothing in the report is typed by hand: every number comes from these flights
or from the thesis constants below (Table 6.2, Section 6.2.3), quoted with their source.

    python -m tools.reports.reproduce [--out docs] [--plants thesis,full] [--quick]

`--quick` cuts every flight to 12 s (a smoke run of the pipeline, not a result).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from tabulate import tabulate

from flightcore.experiment import FlightSpec, fly
from flightcore.loop import SimLog
from flightcore.metrics import AXES, INPUTS, tracking_error
from flightcore.params import VehicleParams
from flightcore.plots import save_figure
from flightcore.scenarios import SCENARIOS
from tools.templates import render

if TYPE_CHECKING:
    from flightcore.control.gains import StsmcAxisGains

CONTROLLERS: tuple[str, ...] = ("smc", "stsmc", "fuzzy-stsmc", "pid")
PLANTS: tuple[str, ...] = ("thesis", "full")
SCENARIO_ORDER: tuple[str, ...] = (
    "spiral-infinity",
    "square",
    "square-disturbed",
    "spiral-cylinder",
    "spiral-cylinder-heavy",
)

# Table 6.2 of the thesis: ITAE over 30 s on the spiral cylinder.
THESIS_ITAE = {
    "smc": {"x": 10.43, "y": 10.3, "z": 1.981, "phi": 5.469, "theta": 1.702, "psi": 9.33},
    "fuzzy-stsmc": {"x": 3.495, "y": 1.868, "z": 0.583, "phi": 4.354, "theta": 1.162, "psi": 3.023},
}
# Section 6.2.3 (text of Figs 6.8-6.10): effect of the disturbance on the fuzzy STSMC.
THESIS_DISTURBANCE = {"dip_m": 0.2, "recover_s": 2.5, "x_pitch_pulse_m": 0.02, "y_roll_pulse_m": 0.1}
# The pulses of the `thesis` disturbance (docs/thesis.md; sitl.plant.disturbance.thesis_disturbance).
PUSH_S = (15.0, 22.0)
PITCH_PULSE_S = (65.0, 70.0)
ROLL_PULSE_S = (90.0, 98.0)
RECOVERY_BAND_M = 0.05
PULSE_TAIL_S = 2.0  # the deviation window runs this long past each torque pulse
DECIMATE = 10  # samples kept for the figures (1 kHz -> 100 Hz)
MASS_KNOWN = "spiral-cylinder-1kg-known"  # diagnostic flight: controller told the true mass
MEDIAN_FIXED = "stsmc@fuzzy-median"  # diagnostic: fixed STSMC at fuzzy-stsmc's median gains
NO_ESTIMATE = "fuzzy-stsmc@nominal-mass"  # ablation: no in-flight mass estimate (thesis's laws)
SEARCHED = ("smc@search", "stsmc@search", "pid@search")  # flightcore.control.tune.SEARCHED


# -- analysis (pure functions of a log) -----------------------------------------------------
def disturbance_response(
    t_s: np.ndarray, position_m: np.ndarray, ref_position_m: np.ndarray
) -> dict[str, float]:
    """What Section 6.2.3 reports, from a square-disturbed flight.

    dip_m: largest z_ref - z during the 0.7 N push (15-22 s);
    recover_s: time after the push ends until |z - z_ref| stays <= 0.05 m (searched to 40 s);
    x_pitch_pulse_m / y_roll_pulse_m and the other axis: largest |x - x_ref|, |y - y_ref| from
    the start of each torque pulse to 2 s after its end. NaN where the flight is too short.
    """
    t = np.asarray(t_s, dtype=float)
    e = np.asarray(position_m, dtype=float) - np.asarray(ref_position_m, dtype=float)
    out: dict[str, float] = {}
    push = (t >= PUSH_S[0]) & (t <= PUSH_S[1])
    out["dip_m"] = float(np.max(-e[push, 2])) if push.any() else math.nan
    after = (t > PUSH_S[1]) & (t <= 40.0)
    if t[-1] < 40.0 or not after.any():
        out["recover_s"] = math.nan
    else:
        outside = np.nonzero(after & (np.abs(e[:, 2]) > RECOVERY_BAND_M))[0]
        out["recover_s"] = float(t[outside[-1]] - PUSH_S[1]) if outside.size else 0.0
    for name, (a, b) in (("pitch", PITCH_PULSE_S), ("roll", ROLL_PULSE_S)):
        w = (t >= a) & (t <= b + PULSE_TAIL_S)
        ok = t[-1] >= b + PULSE_TAIL_S
        out[f"x_{name}_pulse_m"] = float(np.max(np.abs(e[w, 0]))) if ok else math.nan
        out[f"y_{name}_pulse_m"] = float(np.max(np.abs(e[w, 1]))) if ok else math.nan
    return out


@dataclass
class Flight:
    """One flight's numbers and the decimated traces the figures need (no full log kept)."""

    controller: str
    plant: str
    scenario: str
    summary: dict[str, Any]
    t: np.ndarray
    error: np.ndarray  # N x 6, reference - actual (metrics.tracking_error)
    position: np.ndarray
    ref_position: np.ndarray
    u: np.ndarray
    mass_kg: np.ndarray  # the mass the position loop used (estimated in flight, or nominal)
    disturbance: dict[str, float] | None = None


def _record(
    label: str, scenario: str, spec: FlightSpec, say: Callable[[str], object], tag: str = ""
) -> tuple[Flight, SimLog]:
    """Fly `spec` and keep it as the Flight `label` on `scenario`, with one progress line."""
    t0 = time.perf_counter()
    res = fly(spec)
    log = res.log
    k = DECIMATE
    dist = (
        disturbance_response(log.t, log.position, log.ref_position)
        if scenario == "square-disturbed"
        else None
    )
    flight = Flight(
        label,
        spec.plant,
        scenario,
        res.summary(),
        log.t[::k],
        tracking_error(log.state6, log.ref6)[::k],
        log.position[::k],
        log.ref_position[::k],
        log.u[::k],
        log.mass_kg[::k],
        dist,
    )
    say(
        f"{tag or '[  +  ]'} {spec.plant:6s} {scenario:22s} {label:12s} "
        f"{log.sim_time_s:5.0f} s simulated in {time.perf_counter() - t0:5.1f} s"
        f"{'' if log.fault_ticks == 0 else f'  ({log.fault_ticks} fault ticks)'}"
    )
    return flight, log


def _t(name: str, **values: object) -> str:
    """docs/templates/`name` filled, without the newline that ends the template file (for a piece
    that the caller joins)."""
    return render(name, **values).removesuffix("\n")


def _lines(lines: list[str]) -> str:
    """`lines` as text, each ended by a newline (how the report joins its parts)."""
    return "".join(f"{line}\n" for line in lines)


# -- flying ---------------------------------------------------------------------------------
def fly_all(
    plants: tuple[str, ...],
    controllers: tuple[str, ...],
    scenarios: tuple[str, ...],
    duration_s: float | None,
    fig_dir: Path,
    say: Callable[[str], object] = print,
) -> list[Flight]:
    flights: list[Flight] = []
    median_gains: dict[str, dict[str, StsmcAxisGains]] = {}
    total = len(plants) * len(controllers) * len(scenarios)
    k = 0
    t_start = time.perf_counter()
    comparison = [s for s in ("spiral-cylinder", "spiral-cylinder-heavy") if s in scenarios]
    for plant in plants:
        for scenario in scenarios:
            for controller in controllers:
                k += 1
                flight, log = _record(
                    controller,
                    scenario,
                    FlightSpec(controller=controller, plant=plant, scenario=scenario, duration_s=duration_s),
                    say,
                    f"[{k:2d}/{total}] (elapsed {time.perf_counter() - t_start:4.0f} s)",
                )
                flights.append(flight)
                if controller == "fuzzy-stsmc" and scenario == "spiral-cylinder":
                    median_gains[plant] = _median_gains(log)
                if controller == "fuzzy-stsmc" and scenario == "square":
                    _gain_figure(
                        log,
                        fig_dir / f"repro_gains_square_{plant}.png",
                        f"fuzzy-stsmc, {plant} plant, square",
                    )
                del log
        if "spiral-cylinder-heavy" in scenarios and "fuzzy-stsmc" in controllers:
            # Diagnostic: the same 1.0 kg vehicle with a controller that KNOWS its mass. What
            # remains of the heavy/nominal ratio then is the airframe's lower thrust/weight,
            # not the controller's robustness.
            flights.append(
                _record(
                    "fuzzy-stsmc",
                    MASS_KNOWN,
                    FlightSpec(
                        controller="fuzzy-stsmc",
                        plant=plant,
                        scenario="spiral-cylinder",
                        duration_s=duration_s,
                        params=VehicleParams().with_mass(1.0),
                    ),
                    say,
                )[0]
            )
            # Ablation: the thesis's laws as written, the nominal 0.65 kg throughout (no
            # in-flight mass estimate): what the estimator contributes to the heavy result.
            for scenario in comparison:
                flights.append(
                    _record(
                        NO_ESTIMATE,
                        scenario,
                        FlightSpec(
                            controller="fuzzy-stsmc",
                            plant=plant,
                            scenario=scenario,
                            duration_s=duration_s,
                            controller_options={"hover_thrust": False},
                        ),
                        say,
                    )[0]
                )
        if plant in median_gains:
            # Diagnostic: the fixed-gain STSMC at the gains fuzzy-stsmc used most (the median
            # of its logged gains on the spiral cylinder): what does the *scheduling* add?
            for scenario in comparison:
                flights.append(
                    _record(
                        MEDIAN_FIXED,
                        scenario,
                        FlightSpec(
                            controller="stsmc",
                            plant=plant,
                            scenario=scenario,
                            duration_s=duration_s,
                            controller_options={"axis_gains": median_gains[plant]},
                        ),
                        say,
                    )[0]
                )
        # The baseline gain sets the shared search found, not the defaults (gains.toml step 4
        # says why): flown on the comparison cases so fuzzy-stsmc faces them too.
        from flightcore.control.tune import SEARCHED as SEARCHED_GAINS
        from flightcore.control.tune import controller_options

        for label in SEARCHED:
            base = label.split("@")[0]
            if base not in controllers:
                continue
            for scenario in comparison:
                flights.append(
                    _record(
                        label,
                        scenario,
                        FlightSpec(
                            controller=base,
                            plant=plant,
                            scenario=scenario,
                            duration_s=duration_s,
                            controller_options=controller_options(base, SEARCHED_GAINS[base]),
                        ),
                        say,
                    )[0]
                )
    return flights


def _median_gains(log: SimLog) -> dict[str, StsmcAxisGains]:
    """Per-axis StsmcAxisGains at the median of each logged fuzzy gain."""
    from flightcore.control.gains import StsmcAxisGains

    names = log.gain_names
    med = {n: float(np.median(log.gains[:, i])) for i, n in enumerate(names)}
    return {a: StsmcAxisGains(*(med[f"{g}_{a}"] for g in ("kp", "ki", "kd", "k1", "k2"))) for a in AXES}


def _gain_figure(log: SimLog, path: Path, title: str) -> None:
    """Fig. 6.7: the scheduled gains, drawn by flightcore.plots.plot_gains."""
    from flightcore.plots import plot_gains

    with tempfile.TemporaryDirectory() as tmp:
        written = plot_gains(log, tmp, title)
        path.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(written), path)


# -- held-out set (issue 13) -------------------------------------------------------------------
HELD_OUT_CONTROLLERS: tuple[str, ...] = CONTROLLERS + ("stsmc@search",)


def _say_err(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def fly_held_out(
    controllers: tuple[str, ...], say: Callable[[str], object] = print, plants: tuple[str, ...] | None = None
) -> list[dict[str, Any]]:
    """Every controller on every `flightcore.evalset.HELD_OUT` case (never flown by a search),
    or on those of `plants`."""
    from flightcore.control.tune import SEARCHED as SEARCHED_GAINS
    from flightcore.control.tune import controller_options
    from flightcore.evalset import HELD_OUT, case_summary, fly_case

    rows = []
    labels = [c for c in HELD_OUT_CONTROLLERS if c.split("@")[0] in controllers]
    cases = [c for c in HELD_OUT if plants is None or c.plant in plants]
    total, k, t0 = len(labels) * len(cases), 0, time.perf_counter()
    for case in cases:
        for label in labels:
            base = label.split("@")[0]
            opts = controller_options(base, SEARCHED_GAINS[base]) if "@" in label else {}
            k += 1
            t1 = time.perf_counter()
            s = case_summary(fly_case(base, opts, case))
            rows.append(
                {
                    "controller": label,
                    "case": case.name,
                    "plant": case.plant,
                    "describe": case.describe(),
                    **s,
                }
            )
            say(
                f"[held-out {k:2d}/{total}] {case.name:32s} {label:12s} "
                f"{time.perf_counter() - t1:5.1f} s (elapsed {time.perf_counter() - t0:4.0f} s)"
            )
    return rows


def held_out_stats(rows: list[dict[str, Any]], plant: str) -> dict[str, dict[str, Any]]:
    """Per controller: median and 95th percentile of each axis's ITAE over the plant's cases,
    median TV/s per input, and the fault count."""
    out: dict[str, dict[str, Any]] = {}
    for c in dict.fromkeys(r["controller"] for r in rows):
        sel = [r for r in rows if r["controller"] == c and r["plant"] == plant]
        if not sel:
            continue
        out[c] = {
            "median": {a: float(np.median([r["itae"][a] for r in sel])) for a in AXES},
            "p95": {a: float(np.percentile([r["itae"][a] for r in sel], 95)) for a in AXES},
            "tv_median": {u: float(np.median([r["tv_per_s"][u] for r in sel])) for u in INPUTS},
            "faults": sum(r["fault_ticks"] for r in sel),
            "cases": len(sel),
        }
    return out


def _held_out_section(rows: list[dict[str, Any]], plant: str) -> list[str]:
    st = held_out_stats(rows, plant)
    if "fuzzy-stsmc" not in st:
        return []
    table = tabulate(
        [
            [
                c,
                *(f"{_g(v['median'][a])} / {_g(v['p95'][a])}" for a in AXES),
                *(_g(v["tv_median"][u]) for u in INPUTS),
                v["faults"],
            ]
            for c, v in st.items()
        ],
        headers=["median / p95 ITAE", *AXES, *(f"TV/s {u}" for u in INPUTS), "fault ticks"],
        tablefmt="github",
    )
    fz = st["fuzzy-stsmc"]
    lines = [table, ""]
    for c, v in st.items():
        if c == "fuzzy-stsmc":
            continue
        lose = [
            f"{a} {q} {fz[q][a]:.3g} vs {v[q][a]:.3g}"
            for q in ("median", "p95")
            for a in AXES
            if fz[q][a] > v[q][a]
        ]
        lines.append(
            f"- Against {c}: "
            + (
                "fuzzy-stsmc's median and p95 ITAE are at or below it on every axis."
                if not lose
                else f"fuzzy-stsmc is above it in {len(lose)} of 12 (axis, statistic) "
                f"cells: {'; '.join(lose)}."
            )
        )
    return lines + [""]


def _must_show(
    flights: list[Flight], held_out: list[dict[str, Any]] | None, ekf: dict[str, Any] | None
) -> list[str]:
    """Issue 13's must-show points, each HOLDS or NOT MET with the numbers (generated)."""

    def verdict(ok: bool) -> str:
        return "HOLDS" if ok else "NOT MET"

    out = []
    fz = _find(flights, "thesis", "spiral-cylinder", "fuzzy-stsmc")
    if fz is not None:
        it = fz.summary["itae"]
        half = {a: 0.5 * THESIS_ITAE["fuzzy-stsmc"][a] for a in AXES}
        bad = [a for a in AXES if it[a] > half[a]]
        out.append(
            f"Thesis plant, spiral cylinder, fuzzy-stsmc ITAE <= 1/2 Table 6.2 on every "
            f"axis: {verdict(not bad)} ("
            + ", ".join(f"{a} {it[a]:.3g} vs {half[a]:.3g}" for a in AXES)
            + ")."
        )
        for base in ("stsmc", "stsmc@search"):
            b = _find(flights, "thesis", "spiral-cylinder", base)
            if b is None:
                continue
            bi = b.summary["itae"]
            bad = [a for a in AXES if it[a] > bi[a]]
            out.append(
                f"... and <= fixed-gain {base}'s on every axis: {verdict(not bad)} ("
                + ", ".join(f"{a} {it[a]:.3g} vs {bi[a]:.3g}" for a in AXES)
                + ")."
            )
        smc = _find(flights, "thesis", "spiral-cylinder", "smc")
        if smc is not None:
            rel = {
                i: fz.summary["chattering"][i]["tv_per_s"] / smc.summary["chattering"][i]["tv_per_s"]
                for i in INPUTS
            }
            out.append(
                f"... chattering TV/s <= 1/10 of SMC's on each of U1-U4: "
                f"{verdict(all(r <= 0.1 for r in rel.values()))} ("
                + ", ".join(f"{i} {r:.3g}x" for i, r in rel.items())
                + ")."
            )
    v = (ekf or {}).get("survey_verdict", {})
    if v.get("per_seed"):
        n = len(v["per_seed"])
        rms_ok = v["rms_median"]["fuzzy"] <= v["rms_median"]["stsmc"]
        tv_ok = all(a <= b for a, b in zip(v["tv_median"]["fuzzy"], v["tv_median"]["stsmc"]))
        out.append(
            f"Full plant, EKF, px4-sitl noise, Table 6.1 survey, {n} seeds: median RMS "
            f"<= fixed STSMC's: {verdict(rms_ok)} ({v['rms_median']['fuzzy']:.3g} vs "
            f"{v['rms_median']['stsmc']:.3g} m; lower or equal in {v['rms_wins']} of "
            f"{n} seeds); median chattering <= fixed STSMC's on U1-U4: {verdict(tv_ok)} ("
            + ", ".join(
                f"{a:.3g} vs {b:.3g}" for a, b in zip(v["tv_median"]["fuzzy"], v["tv_median"]["stsmc"])
            )
            + ")."
        )
    for plant in PLANTS:
        nominal = _find(flights, plant, "spiral-cylinder", "fuzzy-stsmc")
        h = _find(flights, plant, "spiral-cylinder-heavy", "fuzzy-stsmc")
        if nominal is None or h is None:
            continue
        r = {a: h.summary["itae"][a] / nominal.summary["itae"][a] for a in AXES}
        ok = all(r[a] <= 2.0 for a in "xyz") and r["psi"] <= 3.0
        out.append(
            f"Heavy (1.0 kg), {plant} plant: x, y, z <= 2x and psi <= 3x nominal ITAE: "
            f"{verdict(ok)} (" + ", ".join(f"{a} {r[a]:.3g}x" for a in ("x", "y", "z", "psi")) + ")."
        )
    if held_out:
        for plant in PLANTS:
            st = held_out_stats(held_out, plant)
            if "fuzzy-stsmc" not in st:
                continue
            fz_st = st.pop("fuzzy-stsmc")
            cells = [
                (c, q, a)
                for c, v in st.items()
                for q in ("median", "p95")
                for a in AXES
                if fz_st[q][a] > v[q][a]
            ]
            out.append(
                f"Held-out, {plant} plant: fuzzy-stsmc's median and p95 ITAE <= every "
                f"baseline's ({', '.join(st)}) on every axis: {verdict(not cells)}"
                + (
                    f" ({len(cells)} of {len(st) * 12} cells above; by baseline: "
                    + ", ".join(f"{c} {sum(1 for x in cells if x[0] == c)}" for c in st)
                    + "; the cells are listed below)."
                    if cells
                    else "."
                )
            )
    return out


YAW_RESERVES = (0.0, 0.1, 0.2, 0.3)  # gains.toml [cascade] yaw_reserve_frac values compared


def fly_yaw_reserve(plants: tuple[str, ...], say: Callable[[str], object] = print) -> list[dict[str, Any]]:
    """fuzzy-stsmc and stsmc on spiral-cylinder and -heavy with several mixer yaw reserves."""
    from dataclasses import replace

    from flightcore.control.gains import default_gains

    gs = default_gains()
    rows = []
    for plant in plants:
        for c in ("fuzzy-stsmc", "stsmc"):
            for f in YAW_RESERVES:
                g = replace(gs, limits=replace(gs.limits, yaw_reserve_frac=f))
                it = {}
                for sc in ("spiral-cylinder", "spiral-cylinder-heavy"):
                    res = fly(
                        FlightSpec(controller=c, plant=plant, scenario=sc, controller_options={"gains": g})
                    )
                    it[sc] = dict(res.metrics.itae)
                rows.append(
                    {
                        "plant": plant,
                        "controller": c,
                        "yaw_reserve_frac": f,
                        "nominal": it["spiral-cylinder"],
                        "heavy": it["spiral-cylinder-heavy"],
                    }
                )
                say(f"[yaw reserve] {plant:6s} {c:12s} f={f:g}")
    return rows


def _yaw_reserve_section(rows: list[dict[str, Any]]) -> str:
    from flightcore.control.gains import default_gains

    f0 = default_gains().limits.yaw_reserve_frac
    table = tabulate(
        [
            [
                r["plant"],
                r["controller"],
                f"{r['yaw_reserve_frac']:g}",
                *(
                    f"{_g(r['heavy'][a])} ({_g(r['heavy'][a] / r['nominal'][a])}x)"
                    for a in ("x", "y", "z", "psi")
                ),
                _g(r["nominal"]["psi"]),
            ]
            for r in rows
        ],
        headers=[
            "plant",
            "controller",
            "yaw_reserve_frac",
            "heavy x (ratio)",
            "heavy y",
            "heavy z",
            "heavy psi",
            "nominal psi",
        ],
        tablefmt="github",
    )
    return render("reproduction_yaw_reserve.md", shipped_frac=f0, yaw_table=table)


def _cases_table() -> str:
    from flightcore.evalset import HELD_OUT, TRAINING

    rows = [["training", c.name, c.describe()] for c in TRAINING]
    rows += [["held-out", c.name, c.describe()] for c in HELD_OUT]
    return tabulate(rows, headers=["set", "case", "what"], tablefmt="github")


def ekf_markdown(ekf: dict[str, Any]) -> str:
    """The `sitl run` EKF flights (tools.reports.controller_report's JSON) as a report section,
    its heading the first line; the prose lives in docs/templates/reproduction_ekf*.md."""
    text = render(
        "reproduction_ekf.md",
        log_rate_hz=ekf["log_rate_hz"],
        quick_note=" — QUICK RUN, not a result." if ekf.get("quick") else ".",
    )
    v = ekf.get("survey_verdict", {})
    if v.get("per_seed"):
        rows = [
            [
                p["seed"],
                _g(p["rms_fuzzy"]),
                _g(p["rms_stsmc"]),
                " ".join(_g(x) for x in p["tv_fuzzy"]),
                " ".join(_g(x) for x in p["tv_stsmc"]),
            ]
            for p in v["per_seed"]
        ]
        text += render(
            "reproduction_ekf_survey.md",
            survey_table=tabulate(
                rows,
                headers=["seed", "RMS fuzzy (m)", "RMS stsmc (m)", "TV/s U1-U4 fuzzy", "TV/s U1-U4 stsmc"],
                tablefmt="github",
            ),
            n_seeds=len(v["per_seed"]),
            rms_fuzzy=v["rms_median"]["fuzzy"],
            rms_stsmc=v["rms_median"]["stsmc"],
            rms_wins=v["rms_wins"],
            tv_medians=", ".join(
                f"{a:.3g} vs {b:.3g}" for a, b in zip(v["tv_median"]["fuzzy"], v["tv_median"]["stsmc"])
            ),
            tv_wins=", ".join(str(w) for w in v["tv_wins"]),
        )
    held = [r for r in ekf["flights"] if r["mission"] == "square"]
    if held:
        w = ekf["held_out_wind"]
        rows = []
        for plant in ("thesis", "full"):
            for c in dict.fromkeys(r["controller"] for r in held):
                sel = [r for r in held if r["controller"] == c and r["plant"] == plant]
                if not sel:
                    continue
                rows.append(
                    [
                        plant,
                        c,
                        _g(float(np.median([r["rms_m"] for r in sel]))),
                        _g(float(np.max([r["max_m"] for r in sel]))),
                        *(_g(float(np.median([r["tv_per_s"][i] for r in sel]))) for i in range(4)),
                    ]
                )
        text += render(
            "reproduction_ekf_held_out.md",
            speed_m_s=w["speed_m_s"],
            from_deg=w["from_deg"],
            gust_m_s=w["gust_m_s"],
            seeds=", ".join(str(s) for s in ekf["held_out_seeds"]),
            held_out_table=tabulate(
                rows,
                headers=["plant", "controller", "median RMS (m)", "max (m)", *(f"TV/s {u}" for u in INPUTS)],
                tablefmt="github",
            ),
        )
    return text


# -- figures ----------------------------------------------------------------------------------
_COLORS = {"smc": "tab:red", "stsmc": "tab:orange", "fuzzy-stsmc": "tab:blue", "pid": "tab:green"}
_UNITS = ("m", "m", "m", "rad", "rad", "rad")


def _find(flights: list[Flight], plant: str, scenario: str, controller: str) -> Flight | None:
    for f in flights:
        if (f.plant, f.scenario, f.controller) == (plant, scenario, controller):
            return f
    return None


def fig_errors(flights: list[Flight], plant: str, scenario: str, path: Path) -> Path:
    """Tracking error per axis for every controller (Fig. 6.11, as errors)."""
    fig, axs = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for c in CONTROLLERS:
        f = _find(flights, plant, scenario, c)
        if f is None:
            continue
        for i in range(len(AXES)):
            ax = axs[i % 3, i // 3]
            ax.plot(f.t, f.error[:, i], lw=0.8, color=_COLORS[c], label=c)
    for i, a in enumerate(AXES):
        ax = axs[i % 3, i // 3]
        ax.set_ylabel(f"e_{a} ({_UNITS[i]})")
        ax.grid(alpha=0.3)
        ax.set_yscale("symlog", linthresh=1e-3)
    axs[0, 0].legend(fontsize=8, ncol=4)
    for ax in axs[-1]:
        ax.set_xlabel("t (s)")
    return save_figure(fig, path, f"{scenario}, {plant} plant: reference - actual (symlog)")


def fig_inputs(flights: list[Flight], plant: str, scenario: str, path: Path) -> Path:
    """U1..U4 of SMC against fuzzy-STSMC (Fig. 6.14: chattering)."""
    fig, axs = plt.subplots(4, 1, figsize=(10, 8), sharex=True)
    for c in ("smc", "fuzzy-stsmc"):
        f = _find(flights, plant, scenario, c)
        if f is None:
            continue
        for i in range(4):
            axs[i].plot(f.t, f.u[:, i], lw=0.6, color=_COLORS[c], label=c)
    for i, (n, unit) in enumerate((("U1", "N"), ("U2", "N m"), ("U3", "N m"), ("U4", "N m"))):
        axs[i].set_ylabel(f"{n} ({unit})")
        axs[i].grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[-1].set_xlabel(f"t (s)  [every {DECIMATE}th 1 kHz sample]")
    return save_figure(fig, path, f"{scenario}, {plant} plant: control inputs")


def fig_disturbance(flights: list[Flight], plant: str, path: Path) -> Path:
    """Figs 6.8-6.9: the three pulses and each controller's response."""
    windows = (
        (PUSH_S, 2, "z - z_ref (m): 0.7 N push along -Z"),
        (PITCH_PULSE_S, 0, "x - x_ref (m): -0.099 N m pitch"),
        (ROLL_PULSE_S, 1, "y - y_ref (m): -0.1 N m roll"),
    )
    fig, axs = plt.subplots(3, 1, figsize=(10, 9))
    for ax, ((a, b), i, label) in zip(axs, windows):
        for c in CONTROLLERS:
            f = _find(flights, plant, "square-disturbed", c)
            if f is None:
                continue
            w = (f.t >= a - 3.0) & (f.t <= b + 6.0)
            ax.plot(f.t[w], f.position[w, i] - f.ref_position[w, i], lw=0.9, color=_COLORS[c], label=c)
        ax.axvspan(a, b, color="0.85", label="disturbance on")
        ax.set_ylabel(label, fontsize=9)
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8, ncol=5)
    axs[-1].set_xlabel("t (s)")
    return save_figure(fig, path, f"square-disturbed, {plant} plant")


def fig_heavy(flights: list[Flight], plant: str, path: Path) -> Path:
    """Fig. 6.15: fuzzy-stsmc position errors at the nominal and at the 1.0 kg true mass, with
    and without the in-flight mass estimate, and the estimate itself."""
    fig, axs = plt.subplots(4, 1, figsize=(10, 8.5), sharex=True)
    cases = (
        ("spiral-cylinder", "fuzzy-stsmc", "-", "0.65 kg (nominal)"),
        ("spiral-cylinder-heavy", "fuzzy-stsmc", "--", "1.0 kg, mass estimated in flight"),
        ("spiral-cylinder-heavy", NO_ESTIMATE, ":", "1.0 kg, laws keep 0.65 kg"),
    )
    for scenario, controller, style, label in cases:
        f = _find(flights, plant, scenario, controller)
        if f is None:
            continue
        for i in range(3):
            axs[i].plot(f.t, f.error[:, i], style, lw=0.9, label=label)
        axs[3].plot(f.t, f.mass_kg, style, lw=1.0, label=label)
    for i, a in enumerate("xyz"):
        axs[i].set_ylabel(f"e_{a} (m)")
    axs[3].set_ylabel("mass used (kg)")
    for ax in axs:
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[-1].set_xlabel("t (s)")
    return save_figure(fig, path, f"fuzzy-stsmc, spiral cylinder, {plant} plant: mass variation")


# -- the report -------------------------------------------------------------------------------
def _g(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:,.0f}"


def _itae_table(flights: list[Flight], plant: str, scenario: str, with_thesis: bool) -> str:
    rows = []
    if with_thesis:
        for c, vals in THESIS_ITAE.items():
            rows.append([f"thesis {c}", *(_g(vals[a]) for a in AXES)])
    for c in CONTROLLERS + SEARCHED + (MEDIAN_FIXED,):
        f = _find(flights, plant, scenario, c)
        if f is not None:
            rows.append([f"ours {c}", *(_g(f.summary["itae"][a]) for a in AXES)])
    return tabulate(rows, headers=["", *AXES], tablefmt="github")


def _chatter_table(flights: list[Flight], plant: str, scenario: str) -> str:
    rows = []
    smc = _find(flights, plant, scenario, "smc")
    for c in CONTROLLERS:
        f = _find(flights, plant, scenario, c)
        if f is None:
            continue
        ch = f.summary["chattering"]
        row = [c]
        for i in INPUTS:
            tv = ch[i]["tv_per_s"]
            rel = f" ({tv / smc.summary['chattering'][i]['tv_per_s']:.2g}x)" if smc else ""
            row.append(f"{_g(tv)}{rel if c != 'smc' else ''}")
        row += [_g(ch[i]["hf_power_share"]) for i in INPUTS]
        rows.append(row)
    return tabulate(
        rows,
        headers=["", *(f"TV/s {i}" for i in INPUTS), *(f"HF share {i}" for i in INPUTS)],
        tablefmt="github",
    )


def _dist_table(flights: list[Flight], plant: str) -> str:
    t = THESIS_DISTURBANCE
    rows = [
        [
            "thesis fuzzy-stsmc (Sec. 6.2.3)",
            _g(t["dip_m"]),
            _g(t["recover_s"]),
            _g(t["x_pitch_pulse_m"]),
            "n/a",
            "n/a",
            _g(t["y_roll_pulse_m"]),
        ]
    ]
    for c in CONTROLLERS:
        f = _find(flights, plant, "square-disturbed", c)
        if f is None or f.disturbance is None:
            continue
        d = f.disturbance
        rows.append(
            [
                f"ours {c}",
                _g(d["dip_m"]),
                _g(d["recover_s"]),
                _g(d["x_pitch_pulse_m"]),
                _g(d["y_pitch_pulse_m"]),
                _g(d["x_roll_pulse_m"]),
                _g(d["y_roll_pulse_m"]),
            ]
        )
    return tabulate(
        rows,
        headers=[
            "",
            "z dip (m)",
            "back within 0.05 m after (s)",
            "|e_x| pitch pulse (m)",
            "|e_y| pitch pulse (m)",
            "|e_x| roll pulse (m)",
            "|e_y| roll pulse (m)",
        ],
        tablefmt="github",
    )


def _tw(mass_kg: float | None) -> float:
    """Thrust/weight at the cascade's thrust limit (gains.toml thrust_max_frac)."""
    from flightcore.control.gains import default_gains

    p = VehicleParams() if mass_kg is None else VehicleParams().with_mass(mass_kg)
    t_max = default_gains().limits.thrust_max_frac * 4.0 * p.k_thrust_n_s2 * p.omega_max_rad_s**2
    return t_max / p.weight_n


def _heavy_table(flights: list[Flight], plant: str) -> str:
    rows = []
    for c in CONTROLLERS:
        n = _find(flights, plant, "spiral-cylinder", c)
        h = _find(flights, plant, "spiral-cylinder-heavy", c)
        if n is None or h is None:
            continue
        rows.append(
            [
                c,
                *(
                    f"{_g(h.summary['itae'][a])} ({_g(h.summary['itae'][a] / n.summary['itae'][a])}x)"
                    for a in AXES
                ),
            ]
        )
    for c in (NO_ESTIMATE,) + SEARCHED + (MEDIAN_FIXED,):
        n, h = (_find(flights, plant, sc, c) for sc in ("spiral-cylinder", "spiral-cylinder-heavy"))
        if n is not None and h is not None:
            rows.append(
                [
                    c,
                    *(
                        f"{_g(h.summary['itae'][a])} ({_g(h.summary['itae'][a] / n.summary['itae'][a])}x)"
                        for a in AXES
                    ),
                ]
            )
    n = _find(flights, plant, "spiral-cylinder", "fuzzy-stsmc")
    k = _find(flights, plant, MASS_KNOWN, "fuzzy-stsmc")
    if n is not None and k is not None:
        rows.append(
            [
                "fuzzy-stsmc, controller told 1.0 kg",
                *(
                    f"{_g(k.summary['itae'][a])} ({_g(k.summary['itae'][a] / n.summary['itae'][a])}x)"
                    for a in AXES
                ),
            ]
        )
    return tabulate(rows, headers=["heavy ITAE (x nominal)", *AXES], tablefmt="github")


def _all_table(flights: list[Flight], plant: str) -> str:
    rows = []
    for s in SCENARIO_ORDER:
        for c in CONTROLLERS:
            f = _find(flights, plant, s, c)
            if f is None:
                continue
            it = f.summary["itae"]
            rows.append(
                [
                    s,
                    c,
                    *(_g(it[a]) for a in AXES),
                    _g(max(f.summary["max_error"][a] for a in ("x", "y", "z"))),
                    f.summary["fault_ticks"],
                    _g(f.summary["realtime_factor"] or math.nan),
                ]
            )
    return tabulate(
        rows,
        headers=[
            "scenario",
            "controller",
            *(f"ITAE {a}" for a in AXES),
            "max pos err (m)",
            "fault ticks",
            "x real time",
        ],
        tablefmt="github",
    )


def _verdicts(flights: list[Flight], plant: str) -> list[str]:
    """Sentences comparing fuzzy-stsmc with the thesis and with our baselines (generated)."""
    out: list[str] = []
    fz = _find(flights, plant, "spiral-cylinder", "fuzzy-stsmc")
    if fz is None:
        return out
    it = fz.summary["itae"]
    th = THESIS_ITAE["fuzzy-stsmc"]
    better = [a for a in AXES if it[a] <= th[a]]
    worse = [a for a in AXES if it[a] > th[a]]
    out.append(
        f"fuzzy-stsmc ITAE is at or below the thesis's fuzzy value in {len(better)} of 6 "
        f"axes" + (f" (above in: {', '.join(worse)})" if worse else "") + "."
    )
    for base in ("smc", "stsmc", "pid") + SEARCHED:
        b = _find(flights, plant, "spiral-cylinder", base)
        if b is None:
            continue
        bi = b.summary["itae"]
        lose = [a for a in AXES if it[a] >= bi[a]]
        ratio = [bi[a] / it[a] for a in AXES]
        if lose:
            out.append(
                f"Against our {base}: fuzzy-stsmc does NOT beat it in "
                f"{', '.join(lose)} (ITAE {', '.join(f'{it[a]:.3g} vs {bi[a]:.3g}' for a in lose)}); "
                f"it is lower in the other {6 - len(lose)} axes."
            )
        else:
            out.append(
                f"Against our {base}: fuzzy-stsmc ITAE is lower in every axis "
                f"({min(ratio):.2g}x to {max(ratio):.2g}x lower)."
            )
    med = _find(flights, plant, "spiral-cylinder", MEDIAN_FIXED)
    if med is not None:
        mi = med.summary["itae"]
        lower = [a for a in AXES if it[a] < mi[a]]
        rest = [a for a in AXES if a not in lower]
        out.append(
            f"Scheduling itself: fixed STSMC gains at fuzzy-stsmc's median gains "
            f"({MEDIAN_FIXED}) give a higher ITAE than fuzzy-stsmc in {len(lower)} of 6 "
            f"axes ({', '.join(lower) or 'none'})"
            + (
                f"; in {', '.join(rest)} the fixed gains do as well or better, so there "
                "fuzzy-stsmc's result comes from the gain levels its ranges reach, not "
                "from scheduling them."
                if rest
                else "."
            )
        )
    smc = _find(flights, plant, "spiral-cylinder", "smc")
    if smc is not None:
        rel = [
            fz.summary["chattering"][i]["tv_per_s"] / smc.summary["chattering"][i]["tv_per_s"] for i in INPUTS
        ]
        out.append(
            f"Chattering (total variation per second) of fuzzy-stsmc on U1-U4 is "
            f"{', '.join(f'{r:.2g}' for r in rel)} times SMC's."
        )
    h = _find(flights, plant, "spiral-cylinder-heavy", "fuzzy-stsmc")
    if h is not None:
        r = [h.summary["itae"][a] / it[a] for a in "xyz"]
        over = [a for a, v in zip("xyz", r) if v > 2.0]
        out.append(
            f"With the 1.0 kg true mass the fuzzy-stsmc position ITAE is "
            f"{', '.join(f'{v:.3g}' for v in r)} times its nominal value (x, y, z)"
            + (f"; more than twice in {', '.join(over)}." if over else ", within 2x.")
            + f" The mass estimate ends at {h.summary['final_mass_used_kg']:.3f} kg."
        )
        n0, h0 = (
            _find(flights, plant, sc, NO_ESTIMATE) for sc in ("spiral-cylinder", "spiral-cylinder-heavy")
        )
        if n0 is not None and h0 is not None:
            r0 = [h0.summary["itae"][a] / n0.summary["itae"][a] for a in "xyz"]
            over0 = [a for a, v in zip("xyz", r0) if v > 2.0]
            out.append(
                f"Without the mass estimate ({NO_ESTIMATE}: the thesis's laws with the "
                f"nominal mass) the ratios are {', '.join(f'{v:.3g}' for v in r0)}"
                + (
                    f": more than twice in {', '.join(over0)}"
                    + (
                        ", so the 2x result above is the estimator's, not the fuzzy tuning's."
                        if not over
                        else "; the estimator is what brings them down to the ratios above."
                    )
                    if over0
                    else ", also within 2x."
                )
            )
    return out


def _gains_section() -> str:
    from flightcore.control.gains import GAINS_PATH
    from flightcore.fuzzy.config import DEFAULT_RANGES_PATH, load_config

    cfg = load_config()
    rows = []
    for a in AXES:
        ax = cfg.axes[a]
        rows.append(
            [
                a,
                f"{ax.pid.input.peaks}",
                *(f"{o.lo:g}..{o.hi:g}" for o in ax.pid.outputs),
                f"{ax.st.input.peaks}",
                *(f"{o.lo:g}..{o.hi:g}" for o in ax.st.outputs),
            ]
        )
    table = tabulate(
        rows, headers=["axis", "|e| peaks", "Kp", "Ki", "Kd", "|S| peaks", "k1", "k2"], tablefmt="github"
    )
    return _t(
        "reproduction_gains.md",
        gains_path=GAINS_PATH.relative_to(GAINS_PATH.parents[2]),
        ranges_path=DEFAULT_RANGES_PATH.relative_to(DEFAULT_RANGES_PATH.parents[2]),
        digest=cfg.digest(),
        ranges_table=table,
    )


def write_report(
    flights: list[Flight],
    plants: tuple[str, ...],
    out: Path,
    fig_dir: Path,
    wall_s: float,
    quick: bool,
    held_out: list[dict[str, Any]] | None = None,
    ekf: dict[str, Any] | None = None,
    yaw_rows: list[dict[str, Any]] | None = None,
) -> Path:
    """docs/reproduction.md from the flights' summaries (the traces are for the figures only);
    the prose lives in docs/templates/reproduction*.md."""
    fig_rel = Path(fig_dir.name)
    plant_sections = "".join(
        render(
            "reproduction_plant.md",
            plant=plant,
            itae_table=_itae_table(flights, plant, "spiral-cylinder", True),
            verdicts=_lines([f"- {v}" for v in _verdicts(flights, plant)]),
            chatter_table=_chatter_table(flights, plant, "spiral-cylinder"),
            disturbance_table=_dist_table(flights, plant),
            no_estimate=NO_ESTIMATE,
            tw_heavy=_tw(1.0),
            tw_nominal=_tw(None),
            heavy_table=_heavy_table(flights, plant),
            all_table=_all_table(flights, plant),
            fig_rel=fig_rel,
        )
        for plant in plants
    )
    held_out_md = ""
    if held_out:
        held_out_md = render("reproduction_held_out.md", cases_table=_cases_table()) + "".join(
            _t(
                "reproduction_held_out_plant.md",
                plant=plant,
                section=_lines(_held_out_section(held_out, plant)),
            )
            for plant in plants
        )
    text = render(
        "reproduction.md",
        n_flights=len(flights),
        wall_s=wall_s,
        quick_note=" — QUICK RUN (flights cut to 12 s): not a result." if quick else ".",
        must_show=_lines([f"- {v}" for v in _must_show(flights, held_out, ekf)]),
        plants=plant_sections,
        held_out=held_out_md,
        ekf=ekf_markdown(ekf) if ekf else render("reproduction_no_ekf.md"),
        yaw_reserve=_yaw_reserve_section(yaw_rows) if yaw_rows else "",
        gains=_gains_section(),
        differences=_differences(flights, plants),
    )
    path = out / "reproduction.md"
    path.write_text(text)
    return path


def _differences(flights: list[Flight], plants: tuple[str, ...]) -> str:
    """The differences from the thesis, one bullet each (docs/templates/reproduction_differences*.md)."""
    smc_item = mass_item = ""
    smc = _find(flights, plants[0], "spiral-cylinder", "smc")
    if smc is not None:
        r = {a: smc.summary["itae"][a] / THESIS_ITAE["smc"][a] for a in AXES}
        smc_item = render(
            "reproduction_differences_smc.md",
            plant=plants[0],
            ratios=", ".join(f"{a} {v:.2g}" for a, v in r.items()),
        )
    n = _find(flights, plants[0], "spiral-cylinder", "fuzzy-stsmc")
    h = _find(flights, plants[0], "spiral-cylinder-heavy", "fuzzy-stsmc")
    n0 = _find(flights, plants[0], "spiral-cylinder", NO_ESTIMATE)
    h0 = _find(flights, plants[0], "spiral-cylinder-heavy", NO_ESTIMATE)
    k = _find(flights, plants[0], MASS_KNOWN, "fuzzy-stsmc")
    if n is not None and h is not None and n0 is not None and h0 is not None and k is not None:

        def ratios(heavy: Flight, nominal: Flight) -> str:
            return ", ".join(
                f"{a} {heavy.summary['itae'][a] / nominal.summary['itae'][a]:.3g}x" for a in "xyz"
            )

        mass_item = _t(
            "reproduction_differences_mass.md",
            no_estimate=NO_ESTIMATE,
            ratios_no_estimate=ratios(h0, n0),
            plant=plants[0],
            ratios_estimate=ratios(h, n),
            ratios_known=ratios(k, n),
        )
    return _t(
        "reproduction_differences.md",
        smc_item=smc_item,
        median_fixed=MEDIAN_FIXED,
        mass_item=mass_item,
        full_plant_item=_t("reproduction_differences_full_plant.md") if "full" in plants else "",
    )


def _json_dump(flights: list[Flight], path: Path, held_out: list[dict[str, Any]] | None = None) -> None:
    data = [
        {
            "controller": f.controller,
            "plant": f.plant,
            "scenario": f.scenario,
            "summary": f.summary,
            "disturbance": f.disturbance,
        }
        for f in flights
    ]
    path.write_text(
        json.dumps(
            {
                "thesis_itae": THESIS_ITAE,
                "thesis_disturbance": THESIS_DISTURBANCE,
                "flights": data,
                "held_out": held_out or [],
            },
            indent=1,
            default=float,
        )
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m tools.reports.reproduce", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--out", type=Path, default=Path("docs"))
    ap.add_argument("--plants", default=",".join(PLANTS))
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--quick", action="store_true", help="12 s flights: a smoke run")
    ap.add_argument("--no-held-out", action="store_true", help="skip the held-out set")
    ap.add_argument(
        "--ekf",
        type=Path,
        default=None,
        help="JSON of `python -m tools.reports.controller_report` to report (the EKF flights)",
    )
    ap.add_argument(
        "--ekf-wait-s",
        type=float,
        default=0.0,
        help="wait up to this long, after flying, for --ekf to be rewritten after this run "
        "started (controller_report running alongside); 0: read it as it is",
    )
    args = ap.parse_args(argv)
    matplotlib.use("Agg")  # files only: the entry point picks the backend, not the module import
    plants = tuple(p for p in args.plants.split(",") if p)
    controllers = tuple(c for c in args.controllers.split(",") if c)
    unknown = [s for s in SCENARIO_ORDER if s not in SCENARIOS]
    if unknown:
        print(f"reproduce: scenarios missing from flightcore.scenarios: {unknown}", file=sys.stderr)
        return 2
    out: Path = args.out
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)

    def say(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    say(f"reproduce: {len(plants)} plants x {len(SCENARIO_ORDER)} scenarios x {len(controllers)} controllers")
    # Independent parts fly in worker processes: each plant's scenarios, each plant's held-out
    # cases, the yaw-reserve comparison (the order of the results does not depend on timing).
    from multiprocessing import get_context

    duration = 12.0 if args.quick else None
    with get_context("spawn").Pool(min(5, 2 * len(plants) + 1)) as pool:
        parts = [
            pool.apply_async(fly_all, ((p,), controllers, SCENARIO_ORDER, duration, fig_dir, _say_err))
            for p in plants
        ]
        ho = (
            []
            if args.no_held_out
            else [pool.apply_async(fly_held_out, (controllers, _say_err, (p,))) for p in plants]
        )
        yw = None if args.no_held_out or args.quick else pool.apply_async(fly_yaw_reserve, (plants, _say_err))
        flights = [f for part in parts for f in part.get()]
        held_out = [r for part in ho for r in part.get()] or None
        yaw_rows = None if yw is None else yw.get()
    from flightcore.fuzzy.config import load_config
    from tools.docs.fuzzy_plots import plot_all

    plot_all(load_config(), fig_dir)
    for plant in plants:
        fig_errors(flights, plant, "spiral-cylinder", fig_dir / f"repro_errors_spiral_cylinder_{plant}.png")
        fig_inputs(flights, plant, "spiral-cylinder", fig_dir / f"repro_inputs_spiral_cylinder_{plant}.png")
        fig_disturbance(flights, plant, fig_dir / f"repro_disturbance_{plant}.png")
        fig_heavy(flights, plant, fig_dir / f"repro_heavy_{plant}.png")
    ekf = None  # read after flying: `tools.reports.controller_report` may run alongside
    started = time.time() - (time.perf_counter() - t0)
    deadline = time.monotonic() + max(args.ekf_wait_s, 0.0)
    while (
        args.ekf is not None
        and args.ekf_wait_s > 0.0
        and not (args.ekf.exists() and args.ekf.stat().st_mtime > started)
        and time.monotonic() < deadline
    ):
        time.sleep(5.0)
    if (
        args.ekf is not None
        and args.ekf_wait_s > 0.0
        and not (args.ekf.exists() and args.ekf.stat().st_mtime > started)
    ):
        say(
            f"reproduce: --ekf {args.ekf} was not rewritten within {args.ekf_wait_s:g} s; reporting it as it is"
        )
    if args.ekf is not None and not args.ekf.exists():
        say(
            f"reproduce: --ekf {args.ekf} does not exist (yet): the report has no EKF section; "
            "run `python -m tools.reports.controller_report` first"
        )
    elif args.ekf is not None:
        try:
            ekf = json.loads(args.ekf.read_text())
        except (OSError, ValueError) as exc:
            print(f"reproduce: --ekf {args.ekf}: not readable JSON ({exc})", file=sys.stderr)
            return 2
    wall = time.perf_counter() - t0
    report = write_report(flights, plants, out, fig_dir, wall, args.quick, held_out, ekf, yaw_rows)
    _json_dump(flights, out / "reproduction.json", held_out)
    say(f"wrote {report}, {out / 'reproduction.json'} and figures in {fig_dir} ({wall:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
