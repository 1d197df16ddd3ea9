"""The SITL vehicle's flight-core log: write it (.npz / .csv), read it back, measure tracking.

The log is a `flightcore.loop.SimLog` (true state, reference, U1-U4, rotor commands, gains,
sliding variables: what `flightcore`'s plots read) taken at `--log-rate`, plus what only the
vehicle has: the state *estimate* the controller flew on, the reference yaw, the flight mode
(index into `FlightMode`, names stored beside it) and the armed flag. Rows where the commander
gave no reference (disarmed or idling on the ground) have NaN references and controller outputs.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flightcore.api.vehicle import FlightMode
from flightcore.loop import SIMLOG_ARRAYS, SimLog

MODE_NAMES = tuple(m.name for m in FlightMode)


def write_flight_log(log: SimLog, path: str | Path, extra: dict[str, np.ndarray] | None = None) -> Path:
    """.csv: SimLog.to_csv (the columns flightcore's plots read); .npz: every SimLog array, the
    estimate, the reference yaw, the mode and armed columns, and the metadata."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".csv":
        return log.to_csv(path)
    arrays = log_arrays(log, extra)
    arrays["meta"] = np.array(repr(log.meta))
    # allow_pickle named: numpy's stubs would otherwise read the first array as that flag
    np.savez_compressed(path, allow_pickle=False, **arrays)
    return path


def log_arrays(log: SimLog, extra: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """The log as the name -> array mapping a .npz holds (what `load_flight_log` returns)."""
    arrays = {name: getattr(log, name) for name in SIMLOG_ARRAYS}
    arrays.update(extra or {})
    arrays.update(
        gain_names=np.array(log.gain_names),
        mode_names=np.array(MODE_NAMES),
        controller=np.array(log.controller),
        plant=np.array(log.plant),
    )
    return arrays


def load_flight_log(path: str | Path) -> dict[str, Any]:
    """Every array of a .npz flight log by name (plus `meta` as a dict)."""
    with np.load(Path(path), allow_pickle=False) as z:
        out: dict[str, Any] = {k: z[k] for k in z.files}
    out["meta"] = ast.literal_eval(str(out["meta"])) if "meta" in out else {}
    return out


def read_simlog(path: str | Path) -> SimLog:
    """A .npz flight log back as a `flightcore.loop.SimLog` (for `flightcore.plots.plot_flight`)."""
    d = load_flight_log(path)
    return SimLog(
        **{k: d[k] for k in SIMLOG_ARRAYS if k in d},
        gain_names=tuple(str(n) for n in d["gain_names"]),
        controller=str(d["controller"]),
        plant=str(d["plant"]),
        meta=d["meta"],
    )


@dataclass(frozen=True, slots=True)
class TrackingError:
    """Distance between the true position and the reference over the selected rows (m)."""

    samples: int
    duration_s: float
    rms_m: float
    max_m: float
    p95_m: float
    rms_horizontal_m: float
    max_horizontal_m: float

    def as_dict(self) -> dict[str, float]:
        return {f: getattr(self, f) for f in self.__dataclass_fields__}


def tracking_error(
    log: dict[str, np.ndarray],
    mode: FlightMode | None = FlightMode.AUTO_MISSION,
    t_min_s: float = -np.inf,
    t_max_s: float = np.inf,
) -> TrackingError:
    """Tracking error of a loaded log, in `mode` (None = whenever a reference exists)."""
    t = log["t"]
    err = log["position"] - log["ref_position"]
    sel = np.isfinite(err).all(axis=1) & (t >= t_min_s) & (t <= t_max_s)
    if mode is not None:
        names = [str(n) for n in log["mode_names"]]
        sel &= log["mode"] == names.index(mode.name)
    if not sel.any():
        raise ValueError(f"no logged rows with a reference{'' if mode is None else ' in ' + mode.name}")
    e3 = np.linalg.norm(err[sel], axis=1)
    eh = np.linalg.norm(err[sel, :2], axis=1)
    ts = t[sel]
    return TrackingError(
        int(sel.sum()),
        float(ts[-1] - ts[0]),
        float(np.sqrt(np.mean(e3**2))),
        float(e3.max()),
        float(np.percentile(e3, 95)),
        float(np.sqrt(np.mean(eh**2))),
        float(eh.max()),
    )
