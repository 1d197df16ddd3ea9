"""Monte-Carlo sweeps: many seeded flights over varied conditions, one row per flight.

    flightcore sweep --scenario spiral-cylinder --controllers fuzzy-stsmc,stsmc,smc,pid \
        --runs 200 --vary mass=0.5:1.2,wind=0:6,gust=0:2 --engine serial|ray --out DIR

Design:

* **Paired runs.** Run r draws one set of conditions (true mass, mean wind, its direction, gust
  rms, the gust noise seed) and every controller flies that same set, so controllers are compared
  on equal footing run by run.
* **Seeded, engine-independent.** Each varied parameter of run r is drawn from its own stream
  ``numpy.random.default_rng([seed, r, crc32(name)])``: a row depends on (seed, r, controller)
  only — not on the engine, the order rows finish in, the number of workers, or which other
  parameters are varied. A flight is the deterministic lockstep loop (`flightcore.loop`), so
  the same case gives the bit-identical row serially and on any Ray worker.
* **One worker function.** `fly_case` is what the serial loop calls and what a Ray task runs.
* **Durable, resumable.** Every finished row is appended (and flushed) to ``rows.csv`` in the
  output folder, floats written as their shortest round-trip repr; a re-run with the same
  settings reads it and flies only the missing (run, controller) pairs, so a killed sweep loses
  at most the flights in progress and a row is never written twice. A folder holds one sweep:
  different settings are refused (``sweep.json`` records them).
* **Outcome flags.** ``crashed``: the state went non-finite, the tilt passed 90 deg or the
  position error passed `LOST_ERROR_M` (flown away); ``failsafe``: the controller held its safe
  output on some tick (non-finite input, `Controller` contract). Metrics of a crashed flight
  are NaN.

Wind comes from the simulator's model by entry point (group ``wheatcopter.wind``), like plants:
flightcore never imports sitl.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
import zlib
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from flightcore.metrics import AXES, INPUTS
from flightcore.ports import Disturbance

WIND_GROUP = "wheatcopter.wind"
LOST_ERROR_M = 5.0  # a position error beyond this is a fly-away: counted as a crash
MAX_TILT_RAD = math.pi / 2

# --vary NAME -> (row column, unit, allowed range). The row column carries the unit.
PARAMETERS: dict[str, tuple[str, str, tuple[float, float]]] = {
    "mass": ("mass_kg", "true vehicle mass, kg (the controller keeps the nominal)", (0.05, 20.0)),
    "wind": ("wind_m_s", "mean wind speed, m/s", (0.0, 30.0)),
    "wind_from": ("wind_from_deg", "direction the wind blows from, deg", (-360.0, 720.0)),
    "gust": ("gust_m_s", "horizontal gust rms, m/s (vertical: half)", (0.0, 15.0)),
}
# Parameters a run draws even when not varied, with the value used then.
WIND_DEFAULTS = {"wind_m_s": 0.0, "wind_from_deg": 0.0, "gust_m_s": 0.0}
METRIC_COLUMNS: tuple[str, ...] = (
    tuple(f"itae_{a}" for a in AXES)
    + tuple(f"max_err_{a}" for a in AXES)
    + tuple(f"tv_{u}_per_s" for u in INPUTS)
)
ROW_COLUMNS: tuple[str, ...] = (
    (
        "run_id",
        "controller",
        "scenario",
        "plant",
        "seed",
        "duration_s",
        "mass_kg",
        "wind_m_s",
        "wind_from_deg",
        "gust_m_s",
        "wind_seed",
    )
    + METRIC_COLUMNS
    + ("crashed", "failsafe", "fault_ticks", "outcome")
)
_INT_COLUMNS = {"run_id", "seed", "wind_seed", "fault_ticks"}
_BOOL_COLUMNS = {"crashed", "failsafe"}
_STR_COLUMNS = {"controller", "scenario", "plant", "outcome"}


class SweepError(ValueError):
    """Bad sweep settings (unknown parameter, empty range, folder of another sweep)."""


@dataclass(frozen=True, slots=True)
class Vary:
    """One varied parameter: uniform on [low, high] (low == high: fixed)."""

    name: str
    low: float
    high: float

    @property
    def column(self) -> str:
        return PARAMETERS[self.name][0]


def parse_vary(text: str) -> tuple[Vary, ...]:
    """``mass=0.5:1.2,wind=0:6`` (a single value fixes a parameter: ``gust=1``)."""
    out: list[Vary] = []
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        name, sep, rng = part.partition("=")
        name = name.strip()
        if not sep or name not in PARAMETERS:
            raise SweepError(
                f"--vary {part!r}: expected NAME=LOW:HIGH with NAME one of {', '.join(PARAMETERS)}"
            )
        lo_s, _, hi_s = rng.partition(":")
        try:
            lo = float(lo_s)
            hi = float(hi_s) if hi_s else lo
        except ValueError:
            raise SweepError(f"--vary {part!r}: LOW and HIGH must be numbers") from None
        allowed = PARAMETERS[name][2]
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi < lo:
            raise SweepError(f"--vary {part!r}: need finite LOW <= HIGH")
        if lo < allowed[0] or hi > allowed[1] or (name == "mass" and lo <= 0):
            raise SweepError(
                f"--vary {part!r}: {name} must lie in [{allowed[0]:g}, "
                f"{allowed[1]:g}] ({PARAMETERS[name][1]})"
            )
        if any(v.name == name for v in out):
            raise SweepError(f"--vary: {name} given twice")
        out.append(Vary(name, lo, hi))
    return tuple(out)


def _stream(seed: int, run_id: int, name: str) -> np.random.Generator:
    return np.random.default_rng([seed, run_id, zlib.crc32(name.encode())])


def draw_conditions(seed: int, run_id: int, vary: Sequence[Vary]) -> dict[str, Any]:
    """The conditions of run `run_id`: one value per varied parameter (row column -> value),
    the wind defaults for the rest, and the gust noise seed. Pure: same inputs, same dict."""
    cond: dict[str, Any] = {"mass_kg": None, **WIND_DEFAULTS}
    for v in vary:
        x = v.low if v.high == v.low else float(_stream(seed, run_id, v.name).uniform(v.low, v.high))
        cond[v.column] = x
    cond["wind_seed"] = int(_stream(seed, run_id, "wind_seed").integers(0, 2**31 - 1))
    return cond


@dataclass(frozen=True, slots=True)
class FlightCase:
    """One flight of a sweep: what the worker needs, nothing else (small, picklable)."""

    run_id: int
    controller: str
    scenario: str
    plant: str
    seed: int
    duration_s: float
    mass_kg: float | None
    wind_m_s: float
    wind_from_deg: float
    gust_m_s: float
    wind_seed: int
    plant_rate_hz: float = 1000.0

    @property
    def key(self) -> tuple[int, str]:
        return (self.run_id, self.controller)


@dataclass(frozen=True)
class SweepConfig:
    scenario: str
    controllers: tuple[str, ...]
    runs: int
    vary: tuple[Vary, ...] = ()
    seed: int = 0
    plant: str = "thesis"
    duration_s: float | None = None  # None: the scenario's
    plant_rate_hz: float = 1000.0

    def __post_init__(self) -> None:
        if not self.controllers:
            raise SweepError("give at least one controller")
        if len(set(self.controllers)) != len(self.controllers):
            raise SweepError(f"a controller is listed twice: {self.controllers}")
        if isinstance(self.runs, bool) or not isinstance(self.runs, int) or self.runs < 1:
            raise SweepError(f"runs must be a positive integer, got {self.runs!r}")
        from flightcore.params import VehicleParams

        for v in self.vary:
            if v.name == "mass":
                try:  # the airframe must be able to hover at the heaviest mass drawn
                    VehicleParams().with_mass(v.high)
                except ValueError as exc:
                    raise SweepError(f"--vary mass up to {v.high:g} kg: {exc}") from None

    def resolved_duration_s(self) -> float:
        from flightcore.scenarios import get_scenario

        return float(self.duration_s or get_scenario(self.scenario).duration_s)

    def cases(self) -> Iterator[FlightCase]:
        """Every flight, run by run (lazily: a million-run sweep is not held in memory)."""
        d = self.resolved_duration_s()
        for r in range(self.runs):
            c = draw_conditions(self.seed, r, self.vary)
            for name in self.controllers:
                yield FlightCase(
                    r, name, self.scenario, self.plant, self.seed, d, plant_rate_hz=self.plant_rate_hz, **c
                )

    @property
    def n_flights(self) -> int:
        return self.runs * len(self.controllers)

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["controllers"] = list(self.controllers)
        d["vary"] = [asdict(v) for v in self.vary]
        d["duration_s"] = self.resolved_duration_s()
        return d


def load_wind(plant: Any, speed_m_s: float, from_deg: float, gust_m_s: float, seed: int) -> Any:
    """The wind disturbance registered under ``wheatcopter.wind`` (the simulator's model)."""
    from importlib.metadata import entry_points

    found = list(entry_points(group=WIND_GROUP))
    if not found:
        raise SweepError(
            f"wind was varied but no wind model is registered (entry point group "
            f"{WIND_GROUP}; install the sitl package: pip install -e .)"
        )
    return found[0].load()(plant, speed_m_s, from_deg, gust_m_s, seed)


def _sum_disturbances(a: Disturbance, b: Disturbance) -> Disturbance:
    from flightcore.types import Vec3, Wrench

    def total(t_s: float) -> Wrench:
        wa, wb = a(t_s), b(t_s)
        return Wrench(
            cast(Vec3, tuple(x + y for x, y in zip(wa.force_world_n, wb.force_world_n))),
            cast(Vec3, tuple(x + y for x, y in zip(wa.torque_body_nm, wb.torque_body_nm))),
        )

    return total


def fly_case(case: FlightCase) -> dict[str, Any]:
    """Fly one case and return its row (ROW_COLUMNS). The worker of both engines."""
    from flightcore.experiment import FlightSpec, build
    from flightcore.loop import simulate
    from flightcore.metrics import compute_metrics, max_abs_error, tracking_error

    spec = FlightSpec(
        controller=case.controller,
        plant=case.plant,
        scenario=case.scenario,
        duration_s=case.duration_s,
        true_mass_kg=case.mass_kg,
        plant_rate_hz=case.plant_rate_hz,
    ).resolved()
    plant, controller, trajectory, disturbance = build(spec)
    if case.wind_m_s > 0.0 or case.gust_m_s > 0.0:
        wind = load_wind(plant, case.wind_m_s, case.wind_from_deg, case.gust_m_s, case.wind_seed)
        disturbance = wind if disturbance is None else _sum_disturbances(disturbance, wind)
    row: dict[str, Any] = {k: getattr(case, k) for k in ROW_COLUMNS if hasattr(case, k)}
    row["mass_kg"] = case.mass_kg if case.mass_kg is not None else spec.params.mass_kg
    nan = dict.fromkeys(METRIC_COLUMNS, math.nan)
    try:
        log = simulate(
            plant,
            controller,
            trajectory,
            spec.duration_s,
            spec.plant_rate_hz,
            disturbance=disturbance,
            progress=False,
            plant_name=case.plant,
        )
    except ArithmeticError as exc:  # a diverged plant overflowing: this flight crashed
        row.update(
            nan, crashed=True, failsafe=False, fault_ticks=0, outcome=f"diverged: {type(exc).__name__}: {exc}"
        )
        return {k: row[k] for k in ROW_COLUMNS}
    finite = bool(np.all(np.isfinite(log.state6)) and np.all(np.isfinite(log.u)))
    outcome = "ok"
    if not finite:
        outcome = "non-finite state"
        row.update(nan)
    else:
        err = tracking_error(log.state6, log.ref6)
        worst = np.atleast_1d(max_abs_error(err))  # per column of the N x 6 error
        tilt = float(np.max(np.abs(log.euler[:, :2])))
        m = compute_metrics(log.t, log.state6, log.ref6, log.u)
        row.update({f"itae_{a}": m.itae[a] for a in AXES})
        row.update({f"max_err_{a}": float(worst[i]) for i, a in enumerate(AXES)})
        row.update({f"tv_{u}_per_s": m.chattering[u]["tv_per_s"] for u in INPUTS})
        if tilt > MAX_TILT_RAD:
            outcome = f"tilt {math.degrees(tilt):.0f} deg"
        elif max(worst[:3]) > LOST_ERROR_M:
            outcome = f"position error {max(worst[:3]):.1f} m"
    row["crashed"] = outcome != "ok"
    row["failsafe"] = log.fault_ticks > 0
    row["fault_ticks"] = int(log.fault_ticks)
    row["outcome"] = outcome if not row["failsafe"] or outcome != "ok" else f"failsafe: {log.first_fault}"
    return {k: row[k] for k in ROW_COLUMNS}


# ------------------------------------------------------------------------------- row storage


def _format(v: Any) -> str:
    return repr(v) if isinstance(v, float) else str(v)


def _parse(col: str, text: str) -> Any:
    if col in _STR_COLUMNS:
        return text
    if col in _BOOL_COLUMNS:
        return text == "True"
    if col in _INT_COLUMNS:
        return int(text)
    return float(text)


def read_rows(path: Path) -> list[dict[str, Any]]:
    """Rows of a rows.csv journal (a last line cut by a kill is dropped)."""
    if not path.exists():
        return []
    rows = []
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return []
        if tuple(header) != ROW_COLUMNS:
            raise SweepError(f"{path}: columns differ from this version's; use a new --out")
        for rec in reader:
            if len(rec) != len(ROW_COLUMNS):
                continue  # a partial line written as the process died
            try:
                rows.append({c: _parse(c, t) for c, t in zip(ROW_COLUMNS, rec)})
            except ValueError:
                continue
    return rows


class RowJournal:
    """Append-only rows.csv: each row flushed as it lands, keyed by (run_id, controller)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.rows = {(r["run_id"], r["controller"]): r for r in read_rows(path)}
        new = not path.exists() or path.stat().st_size == 0
        if not new:
            self._trim_partial_line()
        self._f = path.open("a", newline="")
        self._w = csv.writer(self._f)
        if new:
            self._w.writerow(ROW_COLUMNS)
            self._f.flush()

    def _trim_partial_line(self) -> None:
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            self.path.write_bytes(data[: data.rfind(b"\n") + 1])

    def __contains__(self, key: tuple[int, str]) -> bool:
        return key in self.rows

    def add(self, row: dict[str, Any]) -> None:
        key = (row["run_id"], row["controller"])
        if key in self.rows:
            return  # idempotent: a retried flight lands once
        self.rows[key] = row
        self._w.writerow([_format(row[c]) for c in ROW_COLUMNS])
        self._f.flush()

    def close(self) -> None:
        self._f.flush()
        os.fsync(self._f.fileno())
        self._f.close()


def sorted_rows(rows: Iterable[dict[str, Any]], controllers: Sequence[str]) -> list[dict[str, Any]]:
    order = {c: i for i, c in enumerate(controllers)}
    return sorted(rows, key=lambda r: (r["run_id"], order.get(r["controller"], len(order))))


def write_tables(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """results.csv (always) and results.parquet (when pyarrow is installed)."""
    written = []
    p = out / "results.csv"
    with p.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(ROW_COLUMNS)
        w.writerows([_format(r[c]) for c in ROW_COLUMNS] for r in rows)
    written.append(p)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    table = pa.Table.from_pylist(rows, schema=_arrow_schema(pa))
    pq.write_table(table, out / "results.parquet")
    written.append(out / "results.parquet")
    return written


def _arrow_schema(pa: Any) -> Any:
    def typ(c: str) -> Any:
        if c in _STR_COLUMNS:
            return pa.string()
        if c in _BOOL_COLUMNS:
            return pa.bool_()
        if c in _INT_COLUMNS:
            return pa.int64()
        return pa.float64()

    return pa.schema([(c, typ(c)) for c in ROW_COLUMNS])


# ------------------------------------------------------------------------------- running


@dataclass
class SweepResult:
    config: SweepConfig
    rows: list[dict[str, Any]]
    flown: int  # flights flown by this call (the rest were already in the journal)
    wall_s: float
    engine: str
    workers: int
    files: list[Path] = field(default_factory=list)

    @property
    def flights_per_min(self) -> float:
        return 60.0 * self.flown / self.wall_s if self.wall_s > 0 else math.nan


def _check_folder(config: SweepConfig, out: Path) -> None:
    """One sweep per folder; the same settings with another number of runs extend or cut it
    (run r's conditions do not depend on the number of runs)."""
    meta = out / "sweep.json"
    want = config.to_json()
    if meta.exists():
        have = json.loads(meta.read_text())
        if {**have, "runs": 0} != {**want, "runs": 0}:
            raise SweepError(
                f"{out} holds another sweep ({meta}: {have}); use a new --out or the same settings to resume"
            )
        if have["runs"] >= want["runs"]:
            return
    meta.write_text(json.dumps(want, indent=1))


def run_sweep(
    config: SweepConfig,
    out: str | Path,
    engine: str = "serial",
    address: str | None = None,
    cpus: int | None = None,
    progress: bool | None = None,
    worker: Callable[[FlightCase], dict[str, Any]] = fly_case,
) -> SweepResult:
    """Fly every case not yet in `out`/rows.csv on `engine`, then write the tables.
    `worker`: the function that flies one case (`fly_case`; a wrapper of it in tests)."""
    from flightcore.engine import check_engine, cluster_cpus, ray_map_unordered, ray_session

    check_engine(engine)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _check_folder(config, out)
    journal = RowJournal(out / "rows.csv")
    todo = [c for c in config.cases() if c.key not in journal]
    bar = _progress_bar(len(todo), config.n_flights - len(todo), config.n_flights, progress, engine)
    t0 = time.perf_counter()
    workers = 1
    try:
        if engine == "serial":
            for case in todo:
                journal.add(worker(case))
                bar.update(1)
        elif todo:
            with ray_session(address, num_cpus=cpus) as ray:
                workers = cluster_cpus(ray)
                for _, row in ray_map_unordered(ray, worker, todo):
                    journal.add(row)
                    bar.update(1)
    finally:
        bar.close()
        journal.close()
    wall = time.perf_counter() - t0
    rows = sorted_rows((r for r in journal.rows.values() if r["run_id"] < config.runs), config.controllers)
    files = write_tables(rows, out)
    return SweepResult(config, rows, len(todo), wall, engine, workers, files)


def _progress_bar(n: int, done: int, total: int, enabled: bool | None, engine: str) -> Any:
    from tqdm import tqdm

    disable = (not sys.stderr.isatty()) if enabled is None else not enabled
    return tqdm(
        total=n,
        disable=disable,
        unit="flight",
        file=sys.stderr,
        desc=f"sweep ({engine}, {done}/{total} already done)",
    )


# ------------------------------------------------------------------------------- summary

PERCENTILES = (5, 50, 95)
SUMMARY_METRICS = ("itae_x", "itae_y", "itae_z", "itae_psi", "max_err_z")


def summarize(
    rows: Sequence[dict[str, Any]], controllers: Sequence[str], metrics: Sequence[str] = SUMMARY_METRICS
) -> list[dict[str, Any]]:
    """Per controller: flights, crash and failsafe rates, and percentiles of each metric over
    the flights that did not crash."""
    table = []
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c]
        ok = [r for r in mine if not r["crashed"]]
        row: dict[str, Any] = {
            "controller": c,
            "flights": len(mine),
            "crashed_pct": 100.0 * (len(mine) - len(ok)) / max(1, len(mine)),
            "failsafe_pct": 100.0 * sum(r["failsafe"] for r in mine) / max(1, len(mine)),
        }
        for m in metrics:
            vals = np.array([r[m] for r in ok], dtype=float)
            for p in PERCENTILES:
                row[f"{m}_p{p}"] = float(np.percentile(vals, p)) if len(vals) else math.nan
        table.append(row)
    return table


def summary_markdown(summary: list[dict[str, Any]], metrics: Sequence[str] = SUMMARY_METRICS) -> str:
    """One GitHub table: p50 [p5, p95] per metric."""
    from tabulate import tabulate

    def cell(r: dict[str, Any], m: str) -> str:
        lo, mid, hi = (r[f"{m}_p{p}"] for p in PERCENTILES)
        return "-" if math.isnan(mid) else f"{mid:.3g} [{lo:.3g}, {hi:.3g}]"

    headers = ["controller", "flights", "crashed %", "failsafe %"] + [f"{m} p50 [p5, p95]" for m in metrics]
    body = [
        [
            r["controller"],
            r["flights"],
            f"{r['crashed_pct']:.1f}",
            f"{r['failsafe_pct']:.1f}",
            *(cell(r, m) for m in metrics),
        ]
        for r in summary
    ]
    return tabulate(body, headers=headers, tablefmt="github")


def plot_sweep(
    rows: Sequence[dict[str, Any]], config: SweepConfig, out_dir: str | Path, prefix: str = "sweep"
) -> list[Path]:
    """<prefix>_itae.png: ITAE distributions per axis and controller (box plots over the
    flights that did not crash, log scale); <prefix>_failures.png: the failure map over the
    first two varied parameters (one panel per controller, crashes and failsafes marked)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flightcore.plots import save_figure

    out = Path(out_dir)
    written = []
    fig, axs = plt.subplots(2, 3, figsize=(12, 6.5))
    for ax, a in zip(axs.flat, AXES):
        data = [
            [r[f"itae_{a}"] for r in rows if r["controller"] == c and not r["crashed"]]
            for c in config.controllers
        ]
        ax.boxplot(
            [d if d else [math.nan] for d in data],
            whis=(5, 95),
            showfliers=True,
            flierprops={"markersize": 2},
        )
        ax.set_xticks(range(1, len(config.controllers) + 1), config.controllers, rotation=20, fontsize=8)
        ax.set_yscale("log")
        ax.set_title(f"ITAE {a}")
    written.append(
        save_figure(
            fig,
            out / f"{prefix}_itae.png",
            f"{config.scenario} on the {config.plant} plant, {config.runs} runs (whiskers p5-p95)",
        )
    )
    cols = [v.column for v in config.vary if v.high > v.low][:2]
    if cols:
        from matplotlib.colors import LogNorm

        n = len(config.controllers)
        fig, axs = plt.subplots(
            1,
            n + 1,
            figsize=(3.6 * n + 1.0, 3.6),
            squeeze=False,
            gridspec_kw={"width_ratios": [1.0] * n + [0.05]},
        )
        cax, axs = axs[0][n], axs[:, :n]
        for ax in axs[0][1:]:
            ax.sharey(axs[0][0])
        up = [r["itae_x"] + r["itae_y"] + r["itae_z"] for r in rows if not r["crashed"]]
        up = [v for v in up if v > 0] or [1.0]
        norm = LogNorm(min(up), max(max(up), min(up) * 1.01))
        sc = None
        for ax, c in zip(axs[0], config.controllers):
            mine = [r for r in rows if r["controller"] == c]
            x = np.array([r[cols[0]] for r in mine])
            y = np.array([r[cols[1]] for r in mine]) if len(cols) > 1 else np.zeros(len(mine))
            crash = np.array([r["crashed"] for r in mine], dtype=bool)
            fs = np.array([r["failsafe"] and not r["crashed"] for r in mine], dtype=bool)
            good = ~crash & ~fs
            # flights that stayed up, coloured by their summed position ITAE (one scale for all
            # panels): where a controller degrades before it fails
            pos = np.array([r["itae_x"] + r["itae_y"] + r["itae_z"] for r in mine])
            sc = ax.scatter(
                x[good],
                y[good],
                s=10,
                c=pos[good],
                cmap="viridis",
                norm=norm,
                label="flew (colour: ITAE x+y+z)",
            )
            ax.scatter(x[fs], y[fs], s=14, c="tab:orange", marker="s", label="failsafe")
            ax.scatter(x[crash], y[crash], s=18, c="tab:red", marker="x", label="crashed")
            ax.set_title(f"{c}: {int(crash.sum())}/{len(mine)} crashed", fontsize=9)
            ax.set_xlabel(cols[0])
        axs[0][0].set_ylabel(cols[1] if len(cols) > 1 else "")
        axs[0][-1].legend(fontsize=7, loc="upper right")
        if sc is not None:
            fig.colorbar(sc, cax=cax, label="ITAE x+y+z")
        else:
            cax.set_visible(False)
        written.append(save_figure(fig, out / f"{prefix}_failures.png", "failure map"))
    return written


def rows_equal(a: Sequence[dict[str, Any]], b: Sequence[dict[str, Any]]) -> bool:
    """Row-for-row equality, NaN equal to NaN (a crashed flight's metrics)."""
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b):
        for c in ROW_COLUMNS:
            x, y = ra[c], rb[c]
            if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
                continue
            if x != y:
                return False
    return True
