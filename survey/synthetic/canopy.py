"""Top-down wheat canopy renderer with ground-truth head boxes.

The picture is built in layers, as a nadir camera sees a heading wheat crop:

1. soil (brown, low-frequency mottling) — visible through gaps in the canopy;
2. leaves (thin green ellipses with a lighter midrib), covering ``leaf_cover`` of the ground;
3. heads (ellipses with a spikelet texture, green to golden by maturity), planted along crop rows,
   drawn in random depth order so that heads occlude each other in dense stands;
4. a few leaves drawn over the heads (occlusion);
5. lighting (gain, a sun gradient and cloud shadow, a colour cast), optical and motion blur,
   sensor noise and JPEG compression.

With the sun off nadir (``sun_elevation_deg`` < 90) every head and leaf casts a darkened copy of
itself on what lies below it, offset away from the sun by its height above that layer, and is
lit on its sunward side. `randomized_spec` draws all of these at random (domain randomisation) so
a detector trained on such images still counts a field it has never seen.

Every size is given in millimetres and converted with the ground sampling distance (GSD), so the
same spec can be drawn at 0.5 mm/px (GWHD-like) or at a drone's 1.7 mm/px (docs/thesis.md slip 9).

Labels follow the GWHD 2020 rule (Fig. 2 caption): a head with less than 30 % of its area visible —
hidden by leaves, other heads or the image border — is not labelled. A label box is the bounding
box of the head's visible pixels.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

# Base colours, linear RGB in [0, 1] (chosen by eye from GWHD photographs).
_SOIL_RGB = np.array([0.42, 0.33, 0.24], dtype=np.float32)
_HEAD_GREEN_RGB = np.array([0.55, 0.66, 0.28], dtype=np.float32)
_HEAD_GOLDEN_RGB = np.array([0.86, 0.73, 0.38], dtype=np.float32)
_LEAF_RGB_LO = np.array([0.16, 0.34, 0.09], dtype=np.float32)
_LEAF_RGB_HI = np.array([0.32, 0.52, 0.20], dtype=np.float32)


class CanopySpecError(ValueError):
    """A synthetic-canopy parameter is out of range."""


def _check_range(name: str, lo_hi: tuple[float, float], lo: float, hi: float) -> None:
    a, b = lo_hi
    if not (lo <= a <= b <= hi):
        raise CanopySpecError(f"{name}={lo_hi!r}: need {lo} <= low <= high <= {hi}")


@dataclass(frozen=True)
class CanopySpec:
    """What to draw. Sizes in mm on the ground, converted to pixels by ``gsd_mm_px``.

    ``head_length_mm`` is the *apparent* length seen from above (a leaning head is foreshortened;
    real ears are 70–120 mm long), ``head_width_mm`` the ear's width (about 15 mm).
    """

    width_px: int = 1024
    height_px: int = 1024
    gsd_mm_px: float = 0.5
    heads_per_m2: float = 400.0
    head_length_mm: tuple[float, float] = (40.0, 85.0)
    head_width_mm: tuple[float, float] = (11.0, 16.0)
    row_spacing_mm: float = 180.0
    maturity: tuple[float, float] = (0.5, 1.0)
    leaf_cover: float = 0.55
    occluding_leaf_fraction: float = 0.12
    blur_sigma_px: tuple[float, float] = (0.0, 1.0)
    brightness: tuple[float, float] = (0.8, 1.15)
    noise_sigma: float = 0.015
    min_visible_fraction: float = 0.3
    # Domain-randomisation knobs; the defaults draw the original, neutral canopy.
    soil_rgb: tuple[float, float, float] = (0.42, 0.33, 0.24)
    colour_cast: tuple[float, float, float] = (1.0, 1.0, 1.0)  # white-balance gain per channel
    sun_elevation_deg: float = 90.0  # 90 = overhead: no cast shadows
    sun_azimuth_deg: float = 0.0  # direction the light comes from, image x axis = 0°
    shadow_strength: float = 0.45  # fraction of light removed in a shadow
    head_height_mm: float = 60.0  # heads above the leaf layer (shadow offset)
    motion_blur_px: float = 0.0  # length of a linear motion-blur streak
    motion_blur_angle_deg: float = 0.0
    jpeg_quality: int | None = None  # None = no compression artefacts

    def __post_init__(self) -> None:
        if not (16 <= self.width_px <= 20000 and 16 <= self.height_px <= 20000):
            raise CanopySpecError(f"image size {self.width_px}x{self.height_px} px out of 16..20000")
        if not (0.05 <= self.gsd_mm_px <= 20.0):
            raise CanopySpecError(f"gsd_mm_px={self.gsd_mm_px}: need 0.05..20 mm/px")
        if not (0.0 <= self.heads_per_m2 <= 5000.0):
            raise CanopySpecError(f"heads_per_m2={self.heads_per_m2}: need 0..5000")
        _check_range("head_length_mm", self.head_length_mm, 5.0, 200.0)
        _check_range("head_width_mm", self.head_width_mm, 2.0, 50.0)
        _check_range("maturity", self.maturity, 0.0, 1.0)
        _check_range("blur_sigma_px", self.blur_sigma_px, 0.0, 10.0)
        _check_range("brightness", self.brightness, 0.2, 3.0)
        if not (0.0 <= self.leaf_cover < 1.0):
            raise CanopySpecError(f"leaf_cover={self.leaf_cover}: need 0 <= cover < 1")
        if not (0.0 <= self.occluding_leaf_fraction <= 1.0):
            raise CanopySpecError("occluding_leaf_fraction must be in 0..1")
        if not (0.0 <= self.min_visible_fraction <= 1.0):
            raise CanopySpecError("min_visible_fraction must be in 0..1")
        if self.row_spacing_mm <= 0 or self.noise_sigma < 0:
            raise CanopySpecError("row_spacing_mm must be > 0 and noise_sigma >= 0")
        if not all(0.0 <= c <= 1.0 for c in self.soil_rgb) or not all(
            0.3 <= c <= 3.0 for c in self.colour_cast
        ):
            raise CanopySpecError("soil_rgb needs 0..1 per channel and colour_cast 0.3..3")
        if not (5.0 <= self.sun_elevation_deg <= 90.0) or not (0.0 <= self.shadow_strength < 1.0):
            raise CanopySpecError("sun_elevation_deg must be in 5..90 and shadow_strength in 0..1")
        if not (0.0 <= self.motion_blur_px <= 50.0) or self.head_height_mm < 0:
            raise CanopySpecError("motion_blur_px must be in 0..50 and head_height_mm >= 0")
        if self.jpeg_quality is not None and not (5 <= self.jpeg_quality <= 100):
            raise CanopySpecError(f"jpeg_quality={self.jpeg_quality}: need 5..100 or None")

    @property
    def area_m2(self) -> float:
        """Ground area the image covers (m²)."""
        return self.width_px * self.height_px * (self.gsd_mm_px / 1000.0) ** 2

    @property
    def max_head_extent_px(self) -> float:
        """Largest head dimension in pixels: tiles must overlap by at least this."""
        return self.head_length_mm[1] / self.gsd_mm_px


@dataclass(frozen=True)
class HeadPlacement:
    """One head: centre (px), full apparent length and width (px), angle (rad), maturity 0..1."""

    x_px: float
    y_px: float
    length_px: float
    width_px: float
    angle_rad: float = 0.0
    maturity: float = 0.8


@dataclass(frozen=True)
class SyntheticImage:
    """A rendered canopy: ``image_rgb`` (H, W, 3) uint8 RGB and ``boxes_xyxy`` (N, 4) float px."""

    image_rgb: np.ndarray
    boxes_xyxy: np.ndarray
    gsd_mm_px: float
    heads: tuple[HeadPlacement, ...] = field(repr=False, default=())

    @property
    def count(self) -> int:
        """Number of labelled (≥ 30 % visible) heads."""
        return int(self.boxes_xyxy.shape[0])

    @property
    def area_m2(self) -> float:
        h, w = self.image_rgb.shape[:2]
        return w * h * (self.gsd_mm_px / 1000.0) ** 2


def _ellipse_patch(
    shape_hw: tuple[int, int], cx: float, cy: float, a: float, b: float, angle: float
) -> tuple[slice, slice, np.ndarray, np.ndarray, np.ndarray] | None:
    """Pixels of a rotated ellipse (semi-axes a along ``angle``, b across).

    Returns (rows, cols, mask, u/a, v/b) for the clipped bounding patch, or None if off-image.
    """
    h, w = shape_hw
    ca, sa = math.cos(angle), math.sin(angle)
    ex = math.sqrt((a * ca) ** 2 + (b * sa) ** 2)
    ey = math.sqrt((a * sa) ** 2 + (b * ca) ** 2)
    x0, x1 = max(0, int(math.floor(cx - ex))), min(w, int(math.ceil(cx + ex)) + 1)
    y0, y1 = max(0, int(math.floor(cy - ey))), min(h, int(math.ceil(cy + ey)) + 1)
    if x0 >= x1 or y0 >= y1:
        return None
    ys, xs = np.mgrid[y0:y1, x0:x1].astype(np.float32)
    dx, dy = xs + 0.5 - cx, ys + 0.5 - cy
    un = (dx * ca + dy * sa) / a
    vn = (-dx * sa + dy * ca) / b
    mask = un * un + vn * vn <= 1.0
    if not mask.any():
        return None
    return slice(y0, y1), slice(x0, x1), mask, un, vn


def _smooth_noise(rng: np.random.Generator, h: int, w: int, scale_px: float) -> np.ndarray:
    """Zero-mean, unit-ish low-frequency noise field (H, W), made cheaply at a coarse grid."""
    step = max(1, int(scale_px))
    gh, gw = h // step + 2, w // step + 2
    coarse = ndimage.gaussian_filter(rng.standard_normal((gh, gw)).astype(np.float32), 1.0)
    coarse /= coarse.std() + 1e-6
    fine = ndimage.zoom(coarse, step, order=1)
    return fine[:h, :w]


def _draw_leaf(
    img: np.ndarray,
    owner: np.ndarray,
    rng: np.random.Generator,
    cx: float,
    cy: float,
    a: float,
    b: float,
    angle: float,
) -> None:
    patch = _ellipse_patch(img.shape[:2], cx, cy, a, b, angle)
    if patch is None:
        return
    rows, cols, mask, un, vn = patch
    colour = _LEAF_RGB_LO + rng.random() * (_LEAF_RGB_HI - _LEAF_RGB_LO)
    # Lighter midrib, darker margins: a leaf is not a flat disc.
    shade = 0.85 + 0.25 * np.exp(-(vn * vn) / 0.05) - 0.1 * vn * vn
    region = img[rows, cols]
    region[mask] = colour[None, :] * shade[mask][:, None]
    owner[rows, cols][mask] = 0


@dataclass(frozen=True)
class _Sun:
    """Light direction in the image plane and the shadow a head casts (px), from a `CanopySpec`."""

    dir_x: float
    dir_y: float
    side_light: float  # brightening of the sunward flank (0 with the sun overhead)
    shadow_dx_px: float
    shadow_dy_px: float
    shadow_keep: float  # light left in a shadow

    @classmethod
    def of(cls, spec: CanopySpec) -> _Sun:
        az, el = math.radians(spec.sun_azimuth_deg), math.radians(spec.sun_elevation_deg)
        # A point h above the layer below it casts its shadow h / tan(elevation) away from the sun.
        reach_px = spec.head_height_mm / math.tan(el) / spec.gsd_mm_px if el < math.radians(89.9) else 0.0
        return cls(
            math.cos(az),
            math.sin(az),
            0.35 * math.cos(el),
            -reach_px * math.cos(az),
            -reach_px * math.sin(az),
            1.0 - spec.shadow_strength,
        )

    @property
    def casts_shadow(self) -> bool:
        return abs(self.shadow_dx_px) + abs(self.shadow_dy_px) >= 0.5


def _cast_shadow(img: np.ndarray, sun: _Sun, cx: float, cy: float, a: float, b: float, angle: float) -> None:
    """Darken the ground/leaves under an object's shadow (the object itself is drawn after)."""
    patch = _ellipse_patch(img.shape[:2], cx + sun.shadow_dx_px, cy + sun.shadow_dy_px, a, b, angle)
    if patch is not None:
        rows, cols, mask, _, _ = patch
        img[rows, cols][mask] *= sun.shadow_keep


def _draw_head(
    img: np.ndarray,
    owner: np.ndarray,
    head: HeadPlacement,
    head_id: int,
    rng: np.random.Generator,
    sun: _Sun | None = None,
) -> None:
    a, b = head.length_px / 2.0, head.width_px / 2.0
    if sun is not None and sun.casts_shadow:
        _cast_shadow(img, sun, head.x_px, head.y_px, a, b, head.angle_rad)
    patch = _ellipse_patch(img.shape[:2], head.x_px, head.y_px, a, b, head.angle_rad)
    if patch is None:
        return
    rows, cols, mask, un, vn = patch
    colour = _HEAD_GREEN_RGB + head.maturity * (_HEAD_GOLDEN_RGB - _HEAD_GREEN_RGB)
    colour = np.clip(colour * (0.9 + 0.2 * rng.random(3).astype(np.float32)), 0.0, 1.0)
    # Spikelets: alternate bumps along the ear (about 18 per ear), offset left/right of the rachis.
    n_spikelets = 18.0
    phase = rng.random() * 2 * math.pi
    spikelets = 1.0 + 0.13 * np.sin(n_spikelets * math.pi * un + phase + math.pi * (vn > 0))
    shade = (1.0 - 0.35 * (vn * vn)) * (1.0 - 0.2 * un * un) * spikelets
    if sun is not None and sun.side_light > 0:
        # Surface normal's horizontal part ~ (un, vn) in the head frame; brighter facing the sun.
        ca, sa = math.cos(head.angle_rad), math.sin(head.angle_rad)
        gx, gy = un * ca - vn * sa, un * sa + vn * ca
        shade = shade * (1.0 + sun.side_light * (gx * sun.dir_x + gy * sun.dir_y))
    region = img[rows, cols]
    region[mask] = colour[None, :] * shade[mask][:, None]
    owner[rows, cols][mask] = head_id


def _random_heads(spec: CanopySpec, rng: np.random.Generator) -> list[HeadPlacement]:
    """Heads along crop rows: Poisson count, rows every ``row_spacing_mm``, jitter across rows."""
    w, h, gsd = spec.width_px, spec.height_px, spec.gsd_mm_px
    n = int(rng.poisson(spec.heads_per_m2 * spec.area_m2))
    if n == 0:
        return []
    row_px = spec.row_spacing_mm / gsd
    # Rows run along x with a small tilt; heads scatter about their row. Positions wrap inside the
    # frame so the Poisson count is the count for this frame's area.
    tilt = math.tan(rng.uniform(-0.15, 0.15))
    n_rows = max(1, int(math.ceil(h / row_px)))
    row_phase = rng.random() * row_px
    xs = rng.uniform(0.0, w, n)
    ys = (rng.integers(0, n_rows, n) * row_px + row_phase + rng.normal(0.0, 0.22 * row_px, n) + tilt * xs) % (
        n_rows * row_px
    )
    ys = ys * (h / (n_rows * row_px))
    lengths = rng.uniform(*spec.head_length_mm, n) / gsd
    widths = rng.uniform(*spec.head_width_mm, n) / gsd
    widths = np.minimum(widths, lengths)
    angles = rng.uniform(0, math.pi, n)
    maturity = rng.uniform(*spec.maturity, n)
    return [
        HeadPlacement(float(x), float(y), float(L), float(W), float(t), float(m))
        for x, y, L, W, t, m in zip(xs, ys, lengths, widths, angles, maturity)
    ]


def _leaves(spec: CanopySpec, rng: np.random.Generator, cover: float) -> np.ndarray:
    """Leaf parameters (n, 5): cx, cy, a, b, angle. Count from the Boolean model 1 - e^(-λA)."""
    w, h, gsd = spec.width_px, spec.height_px, spec.gsd_mm_px
    a = rng.uniform(50.0, 110.0) / gsd  # half-length, px
    b = rng.uniform(3.5, 6.0) / gsd  # half-width, px
    if cover <= 0:
        return np.zeros((0, 5))
    n = int(-math.log(1.0 - cover) * (w + 2 * a) * (h + 2 * a) / (math.pi * a * b))
    out = np.empty((n, 5))
    out[:, 0] = rng.uniform(-a, w + a, n)
    out[:, 1] = rng.uniform(-a, h + a, n)
    out[:, 2] = a * rng.uniform(0.6, 1.4, n)
    out[:, 3] = b * rng.uniform(0.7, 1.3, n)
    out[:, 4] = rng.uniform(0, math.pi, n)
    return out


def _lower_sun(sun: _Sun, height_fraction: float) -> _Sun:
    """The same sun for an object ``height_fraction`` as high (leaves over heads sit lower)."""
    return _Sun(
        sun.dir_x,
        sun.dir_y,
        sun.side_light,
        sun.shadow_dx_px * height_fraction,
        sun.shadow_dy_px * height_fraction,
        sun.shadow_keep,
    )


def _motion_blur(img: np.ndarray, length_px: float, angle_deg: float) -> np.ndarray:
    """Linear motion blur: the mean of the image over a streak of ``length_px`` (bilinear kernel)."""
    n = int(math.ceil(length_px)) | 1
    k = np.zeros((n, n), dtype=np.float32)
    c = (n - 1) / 2.0
    t = math.radians(angle_deg)
    for s in np.linspace(-length_px / 2.0, length_px / 2.0, 4 * n):
        x, y = c + s * math.cos(t), c + s * math.sin(t)
        x0, y0 = int(math.floor(x)), int(math.floor(y))
        fx, fy = x - x0, y - y0
        for dy, wy in ((0, 1 - fy), (1, fy)):
            for dx, wx in ((0, 1 - fx), (1, fx)):
                if 0 <= y0 + dy < n and 0 <= x0 + dx < n:
                    k[y0 + dy, x0 + dx] += wx * wy
    k /= k.sum()
    return np.stack([ndimage.convolve(img[..., ch], k, mode="reflect") for ch in range(3)], axis=-1)


def _jpeg_roundtrip(image_rgb: np.ndarray, quality: int) -> np.ndarray:
    """Encode and decode as JPEG at ``quality`` (the camera's compression artefacts)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image_rgb).save(buf, format="JPEG", quality=int(quality))
    buf.seek(0)
    return np.asarray(Image.open(buf).convert("RGB"), dtype=np.uint8)


def generate_canopy(
    spec: CanopySpec,
    seed: int | np.random.Generator = 0,
    heads: Sequence[HeadPlacement] | None = None,
) -> SyntheticImage:
    """Render one canopy image and its labels.

    Parameters
    ----------
    spec : what to draw (size, GSD, density, variability).
    seed : an int seed or a numpy Generator (same seed, same image).
    heads : explicit head placements (px) instead of random rows — e.g. heads on tile seams.
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    h, w = spec.height_px, spec.width_px
    scale = 50.0 / spec.gsd_mm_px  # 5 cm mottling

    img = np.empty((h, w, 3), dtype=np.float32)
    img[:] = np.asarray(spec.soil_rgb, dtype=np.float32) * rng.uniform(0.85, 1.15)
    img *= (1.0 + 0.12 * _smooth_noise(rng, h, w, scale))[..., None]
    owner = np.zeros((h, w), dtype=np.int32)

    for cx, cy, a, b, t in _leaves(spec, rng, spec.leaf_cover):
        _draw_leaf(img, owner, rng, cx, cy, a, b, t)

    placed = list(heads) if heads is not None else _random_heads(spec, rng)
    rng.shuffle(placed)  # random depth order: later heads hide earlier ones
    full_area = np.empty(len(placed) + 1)
    full_area[0] = 1.0
    sun = _Sun.of(spec) if spec.sun_elevation_deg < 90.0 else None
    for i, head in enumerate(placed, start=1):
        full_area[i] = math.pi * head.length_px * head.width_px / 4.0
        _draw_head(img, owner, head, i, rng, sun)

    over = spec.leaf_cover * spec.occluding_leaf_fraction
    for cx, cy, a, b, t in _leaves(spec, rng, over):
        if sun is not None and sun.casts_shadow:
            _cast_shadow(img, _lower_sun(sun, 0.3), cx, cy, a, b, t)
        _draw_leaf(img, owner, rng, cx, cy, a, b, t)

    # Lighting: overall gain, a sun gradient across the frame, soft cloud shadow.
    gain = rng.uniform(*spec.brightness)
    gx = rng.uniform(-0.12, 0.12)
    ramp = 1.0 + gx * (np.arange(w, dtype=np.float32) / max(w - 1, 1) - 0.5)
    light = gain * ramp[None, :] * (1.0 + 0.06 * _smooth_noise(rng, h, w, 4 * scale))
    img *= light[..., None]
    if spec.colour_cast != (1.0, 1.0, 1.0):
        img *= np.asarray(spec.colour_cast, dtype=np.float32)
    sigma = rng.uniform(*spec.blur_sigma_px)
    if sigma > 0.05:
        img = ndimage.gaussian_filter(img, sigma=(sigma, sigma, 0), truncate=3.0)
    if spec.motion_blur_px >= 1.0:
        img = _motion_blur(img, spec.motion_blur_px, spec.motion_blur_angle_deg)
    if spec.noise_sigma > 0:
        img += rng.normal(0.0, spec.noise_sigma, img.shape).astype(np.float32)
    image_rgb = (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    if spec.jpeg_quality is not None:
        image_rgb = _jpeg_roundtrip(image_rgb, spec.jpeg_quality)

    # Labels: visible pixels per head; keep heads with >= min_visible_fraction of their area.
    visible = np.bincount(owner.ravel(), minlength=len(placed) + 1).astype(float)
    slices = ndimage.find_objects(owner, max_label=len(placed))
    boxes = []
    for i, sl in enumerate(slices, start=1):
        if sl is None or visible[i] < spec.min_visible_fraction * full_area[i]:
            continue
        ys, xs = sl
        boxes.append((xs.start, ys.start, xs.stop, ys.stop))
    boxes_xyxy = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    return SyntheticImage(image_rgb, boxes_xyxy, spec.gsd_mm_px, tuple(placed))


@dataclass(frozen=True)
class Randomisation:
    """Ranges `randomized_spec` draws from (uniform unless said). Each is (low, high).

    Wide on purpose (domain randomisation): a field the detector never saw should still look like
    one draw from these. The GSD range is what the planner gives for the HERO9 presets (≈1.2–2.2
    mm/px), the density range the one agronomists meet (150–700 heads/m²).
    """

    gsd_mm_px: tuple[float, float] = (1.2, 2.2)
    heads_per_m2: tuple[float, float] = (150.0, 700.0)
    leaf_cover: tuple[float, float] = (0.3, 0.8)
    occluding_leaf_fraction: tuple[float, float] = (0.04, 0.25)
    maturity_centre: tuple[float, float] = (0.05, 1.0)
    gain: tuple[float, float] = (0.6, 1.35)
    colour_cast: tuple[float, float] = (0.88, 1.12)
    sun_elevation_deg: tuple[float, float] = (25.0, 90.0)
    shadow_strength: tuple[float, float] = (0.15, 0.6)
    head_height_mm: tuple[float, float] = (30.0, 120.0)
    head_length_lo_mm: tuple[float, float] = (30.0, 50.0)  # apparent length: lean foreshortens
    head_length_span_mm: tuple[float, float] = (25.0, 50.0)
    head_width_lo_mm: tuple[float, float] = (9.5, 13.0)
    row_spacing_mm: tuple[float, float] = (150.0, 250.0)
    blur_sigma_hi_px: tuple[float, float] = (0.2, 1.2)
    motion_blur_probability: float = 0.35
    motion_blur_px: tuple[float, float] = (1.0, 4.0)
    jpeg_probability: float = 0.7
    jpeg_quality: tuple[int, int] = (55, 95)
    noise_sigma: tuple[float, float] = (0.004, 0.03)


# Soil colours mixed at random: dark loam, pale dry soil, red (Ethiopian nitisol-like) earth.
_SOIL_ENDMEMBERS = np.array([[0.30, 0.22, 0.15], [0.62, 0.53, 0.41], [0.52, 0.31, 0.20]], dtype=np.float64)


def randomized_spec(
    rng: np.random.Generator,
    width_px: int,
    height_px: int,
    gsd_mm_px: float | None = None,
    heads_per_m2: float | None = None,
    ranges: Randomisation = Randomisation(),
) -> CanopySpec:
    """A `CanopySpec` with every appearance setting drawn from ``ranges`` (domain randomisation).

    ``gsd_mm_px`` / ``heads_per_m2`` fix those two instead of drawing them.
    """
    r = ranges

    def u(lo_hi: tuple[float, float]) -> float:
        return float(rng.uniform(*lo_hi))

    mix = rng.dirichlet((1.0, 1.0, 1.0))
    soil = tuple(float(c) for c in np.clip(mix @ _SOIL_ENDMEMBERS, 0.0, 1.0))
    gain = u(r.gain)
    m = u(r.maturity_centre)
    length_lo = u(r.head_length_lo_mm)
    width_lo = u(r.head_width_lo_mm)
    motion = u(r.motion_blur_px) if rng.random() < r.motion_blur_probability else 0.0
    quality = (
        int(rng.integers(r.jpeg_quality[0], r.jpeg_quality[1] + 1))
        if rng.random() < r.jpeg_probability
        else None
    )
    return CanopySpec(
        width_px=width_px,
        height_px=height_px,
        gsd_mm_px=float(gsd_mm_px) if gsd_mm_px is not None else u(r.gsd_mm_px),
        heads_per_m2=float(heads_per_m2) if heads_per_m2 is not None else u(r.heads_per_m2),
        head_length_mm=(length_lo, length_lo + u(r.head_length_span_mm)),
        head_width_mm=(width_lo, width_lo + float(rng.uniform(2.0, 5.0))),
        row_spacing_mm=u(r.row_spacing_mm),
        maturity=(max(0.0, m - 0.2), min(1.0, m + 0.2)),
        leaf_cover=u(r.leaf_cover),
        occluding_leaf_fraction=u(r.occluding_leaf_fraction),
        blur_sigma_px=(0.0, u(r.blur_sigma_hi_px)),
        brightness=(gain * 0.94, gain * 1.06),
        noise_sigma=u(r.noise_sigma),
        soil_rgb=soil,  # type: ignore[arg-type]
        colour_cast=tuple(u(r.colour_cast) for _ in range(3)),  # type: ignore[arg-type]
        sun_elevation_deg=u(r.sun_elevation_deg),
        sun_azimuth_deg=u((0.0, 360.0)),
        shadow_strength=u(r.shadow_strength),
        head_height_mm=u(r.head_height_mm),
        motion_blur_px=motion,
        motion_blur_angle_deg=u((0.0, 180.0)),
        jpeg_quality=quality,
    )
