"""A georeferenced synthetic wheat field: ground-truth heads at fixed places on the Earth, and what a
camera at a given pose sees of them.

The field is divided into `cell_m` squares (field-local metres, x East, y North, origin the field's
local frame `survey.field.Field`). Each cell's heads are drawn once from its own seeded generator —
a Poisson count from the head density at the cell centre, positions along crop rows running East
(`row_spacing_mm`, the canopy generator's row model), sizes, orientations and maturity from the
canopy spec's ranges — so two photos that overlap see the *same* heads at the same places.

`render(view)` projects the heads inside the view through a pinhole camera at the view's pose
(position, height above the canopy, attitude quaternion NED/FRD; image top towards the vehicle's
nose, optical axis along body +z, i.e. nadir when level) and draws them with
`survey.synthetic.canopy.generate_canopy(spec, heads=...)`, which adds the soil, leaves, occlusion,
lighting and noise (those are not georeferenced: clutter, freshly drawn per photo). The nadir GSD is
height / focal length in pixels, so a HERO9 Wide at 4 m above the canopy renders at 1.73 mm/px.
The projection is rectilinear at the lens's central focal length: the Wide lens's fisheye stretching
towards the edges is not modelled (documented in docs/capture.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from survey.synthetic.canopy import CanopySpec, HeadPlacement, SyntheticImage, generate_canopy


@dataclass(frozen=True)
class CameraView:
    """Where the camera is and how it looks. Metres, field-local (x East, y North); `q_wxyz` is
    the vehicle's attitude (NED/FRD), the camera fixed to it looking down its body z axis."""

    x_m: float
    y_m: float
    height_above_canopy_m: float
    q_wxyz: tuple[float, float, float, float]
    image_width_px: int
    image_height_px: int
    focal_length_px: float

    @property
    def nadir_gsd_mm_px(self) -> float:
        return self.height_above_canopy_m * 1000.0 / self.focal_length_px


@dataclass(frozen=True)
class FieldView:
    """A rendered photo and its ground truth."""

    image: SyntheticImage
    heads_in_frame: int  # head centres inside the image (hidden or not)
    labelled_heads: int  # heads >= 30 % visible (GWHD rule): what a counter should find
    gsd_mm_px: float  # at nadir
    area_m2: float  # image area x GSD^2

    @property
    def image_rgb(self) -> np.ndarray:
        return self.image.image_rgb


def rotation_body_to_ned(q: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z) or 1.0
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


class FieldScene:
    """Heads of a field, generated lazily per cell and cached (deterministic per seed)."""

    def __init__(
        self,
        heads_per_m2: Callable[[float, float], float],
        bounds_m: tuple[float, float, float, float],
        seed: int = 0,
        cell_m: float = 1.0,
        template: CanopySpec | None = None,
        inside: Callable[[float, float], bool] | None = None,
    ) -> None:
        """`heads_per_m2(x, y)` the density; `bounds_m` (xmin, ymin, xmax, ymax) where wheat grows;
        `inside(x, y)` an optional finer test (the field polygon)."""
        self.heads_per_m2 = heads_per_m2
        self.bounds_m = bounds_m
        self.seed = int(seed)
        self.cell_m = float(cell_m)
        self.template = template or CanopySpec()
        self.inside = inside
        self._cells: dict[tuple[int, int], np.ndarray] = {}

    # -- ground truth --------------------------------------------------------------------------------
    def _cell(self, i: int, j: int) -> np.ndarray:
        """Heads of one cell: (n, 6) x, y (m), length, width (m), angle (rad from East, CCW), maturity."""
        key = (i, j)
        got = self._cells.get(key)
        if got is not None:
            return got
        c = self.cell_m
        cx, cy = (i + 0.5) * c, (j + 0.5) * c
        xmin, ymin, xmax, ymax = self.bounds_m
        out = np.zeros((0, 6))
        if xmin <= cx <= xmax and ymin <= cy <= ymax and (self.inside is None or self.inside(cx, cy)):
            rng = np.random.default_rng([self.seed, i + (1 << 30), j + (1 << 30)])
            t = self.template
            n = int(rng.poisson(max(0.0, self.heads_per_m2(cx, cy)) * c * c))
            row_m = t.row_spacing_mm / 1000.0
            x = rng.uniform(i * c, (i + 1) * c, n)
            first, last = math.floor(j * c / row_m), math.ceil((j + 1) * c / row_m)
            rows = rng.integers(first, last, n) if last > first else np.full(n, first)
            y = rows * row_m + rng.normal(0.0, 0.22 * row_m, n)
            length = rng.uniform(*t.head_length_mm, n) / 1000.0
            width = np.minimum(rng.uniform(*t.head_width_mm, n) / 1000.0, length)
            angle = rng.uniform(0.0, math.pi, n)
            maturity = rng.uniform(*t.maturity, n)
            out = np.column_stack([x, y, length, width, angle, maturity])
        self._cells[key] = out
        return out

    def heads_in(self, xmin: float, ymin: float, xmax: float, ymax: float) -> np.ndarray:
        c = self.cell_m
        parts = [
            self._cell(i, j)
            for i in range(math.floor(xmin / c), math.floor(xmax / c) + 1)
            for j in range(math.floor(ymin / c), math.floor(ymax / c) + 1)
        ]
        h = np.concatenate(parts) if parts else np.zeros((0, 6))
        keep = (h[:, 0] >= xmin) & (h[:, 0] <= xmax) & (h[:, 1] >= ymin) & (h[:, 1] <= ymax)
        return h[keep]

    def true_density(self, x_m: float, y_m: float) -> float:
        return float(self.heads_per_m2(x_m, y_m))

    # -- the camera ------------------------------------------------------------------------------------
    def project(self, view: CameraView, heads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel placements (n, 5: u, v, length_px, width_px, angle_px) of `heads` and a mask of
        those in front of the camera."""
        r = rotation_body_to_ned(view.q_wxyz)
        cam = np.array([view.y_m, view.x_m, -view.height_above_canopy_m])  # NED, canopy at down = 0

        def to_px(east: np.ndarray, north: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            d = np.column_stack([north, east, np.zeros_like(east)]) - cam
            b = d @ r  # body FRD: r.T @ d for each row
            z = b[:, 2]
            f = view.focal_length_px
            u = view.image_width_px / 2.0 + f * b[:, 1] / np.where(z > 1e-6, z, np.nan)
            v = view.image_height_px / 2.0 - f * b[:, 0] / np.where(z > 1e-6, z, np.nan)
            return u, v, z

        x, y, length, width, angle, _ = heads.T
        u, v, z = to_px(x, y)
        u2, v2, _ = to_px(x + 0.5 * length * np.cos(angle), y + 0.5 * length * np.sin(angle))
        scale = view.focal_length_px / np.where(z > 1e-6, z, np.nan)
        px = np.column_stack([u, v, length * scale, width * scale, np.arctan2(v2 - v, u2 - u)])
        return px, np.isfinite(px).all(axis=1)

    def ground_bounds(self, view: CameraView, margin_m: float = 0.2) -> tuple[float, float, float, float]:
        """A ground rectangle that holds the view's footprint (for the head query)."""
        r = rotation_body_to_ned(view.q_wxyz)
        f, w, h = view.focal_length_px, view.image_width_px, view.image_height_px
        pts = []
        for u, v in ((0, 0), (w, 0), (w, h), (0, h)):
            ray_b = np.array([-(v - h / 2.0) / f, (u - w / 2.0) / f, 1.0])
            ray = r @ ray_b
            if ray[2] <= 0.05:
                ray[2] = 0.05  # a corner above the horizon: clamp (never at survey attitudes)
            s = view.height_above_canopy_m / ray[2]
            pts.append((view.x_m + s * ray[1], view.y_m + s * ray[0]))
        xs, ys = zip(*pts)
        return min(xs) - margin_m, min(ys) - margin_m, max(xs) + margin_m, max(ys) + margin_m

    def render(self, view: CameraView, seed: int = 0) -> FieldView:
        """The photo the camera takes at `view` (soil, leaves and lighting drawn from `seed`)."""
        if not (math.isfinite(view.height_above_canopy_m) and view.height_above_canopy_m > 0.05):
            raise ValueError(
                f"camera {view.height_above_canopy_m!r} m above the canopy: cannot render a photo"
            )
        heads = self.heads_in(*self.ground_bounds(view))
        px, ok = self.project(view, heads)
        px, mat = px[ok], heads[ok, 5]
        w, h = view.image_width_px, view.image_height_px
        pad = px[:, 2] / 2.0 if len(px) else np.zeros(0)
        near = (
            ((px[:, 0] > -pad) & (px[:, 0] < w + pad) & (px[:, 1] > -pad) & (px[:, 1] < h + pad))
            if len(px)
            else np.zeros(0, bool)
        )
        in_frame = (
            int(((px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)).sum()) if len(px) else 0
        )
        placements = [
            HeadPlacement(float(a), float(b), float(c), float(d), float(e), float(m))
            for (a, b, c, d, e), m in zip(px[near], mat[near])
        ]
        gsd = view.nadir_gsd_mm_px
        spec = replace(self.template, width_px=w, height_px=h, gsd_mm_px=gsd)
        img = generate_canopy(spec, seed=seed, heads=placements)
        return FieldView(img, in_frame, img.count, gsd, w * h * (gsd / 1000.0) ** 2)
