"""PNG figures of one flight, after the thesis's Chapter 6 figures (matplotlib, Agg backend).

* tracking.png — position and attitude vs their references (Fig. 6.1 / 6.3 / 6.11)
* path_3d.png — the 3-D path and the reference (Fig. 6.2 / 6.4 / 6.12)
* virtual_inputs.png — Ux, Uy, Uz of the outer loop (Fig. 6.5 / 6.13)
* control_inputs.png — U1 (thrust) and U2..U4 (torques) (Fig. 6.6 / 6.14)
* gains.png — the per-axis gains over time, when the controller logs gains that change
  (Fig. 6.7, the fuzzy-tuned gains)
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np

from flightcore.loop import SimLog

if TYPE_CHECKING:
    from matplotlib.figure import Figure

_AXES = (("x", "m"), ("y", "m"), ("z", "m"), ("phi", "rad"), ("theta", "rad"), ("psi", "rad"))
_MAX_POINTS = 20000  # plotted samples per line: the eye cannot see more, the file stays small


def _stride(n: int) -> int:
    return max(1, n // _MAX_POINTS)


def save_figure(fig: Figure, path: str | Path, title: str | None = None) -> Path:
    """Title (if any), tight layout, write a 110 dpi PNG (folder created), close: every figure
    of the project ends this way."""
    path = Path(path)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_flight(log: SimLog, out_dir: str | Path, title: str = "") -> list[Path]:
    """Write the figures for `log` into out_dir (created); returns the paths written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    k = _stride(len(log.t))
    t = log.t[::k]
    act, ref = log.state6[::k], log.ref6[::k]
    written: list[Path] = []

    def save(fig: Figure, name: str) -> None:
        written.append(save_figure(fig, out / name, title))

    fig, axs = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for i, (name, unit) in enumerate(_AXES):
        ax = axs[i % 3, i // 3]
        ax.plot(t, ref[:, i], "--", color="tab:red", lw=1.2, label=f"{name} desired")
        ax.plot(t, act[:, i], color="tab:blue", lw=1.0, label=f"{name} actual")
        ax.set_ylabel(f"{name} ({unit})")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    for ax in axs[-1]:
        ax.set_xlabel("time (s)")
    save(fig, "tracking.png")

    fig = plt.figure(figsize=(8, 7))
    ax3 = fig.add_subplot(projection="3d")
    ax3.plot(ref[:, 0], ref[:, 1], ref[:, 2], "--", color="tab:red", lw=1.2, label="desired")
    ax3.plot(act[:, 0], act[:, 1], act[:, 2], color="tab:blue", lw=1.0, label="actual")
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.legend()
    save(fig, "path_3d.png")

    fig, axs = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for i, name in enumerate(("Ux", "Uy", "Uz")):
        axs[i].plot(t, log.virtual[::k, i], lw=0.8)
        axs[i].set_ylabel(f"{name} (N)")
        axs[i].grid(alpha=0.3)
    axs[-1].set_xlabel("time (s)")
    save(fig, "virtual_inputs.png")

    fig, axs = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    for i, (name, unit) in enumerate((("U1", "N"), ("U2", "N m"), ("U3", "N m"), ("U4", "N m"))):
        axs[i].plot(t, log.u[::k, i], lw=0.8)
        axs[i].set_ylabel(f"{name} ({unit})")
        axs[i].grid(alpha=0.3)
    axs[-1].set_xlabel("time (s)")
    save(fig, "control_inputs.png")

    if log.gains.shape[1] and np.ptp(log.gains, axis=0).max() > 0.0:
        written.append(plot_gains(log, out, title))
    return written


def plot_gains(log: SimLog, out_dir: str | Path, title: str = "") -> Path:
    """gains.png: one panel per axis, every logged gain of that axis over time (Fig. 6.7)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    k = _stride(len(log.t))
    t = log.t[::k]
    fig, axs = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for i, (axis, _unit) in enumerate(_AXES):
        ax = axs[i % 3, i // 3]
        for j, name in enumerate(log.gain_names):
            if name.endswith(f"_{axis}"):
                ax.plot(t, log.gains[::k, j], lw=0.9, label=name.rsplit("_", 1)[0])
        ax.set_ylabel(axis)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7, ncol=5)
    for ax in axs[-1]:
        ax.set_xlabel("time (s)")
    return save_figure(fig, out / "gains.png", f"{title}: gains" if title else None)
