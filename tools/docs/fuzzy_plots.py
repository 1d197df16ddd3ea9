"""Figures of the fuzzy schedulers, like the thesis's Appendix G: every input and output set.

    python -m tools.docs.fuzzy_plots [--ranges FILE] [--out docs/figures]

writes, per axis, `fuzzy_<axis>_pid.png` (|e| sets; Kp, Ki, Kd sets; the resulting gain curves)
and `fuzzy_<axis>_st.png` (|S| sets; k1, k2 sets; curves). The scheduled gains of a flight
(Fig. 6.7) are drawn by `flightcore.plots.plot_gains` from the flight's log.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from flightcore.fuzzy.config import AXES, FuzzyConfig, MamdaniSpec, Variable, load_config
from flightcore.fuzzy.fast import fast_schedulers
from flightcore.fuzzy.systems import universe
from flightcore.plots import save_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes

UNITS = {"x": "m", "y": "m", "z": "m", "phi": "rad", "theta": "rad", "psi": "rad"}


def _sets(ax: Axes, var: Variable, points: int, title: str) -> None:
    import skfuzzy as fuzz

    grid = universe(var, points)
    for label, abc in zip(var.labels, var.triangles()):
        ax.plot(grid, fuzz.trimf(grid, list(abc)), label=label)
    ax.set_title(title, fontsize=9)
    ax.set_ylim(-0.02, 1.3)  # headroom for the legend
    ax.set_ylabel("membership")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=len(var.labels), loc="upper center")


def plot_system(spec: MamdaniSpec, cfg: FuzzyConfig, path: Path) -> Path:
    n = 1 + len(spec.outputs) + 1
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 2.8))
    unit = UNITS[spec.axis]
    what = "|e|" if spec.name.endswith("pid") else "|S|"
    _sets(
        axes[0],
        spec.input,
        cfg.universe_points,
        f"{spec.axis}: input {what}" + (f" ({unit})" if what == "|e|" else ""),
    )
    for ax, out in zip(axes[1:], spec.outputs):
        _sets(ax, out, cfg.universe_points, f"{spec.axis}: output {out.name}")
    fast = fast_schedulers(cfg)[spec.name]
    xs = np.linspace(spec.input.lo, spec.input.hi, 600)
    ys = np.array([fast.evaluate(float(x)) for x in xs])
    ax = axes[-1]
    for j, out in enumerate(spec.outputs):
        ax.plot(xs, ys[:, j], label=out.name)
    ax.set_title(f"{spec.axis}: gains vs {what} (centroid)", fontsize=9)
    ax.set_xlabel(what)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, path)


def plot_all(cfg: FuzzyConfig, out_dir: Path, axes: tuple[str, ...] = AXES) -> list[Path]:
    paths = []
    for axis in axes:
        for spec in (cfg.axes[axis].pid, cfg.axes[axis].st):
            kind = "pid" if spec is cfg.axes[axis].pid else "st"
            paths.append(plot_system(spec, cfg, out_dir / f"fuzzy_{axis}_{kind}.png"))
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ranges", type=Path, default=None, help="ranges TOML (default: shipped)")
    ap.add_argument("--out", type=Path, default=Path("docs/figures"))
    ap.add_argument(
        "--axis", action="append", choices=AXES, help="only this axis (repeatable; default: all six)"
    )
    args = ap.parse_args(argv)
    matplotlib.use("Agg")  # files only: the entry point picks the backend, not the module import
    for p in plot_all(load_config(args.ranges), args.out, tuple(args.axis or AXES)):
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
