"""Reference logs for the flight-core speed work: short flights of every controller on both
plants, sampled every `STRIDE` ticks, written to tests/speed/reference_logs.npz.

    python -m benchmarks.reference_logs [--out tests/speed/reference_logs.npz]

The stored fixture was written by this script at commit 53f28c6 (before any speed change), so
`tests/speed/test_reference_logs.py` checks that the flight core of today still flies those
flights to within 1e-9 relative per sample. Re-running it on a later commit overwrites the
baseline: do that only for a deliberate change of the laws, and say so in the commit.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from flightcore.experiment import FlightSpec, build
from flightcore.loop import SimLog, simulate

CONTROLLERS: tuple[str, ...] = ("fuzzy-stsmc", "stsmc", "smc", "pid")
PLANTS: tuple[str, ...] = ("thesis", "full")
DURATION_S = 3.0  # the square's first climb: take-off transient, every loop active
STRIDE = 25  # every 25th tick (40 samples per simulated second) keeps the file small
DEFAULT_OUT = Path(__file__).resolve().parent.parent / "tests" / "speed" / "reference_logs.npz"


def fly(controller: str, plant: str, duration_s: float = DURATION_S) -> SimLog:
    """The square mission (Table 6.1) at 1 kHz, flown from rest, `duration_s` seconds."""
    spec = FlightSpec(
        controller=controller, plant=plant, trajectory="square", duration_s=duration_s
    ).resolved()
    p, c, traj, dist = build(spec)
    return simulate(p, c, traj, duration_s, 1000.0, disturbance=dist, progress=False)


def sampled_table(log: SimLog, stride: int = STRIDE) -> np.ndarray:
    """Every `stride`-th row of the log's CSV table plus the velocity, Euler rates and rotor
    speeds the CSV leaves out."""
    full = np.hstack([log.table(), log.velocity, log.euler_rate, log.omega])
    return full[::stride].copy()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m benchmarks.reference_logs", description=__doc__.splitlines()[0] if __doc__ else None
    )
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    arrays: dict[str, np.ndarray] = {}
    for plant in PLANTS:
        for name in CONTROLLERS:
            arrays[f"{name}@{plant}"] = sampled_table(fly(name, plant))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, allow_pickle=False, **arrays)
    print(f"wrote {len(arrays)} reference logs to {args.out} ({args.out.stat().st_size / 1024:.0f} KiB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
