"""PNG map of a plan (matplotlib, Agg): field (holes white), footprints, path, capture points, home,
a scale bar and a North arrow, in the local frame (metres East/North of the frame origin)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from survey.plan import SurveyPlan


def _nice_length(span_m: float) -> float:
    """A 1/2/5 x 10^k length near a fifth of the span."""
    target = max(span_m / 5.0, 1e-3)
    k = 10.0 ** math.floor(math.log10(target))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * k >= target:
            return m * k
    return 10.0 * k


def write_png(plan: SurveyPlan, path: str | Path, dpi: int = 120) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon as MplPolygon

    poly = plan.field.polygon_m
    fig, ax = plt.subplots(figsize=(9.5, 7))
    ax.add_patch(
        MplPolygon(
            list(poly.exterior.coords),
            closed=True,
            facecolor="#e9d98b",
            edgecolor="#7a6a1f",
            lw=1.5,
            label="field",
            zorder=1,
        )
    )
    for hole in poly.interiors:
        ax.add_patch(
            MplPolygon(
                list(hole.coords), closed=True, facecolor="white", edgecolor="#7a6a1f", lw=1.0, zorder=1
            )
        )
    for i, fp in enumerate(plan.footprints()):
        ax.add_patch(
            MplPolygon(
                list(fp.exterior.coords),
                closed=True,
                facecolor="#4a90d9",
                alpha=0.18,
                edgecolor="#2a60a9",
                lw=0.5,
                zorder=2,
                label="photo footprint" if i == 0 else None,
            )
        )
    xs = [p[0] for p in plan.path_xyz]
    ys = [p[1] for p in plan.path_xyz]
    ax.plot(xs, ys, "-", color="#c0392b", lw=1.2, label="path", zorder=3)
    caps = plan.captures_xy
    if caps:
        ax.plot(
            [c[0] for c in caps], [c[1] for c in caps], "o", color="#1f3b73", ms=3, label="capture", zorder=4
        )
    hx, hy = plan.home_xy
    ax.plot([hx], [hy], "^", color="black", ms=8, label="home", zorder=5)
    minx, miny, maxx, maxy = poly.bounds
    for fp in plan.footprints():
        a, b, c, d = fp.bounds
        minx, miny, maxx, maxy = min(minx, a), min(miny, b), max(maxx, c), max(maxy, d)
    span = max(maxx - minx, maxy - miny, 1.0)
    pad = 0.08 * span
    ax.set_xlim(minx - pad, maxx + pad)
    ax.set_ylim(miny - 2 * pad, maxy + pad)
    ax.set_aspect("equal")
    # scale bar (lower left) and North arrow (upper right)
    bar = _nice_length(span)
    x0, y0 = minx, miny - 1.3 * pad
    ax.plot([x0, x0 + bar], [y0, y0], color="black", lw=3, solid_capstyle="butt")
    ax.text(x0 + bar / 2, y0 + 0.15 * pad, f"{bar:g} m", ha="center", va="bottom", fontsize=9)
    ax.annotate(
        "N",
        xy=(maxx + 0.5 * pad, maxy + 0.6 * pad),
        xytext=(maxx + 0.5 * pad, maxy - 0.4 * pad),
        ha="center",
        fontsize=10,
        arrowprops=dict(arrowstyle="->", lw=1.5),
    )
    s = plan.summary()
    ax.set_title(
        f"{plan.field.name}: {s['lanes']} lanes, {s['captures']} photos, "
        f"{s['path_length_m']:.0f} m, {s['flight_time_s'] / 60:.1f} min; "
        f"imaged {s['imaged_fraction'] * 100:.1f} %",
        fontsize=10,
    )
    ax.set_xlabel("East (m)")
    ax.set_ylabel("North (m)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, framealpha=0.8)
    ax.grid(True, lw=0.3, alpha=0.5)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
