"""How the baseline gains in gains.toml were found, and the search every tuned gain set shares.

    python -m flightcore.control.tune {smc,stsmc,pid} [--budget N] [--objective O] [--json]

`coordinate_search` is the one search routine of the project: the fuzzy ranges
(`flightcore.fuzzy.tune`) and the SMC, STSMC and PID gains are all tuned by it, so the baselines
get the same method as the contribution they are compared with (issue 3: "same effort for each").
It multiplies one positive number at a time by `step` or 1/`step`, keeps the first change that
lowers the score, cycles through all the numbers, and takes the square root of the step after a
sweep that found nothing; it stops after `budget` scored candidates or when the step is < 1.02.

Baseline objective (`baseline_score`): the plain sum of ITAE over the six axes of three 30 s
flights, spiral-cylinder (Table 6.2's case) on the thesis plant and on the full plant, and
spiral-cylinder-heavy (1.0 kg flown as 0.65 kg) on the thesis plant: the flights the fuzzy
score flies. A flight with a controller fault or a non-finite ITAE scores +inf.
Why not the fuzzy score itself: its terms are targets relative to the baselines (the thesis's
fuzzy ITAE, our SMC's ITAE, a fifth of SMC's chattering, STSMC's full-plant ITAE). A first
baseline run used its shape instead (sum of 0.3 log ITAE + the heavy/nominal > 1.8 penalty):
that rewards a worse nominal flight (it lowers the ratio) and a 4x smaller psi ITAE as much
as a 4x smaller x ITAE, and it found sets 100x worse in nominal x, y; not kept.

`--objective evalset` scores `flightcore.evalset.training_score` on `flightcore.evalset.TRAINING`
instead (issue 13: the objective and the training flights the fuzzy ranges' search uses too,
with equal budgets; held-out flights judge both).

Parameters searched (Kd = 1 fixes the scale of S, as the fuzzy search keeps Kd in [1, 1.3]):
  smc:   kp, ki, k per group (x/y, z, phi/theta, psi)      12 numbers
  stsmc: kp, ki, k1, k2 per group                            16 numbers
  pid:   the PX4 gains that are non-zero in gains.toml, roll/pitch tied   14 numbers
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from tabulate import tabulate

from flightcore.control.gains import default_gains

if TYPE_CHECKING:
    from flightcore.control.gains import SmcAxisGains, StsmcAxisGains
    from flightcore.experiment import FlightResult

Flat = dict[str, float]
GROUPS = {"pos": ("x", "y"), "z": ("z",), "att": ("phi", "theta"), "psi": ("psi",)}
AXES = ("x", "y", "z", "phi", "theta", "psi")
PID_TIED = {
    "mc_roll_p": ("mc_pitch_p",),
    "mc_rollrate_p": ("mc_pitchrate_p",),
    "mc_rollrate_i": ("mc_pitchrate_i",),
    "mc_rollrate_d": ("mc_pitchrate_d",),
}
PID_KEYS = (
    "mpc_xy_p",
    "mpc_z_p",
    "mpc_xy_vel_p_acc",
    "mpc_xy_vel_i_acc",
    "mpc_xy_vel_d_acc",
    "mpc_z_vel_p_acc",
    "mpc_z_vel_i_acc",
    "mc_roll_p",
    "mc_yaw_p",
    "mc_rollrate_p",
    "mc_rollrate_i",
    "mc_rollrate_d",
    "mc_yawrate_p",
    "mc_yawrate_i",
)


# The sets the search found, from gains.toml. smc, pid: `python -m flightcore.control.tune C
# --budget 80` (issue 3's sum-of-ITAE objective: smc 336.6 -> 68.6, pid 128.9 -> 44.9). stsmc
# (issue 13: the objective, training set and start of the fuzzy ranges' search): round 1
# `python -m flightcore.control.tune stsmc --objective evalset --budget 48` (0 -> -4.70; fuzzy
# round 1: 19.4 -> -5.84), round 2 `... --start searched --budget 100` (-4.70 -> -16.19; fuzzy
# round 2 -5.84 -> -14.47, then -15.50 after its hand-flown changes, docs/fuzzy.md), round 3
# `... --start ROUND2.json --budget 60`, stopped after 31 candidates for CPU time (-16.19 ->
# -17.89). NOT the defaults (gains.toml step 4); `make reproduce` flies them as "C@search".
SEARCHED: dict[str, Flat] = {
    "smc": {
        "pos.kp": 10.976,
        "pos.ki": 21.513,
        "pos.k": 0.0185934,
        "z.kp": 16.464,
        "z.ki": 48.4042,
        "z.k": 0.98,
        "att.kp": 14.2857,
        "att.ki": 100.0,
        "att.k": 4.2,
        "psi.kp": 16.8,
        "psi.ki": 70.56,
        "psi.k": 1.4,
    },
    "stsmc": {
        "pos.kp": 2.857143,
        "pos.ki": 5.6,
        "pos.k1": 0.2142857,
        "pos.k2": 0.02845931,
        "z.kp": 4.285714,
        "z.ki": 12.6,
        "z.k1": 1.4,
        "z.k2": 0.5102041,
        "att.kp": 5.206164,
        "att.ki": 71.42857,
        "att.k1": 6.3,
        "att.k2": 2.603082,
        "psi.kp": 12,
        "psi.ki": 138.2976,
        "psi.k1": 3.4,
        "psi.k2": 2.551021,
    },
    "pid": {
        "mpc_xy_p": 3.92,
        "mpc_z_p": 5.7624,
        "mpc_xy_vel_p_acc": 13.72,
        "mpc_xy_vel_i_acc": 2.0,
        "mpc_xy_vel_d_acc": 0.2,
        "mpc_z_vel_p_acc": 3.06122,
        "mpc_z_vel_i_acc": 2.8,
        "mc_roll_p": 6.5,
        "mc_yaw_p": 15.3664,
        "mc_rollrate_p": 0.15,
        "mc_rollrate_i": 0.76832,
        "mc_rollrate_d": 0.00109329,
        "mc_yawrate_p": 0.5488,
        "mc_yawrate_i": 0.2744,
    },
}


def coordinate_search(
    start: Mapping[str, float],
    score: Callable[[Flat], tuple[float, Any]],
    budget: int,
    step: float = 1.4,
    valid: Callable[[Flat], bool] = lambda p: True,
    say: Callable[[str], None] = print,
) -> tuple[Flat, float, Any, int]:
    """Multiplicative coordinate descent on positive numbers (the module docstring).

    score(p) -> (J, info), lower is better; exceptions ValueError/ArithmeticError count as a
    failed candidate. Returns (best, best J, its info, candidates scored, start included).
    """
    best = dict(start)
    best_j, info = score(best)
    say(f"start: score {best_j:.4f}")
    used = 1
    while used < budget:
        improved = False
        for key in list(best):
            for f in (step, 1.0 / step):
                if used >= budget:
                    break
                cand = dict(best)
                cand[key] *= f
                if not valid(cand):
                    continue
                used += 1
                try:
                    j, inf = score(cand)
                except (ValueError, ArithmeticError) as exc:
                    say(f"[{used}/{budget}] {key} x{f:.3g}: failed ({exc})")
                    continue
                say(f"[{used}/{budget}] {key} x{f:.3g}: score {j:.4f} (best {best_j:.4f})")
                if j < best_j - 1e-3:
                    best, best_j, info, improved = cand, j, inf, True
                    break
        if not improved:
            step = math.sqrt(step)
            if step < 1.02:
                break
    return best, best_j, info, used


# --- the baselines ---------------------------------------------------------------------------


def start_point(controller: str) -> Flat:
    """The gains.toml values as the flat parameter vector the search moves."""
    gs = default_gains()
    if controller == "pid":
        return {k: float(getattr(gs.pid, k)) for k in PID_KEYS}
    table = {"smc": gs.smc, "stsmc": gs.stsmc}[controller]
    keys = ("kp", "ki", "k") if controller == "smc" else ("kp", "ki", "k1", "k2")
    return {f"{g}.{k}": float(getattr(table[axes[0]], k)) for g, axes in GROUPS.items() for k in keys}


def controller_options(controller: str, p: Mapping[str, float]) -> dict[str, Any]:
    """The make_controller options that fly the parameter vector p."""
    gs = default_gains()
    if controller == "pid":
        changes = dict(p)
        for src, dsts in PID_TIED.items():
            for d in dsts:
                changes[d] = p[src]
        return {"pid_gains": replace(gs.pid, **changes)}
    tables: dict[str, Mapping[str, StsmcAxisGains | SmcAxisGains]] = {"smc": gs.smc, "stsmc": gs.stsmc}
    table = tables[controller]
    out = {}
    for g, axes in GROUPS.items():
        ch = {k.split(".", 1)[1]: v for k, v in p.items() if k.startswith(g + ".")}
        for a in axes:
            base: Any = table[a]  # either law's gains: the fields in `ch` are that law's
            out[a] = replace(base, **ch)
    return {"axis_gains": out}


def _fly(controller: str, scenario: str, options: dict[str, Any], plant: str) -> FlightResult:
    from flightcore.experiment import FlightSpec, fly

    return fly(FlightSpec(controller=controller, plant=plant, scenario=scenario, controller_options=options))


def baseline_score(controller: str, p: Mapping[str, float]) -> tuple[float, dict[str, Any]]:
    opts = controller_options(controller, p)
    runs = {
        "thesis": _fly(controller, "spiral-cylinder", opts, "thesis"),
        "full": _fly(controller, "spiral-cylinder", opts, "full"),
        "heavy": _fly(controller, "spiral-cylinder-heavy", opts, "thesis"),
    }
    info: dict[str, Any] = {k: dict(r.metrics.itae) for k, r in runs.items()}
    if any(r.log.fault_ticks for r in runs.values()) or not all(
        math.isfinite(v) for r in runs.values() for v in r.metrics.itae.values()
    ):
        return math.inf, info
    j = sum(v for k in ("thesis", "full", "heavy") for v in info[k].values())
    info["heavy_ratio"] = {a: info["heavy"][a] / max(info["thesis"][a], 1e-12) for a in ("x", "y", "z")}
    info["sum_itae"] = sum(info["thesis"].values()) + sum(info["full"].values())
    return j, info


OBJECTIVES = ("sum-itae", "evalset")


def tune(
    controller: str,
    budget: int,
    step: float = 1.4,
    say: Callable[[str], None] = print,
    objective: str = "sum-itae",
    start: Mapping[str, float] | None = None,
) -> dict[str, Any]:
    """Search `controller`'s gains from `start` (default: the gains.toml values)."""
    start = dict(start_point(controller) if start is None else start)
    if objective == "evalset":
        from flightcore.evalset import reference_summaries, training_score

        refs = reference_summaries()

        def score(p: Flat) -> tuple[float, Any]:
            return training_score(controller, controller_options(controller, p), refs)
    else:

        def score(p: Flat) -> tuple[float, Any]:
            return baseline_score(controller, p)

    j0, info0 = score(start)
    t0 = time.perf_counter()
    best, j, info, used = coordinate_search(start, score, budget, step, say=say)
    return {
        "controller": controller,
        "objective": objective,
        "budget": budget,
        "scored": used,
        "wall_s": time.perf_counter() - t0,
        "start": start,
        "start_score": j0,
        "start_info": info0,
        "best": best,
        "score": j,
        "info": info,
    }


def start_arg(controller: str, value: str) -> Flat | None:
    """The --start point: None (gains.toml), SEARCHED's set, or a JSON file's; ValueError names
    what is wrong with a file (unreadable, other names than `start_point(controller)`'s, a value
    that is not a positive number)."""
    if value == "gains":
        return None
    if value == "searched":
        return dict(SEARCHED[controller])
    try:
        raw = json.loads(open(value).read())
    except (OSError, ValueError) as exc:
        raise ValueError(f"not a readable JSON file ({exc})") from None
    if isinstance(raw, dict) and isinstance(raw.get("best"), dict):
        raw = raw["best"]
    want = set(start_point(controller))
    if not isinstance(raw, dict) or set(raw) != want:
        got = sorted(raw) if isinstance(raw, dict) else type(raw).__name__
        raise ValueError(f"expected the {controller} names {sorted(want)}, got {got}")
    out: Flat = {}
    for k, v in raw.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0.0:
            raise ValueError(f"{k} must be a positive finite number, got {v!r}")
        out[k] = float(v)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m flightcore.control.tune", description=__doc__.split("\n")[0])
    ap.add_argument("controller", choices=("smc", "stsmc", "pid"))
    ap.add_argument("--budget", type=int, default=120, help="scored candidates (3 flights each)")
    ap.add_argument("--step", type=float, default=1.4)
    ap.add_argument(
        "--objective",
        choices=OBJECTIVES,
        default="sum-itae",
        help="sum-itae: the issue-3 objective; evalset: flightcore.evalset's",
    )
    ap.add_argument(
        "--start",
        default="gains",
        help="gains: the gains.toml values; searched: continue from the set in SEARCHED; or a "
        "JSON file (the 'best' of a --json result, or a flat {name: value} of the same names) "
        "(a further round, with the budget the fuzzy ranges' round had)",
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.budget < 1:
        print("tune: --budget must be >= 1", file=sys.stderr)
        return 2
    try:
        start = start_arg(args.controller, args.start)
    except ValueError as exc:
        print(f"tune: --start {args.start}: {exc}", file=sys.stderr)
        return 2
    res = tune(
        args.controller,
        args.budget,
        args.step,
        say=lambda m: print(m, file=sys.stderr, flush=True),
        objective=args.objective,
        start=start,
    )
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        print(
            tabulate(
                [[k, f"{res['start'][k]:.4g}", f"{v:.4g}"] for k, v in res["best"].items()],
                headers=["gain", "start", "best"],
                tablefmt="github",
            )
        )
        print(
            f"score {res['start_score']:.4f} -> {res['score']:.4f} "
            f"({res['scored']} candidates, {res['wall_s']:.0f} s)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
