"""Wheat yield from head counts (thesis Section 6.3.2), with agronomic input checks and intervals.

    yield = heads × kernels per head × kernel weight / area                    (Section 6.3.2)

in g/m² when the kernel weight is in grams and the area in m²; 1 kg/m² = 10 t/ha.

Thesis case study: 60 heads counted by hand in 0.16 m², 28 kernels per head, 150 kernels weigh
5.1 g (0.034 g each) → 0.357 kg/m² (3.57 t/ha); the detector found 52 heads → 0.3094 kg/m².

Input ranges (reference notes A4, a synthesis of extension and field-trial figures): a value
outside the *typical* range gives a warning, outside the *hard* range an error. The thesis's own
code asks for the kernel weight in kg (0.000034) and agronomists quote thousand-kernel weight
(TKW, 34 g): both are 1000× slips of grams per kernel and are recognised and explained.

With several sample photos (quadrats), the field's head density is their mean, with the standard
error s/√n and a Student-t 95 % interval; kernels per head and kernel weight are taken as known,
so the yield interval is the density interval scaled (it does not include their uncertainty).

The `survey yield` subcommand is at the end: flags or a TOML file, no interactive input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass

from flightcore.tomlfile import read_toml
from survey.subcommand import add_subcommand, run_standalone

KG_M2_TO_T_HA = 10.0  # 1 kg/m² × 10,000 m²/ha / 1,000 kg/t


class YieldInputError(ValueError):
    """An input to the yield model is impossible (outside its hard range) or malformed."""


@dataclass(frozen=True)
class InputRange:
    """Typical (warn outside) and hard (reject outside) bounds for one input."""

    name: str
    unit: str
    typical_lo: float
    typical_hi: float
    hard_lo: float
    hard_hi: float

    def check(self, value: float) -> str | None:
        """None if typical, a warning text if unusual; raises `YieldInputError` if impossible."""
        if not math.isfinite(value):
            raise YieldInputError(f"{self.name} = {value!r} is not a finite number")
        if not (self.hard_lo <= value <= self.hard_hi):
            raise YieldInputError(
                f"{self.name} = {value:g} {self.unit} is outside the possible range "
                f"{self.hard_lo:g}–{self.hard_hi:g} {self.unit}"
            )
        if not (self.typical_lo <= value <= self.typical_hi):
            return (
                f"{self.name} = {value:g} {self.unit} is unusual (typical "
                f"{self.typical_lo:g}–{self.typical_hi:g} {self.unit})"
            )
        return None


HEADS_PER_M2 = InputRange("head density", "heads/m²", 200, 800, 20, 1500)
KERNELS_PER_HEAD = InputRange("kernels per head", "kernels", 15, 65, 5, 100)
KERNEL_WEIGHT_G = InputRange("kernel weight", "g", 0.025, 0.055, 0.010, 0.070)
# Yield outside this (t/ha) is worth a warning in the Ethiopian context (reference notes A4).
TYPICAL_YIELD_T_HA = (0.5, 7.0)


def kernel_weight_from_sample(n_kernels: int, sample_weight_g: float) -> float:
    """Grams per kernel from weighing a sample (thesis: 150 kernels = 5.1 g → 0.034 g)."""
    if n_kernels <= 0 or not (sample_weight_g > 0):
        raise YieldInputError(
            f"kernel sample needs n > 0 and weight > 0 (got {n_kernels}, {sample_weight_g})"
        )
    return sample_weight_g / n_kernels


def _explain_kernel_weight(kernel_weight_g: float) -> None:
    """Recognise the 1000× unit slips before the range check rejects them with a bare number."""
    w = kernel_weight_g
    if KERNEL_WEIGHT_G.hard_lo * 1000 <= w <= KERNEL_WEIGHT_G.hard_hi * 1000:
        raise YieldInputError(
            f"kernel weight = {w:g} g per kernel is impossible; it looks like a thousand-kernel "
            f"weight (TKW {w:g} g per 1000 kernels = {w / 1000:g} g per kernel). "
            f"Pass --kernel-weight-g {w / 1000:g} or --tkw-g {w:g}"
        )
    if KERNEL_WEIGHT_G.hard_lo / 1000 <= w <= KERNEL_WEIGHT_G.hard_hi / 1000:
        raise YieldInputError(
            f"kernel weight = {w:g} g per kernel is impossible; it looks like kilograms "
            f"({w:g} kg = {w * 1000:g} g, as the thesis's script asks for). "
            f"Pass --kernel-weight-g {w * 1000:g} or --kernel-weight-kg {w:g}"
        )


def _explain_density(heads_per_m2: float) -> None:
    if heads_per_m2 > HEADS_PER_M2.hard_hi and heads_per_m2 >= 2000:
        raise YieldInputError(
            f"head density = {heads_per_m2:g} heads/m² is impossible; if this is the number of "
            "heads in a photo or quadrat, give it with its area (--heads N --area-m2 A)"
        )


@dataclass(frozen=True)
class YieldEstimate:
    """One yield estimate. ``warnings`` lists inputs or results outside their typical range."""

    heads_per_m2: float
    kernels_per_head: float
    kernel_weight_g: float
    yield_kg_m2: float
    yield_t_ha: float
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        d = asdict(self)
        d["warnings"] = list(self.warnings)
        return d


def estimate_yield(heads_per_m2: float, kernels_per_head: float, kernel_weight_g: float) -> YieldEstimate:
    """Section 6.3.2 with validation. Raises `YieldInputError` for impossible inputs."""
    _explain_kernel_weight(kernel_weight_g)
    _explain_density(heads_per_m2)
    warnings = [
        w
        for w in (
            HEADS_PER_M2.check(heads_per_m2),
            KERNELS_PER_HEAD.check(kernels_per_head),
            KERNEL_WEIGHT_G.check(kernel_weight_g),
        )
        if w
    ]
    yield_g_m2 = heads_per_m2 * kernels_per_head * kernel_weight_g  # Section 6.3.2
    kg_m2 = yield_g_m2 / 1000.0
    t_ha = kg_m2 * KG_M2_TO_T_HA
    lo, hi = TYPICAL_YIELD_T_HA
    if not (lo <= t_ha <= hi):
        warnings.append(f"yield = {t_ha:.2f} t/ha is outside the usual {lo:g}–{hi:g} t/ha")
    return YieldEstimate(heads_per_m2, kernels_per_head, kernel_weight_g, kg_m2, t_ha, tuple(warnings))


def head_density(heads: float, area_m2: float) -> float:
    """Heads per m² from a count in a known ground area."""
    if not (area_m2 > 0) or not math.isfinite(area_m2):
        raise YieldInputError(f"area = {area_m2!r} m² must be a positive number")
    if heads < 0 or not math.isfinite(heads):
        raise YieldInputError(f"head count = {heads!r} must be >= 0")
    return heads / area_m2


def t_quantile_975(dof: float) -> float:
    """Two-sided 95 % Student-t quantile (scipy), for the interval on the mean density."""
    from scipy import stats

    return float(stats.t.ppf(0.975, dof))


@dataclass(frozen=True)
class FieldEstimate:
    """Yield of a field from n sample densities: mean, standard error, 95 % interval."""

    n_samples: int
    heads_per_m2: float
    heads_per_m2_se: float | None
    heads_per_m2_ci95: tuple[float, float] | None
    estimate: YieldEstimate
    yield_t_ha_ci95: tuple[float, float] | None
    yield_kg_m2_ci95: tuple[float, float] | None

    def to_dict(self) -> dict:
        d = self.estimate.to_dict()
        d.update(
            n_samples=self.n_samples,
            heads_per_m2_se=self.heads_per_m2_se,
            heads_per_m2_ci95=list(self.heads_per_m2_ci95) if self.heads_per_m2_ci95 else None,
            yield_t_ha_ci95=list(self.yield_t_ha_ci95) if self.yield_t_ha_ci95 else None,
            yield_kg_m2_ci95=list(self.yield_kg_m2_ci95) if self.yield_kg_m2_ci95 else None,
        )
        return d


def field_estimate(
    densities_per_m2: Sequence[float], kernels_per_head: float, kernel_weight_g: float
) -> FieldEstimate:
    """Mean density over samples, its SE (s/√n) and t-interval, carried to yield."""
    xs = [float(x) for x in densities_per_m2]
    if not xs:
        raise YieldInputError("no samples: give at least one head count or density")
    n = len(xs)
    mean = sum(xs) / n
    est = estimate_yield(mean, kernels_per_head, kernel_weight_g)
    if n < 2:
        w = est.warnings + ("one sample only: no standard error or interval (photograph more quadrats)",)
        est = YieldEstimate(**{**asdict(est), "warnings": w})
        return FieldEstimate(1, mean, None, None, est, None, None)
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1))
    se = sd / math.sqrt(n)
    half = t_quantile_975(n - 1) * se
    ci = (max(0.0, mean - half), mean + half)
    per_head_kg = kernels_per_head * kernel_weight_g / 1000.0  # kg per head
    kg = (ci[0] * per_head_kg, ci[1] * per_head_kg)
    return FieldEstimate(n, mean, se, ci, est, (kg[0] * KG_M2_TO_T_HA, kg[1] * KG_M2_TO_T_HA), kg)


@dataclass(frozen=True)
class Agronomy:
    """Kernels per head and grams per kernel, each as value ± standard deviation (sd 0 = known).

    An sd that is a standard error measured from a small sample carries its degrees of freedom
    (``*_dof``; ∞ = the sd is known), so the interval's Student-t widens for it; `from_samples`
    builds one from the field's own ground samples.
    """

    kernels_per_head: float
    kernel_weight_g: float
    kernels_per_head_sd: float = 0.0
    kernel_weight_g_sd: float = 0.0
    kernels_per_head_dof: float = math.inf
    kernel_weight_g_dof: float = math.inf

    def __post_init__(self) -> None:
        for name in ("kernels_per_head_sd", "kernel_weight_g_sd"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise YieldInputError(f"{name} = {v!r} must be a number >= 0")
        for name in ("kernels_per_head_dof", "kernel_weight_g_dof"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 1):
                raise YieldInputError(f"{name} = {v!r} must be >= 1 (or inf: the sd is known)")
        if (
            self.kernels_per_head_sd > 0.5 * self.kernels_per_head
            or self.kernel_weight_g_sd > 0.5 * self.kernel_weight_g
        ):
            raise YieldInputError(
                "an sd above half its value: the delta-method interval would not hold; "
                "check the units of the sd (same as the value)"
            )

    @classmethod
    def from_samples(
        cls, kernels_per_sampled_head: Sequence[float], lot_weights_g: Sequence[float], kernels_per_lot: int
    ) -> Agronomy:
        """The field's agronomy from its ground samples, as the thesis takes it (Section 6.3.2).

        ``kernels_per_sampled_head``: kernels counted on each of n threshed heads; the field's
        kernels per head is their mean, its sd the standard error s/√n (n − 1 dof).
        ``lot_weights_g``: the weights of m lots of ``kernels_per_lot`` kernels each (the
        thousand-kernel-weight practice of weighing replicate lots of 100); the kernel weight is
        the mean lot weight over ``kernels_per_lot``, its sd the lots' standard error (m − 1 dof).
        """
        ks = [float(k) for k in kernels_per_sampled_head]
        ws = [float(w) for w in lot_weights_g]
        if len(ks) < 2 or len(ws) < 2:
            raise YieldInputError(
                f"{len(ks)} sampled head(s), {len(ws)} weighed lot(s): each needs at least "
                "2 for a standard error"
            )
        if not (isinstance(kernels_per_lot, int) and kernels_per_lot >= 1):
            raise YieldInputError(f"kernels_per_lot = {kernels_per_lot!r} must be a whole number >= 1")
        if any(not (math.isfinite(k) and k >= 0) for k in ks) or any(
            not (math.isfinite(w) and w > 0) for w in ws
        ):
            raise YieldInputError("kernel counts must be >= 0 and lot weights > 0")

        def mean_se(xs: list[float]) -> tuple[float, float]:
            m = sum(xs) / len(xs)
            return m, math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1) / len(xs))

        k, k_se = mean_se(ks)
        w, w_se = mean_se([x / kernels_per_lot for x in ws])
        if not k > 0:
            raise YieldInputError("no kernels on any sampled head")
        return cls(k, w, k_se, w_se, float(len(ks) - 1), float(len(ws) - 1))


@dataclass(frozen=True)
class YieldInterval:
    """A field's yield with a 95 % interval from every source of error (delta method, below).

    ``cv_*`` are the relative standard errors of the factors of
    ``yield = ratio × mean detected density × kernels per head × kernel weight``; ``dof`` is the
    Welch–Satterthwaite degrees of freedom of their sum.
    """

    n_photos: int
    detected_heads_per_m2: float
    heads_per_m2: float
    yield_t_ha: float
    yield_t_ha_se: float
    yield_t_ha_ci95: tuple[float, float]
    dof: float
    cv_sampling: float
    cv_calibration: float
    cv_kernels_per_head: float
    cv_kernel_weight: float
    calibration_ratio: float | None
    raw_yield_t_ha: float
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        d = asdict(self)
        d["yield_t_ha_ci95"] = list(self.yield_t_ha_ci95)
        d["warnings"] = list(self.warnings)
        return d


def calibrated_field_yield(
    detected_densities_per_m2: Sequence[float], agronomy: Agronomy, calibration=None
) -> YieldInterval:
    """Field yield from detected densities, a `survey.calibration.RatioCalibration` (or None) and
    agronomic inputs with their sd.

    Delta method on the product of independent factors: the relative variances add,

        CV²(Y) = CV²(d̄) + CV²(R̂) + CV²(K) + CV²(W),

    with CV(d̄) = s/(√n d̄) from the between-photo spread (n − 1 dof), CV(R̂) from the hand
    counts (m − 1 dof), and CV(K), CV(W) = sd/value (with the agronomy's dof: ∞ when the sd is
    known, n − 1 when it is a standard error of the field's own samples). The 95 % interval is
    Y ± t(ν)·SE with ν the Welch–Satterthwaite dof of that sum, so 2–3 quadrats widen it as they
    should. (R̂ and d̄ share the quadrat photos; their covariance is neglected: R̂ measures the
    detector's error on a photo, d̄ the field's spatial spread.) `tests/yield/test_yield_interval.py`
    checks SE and coverage against a Monte Carlo of the whole sampling process.
    """
    xs = [float(x) for x in detected_densities_per_m2]
    n = len(xs)
    if n < 2:
        raise YieldInputError(f"{n} photo(s): a field interval needs at least 2 counted photos")
    d_mean = sum(xs) / n
    if not d_mean > 0:
        raise YieldInputError("no heads detected in any photo: no yield to estimate")
    s2 = sum((x - d_mean) ** 2 for x in xs) / (n - 1)
    cv_d2 = s2 / n / d_mean**2
    ratio = 1.0 if calibration is None else float(calibration.ratio)
    cv_r2 = 0.0 if calibration is None else float(calibration.ratio_cv) ** 2
    cv_k2 = (agronomy.kernels_per_head_sd / agronomy.kernels_per_head) ** 2
    cv_w2 = (agronomy.kernel_weight_g_sd / agronomy.kernel_weight_g) ** 2
    total = cv_d2 + cv_r2 + cv_k2 + cv_w2
    finite = (
        cv_d2**2 / (n - 1)
        + (cv_r2**2 / calibration.dof if calibration is not None and cv_r2 > 0 else 0.0)
        + cv_k2**2 / agronomy.kernels_per_head_dof
        + cv_w2**2 / agronomy.kernel_weight_g_dof
    )
    dof = total**2 / finite if finite > 0 else math.inf  # Welch–Satterthwaite
    density = ratio * d_mean
    est = estimate_yield(density, agronomy.kernels_per_head, agronomy.kernel_weight_g)
    raw = estimate_yield(d_mean, agronomy.kernels_per_head, agronomy.kernel_weight_g)
    se = est.yield_t_ha * math.sqrt(total)
    t = t_quantile_975(dof) if math.isfinite(dof) else 1.959963984540054
    ci = (max(0.0, est.yield_t_ha - t * se), est.yield_t_ha + t * se)
    warnings = list(est.warnings)
    if calibration is None:
        warnings.append(
            "not calibrated: the detector's own bias is not corrected nor in the interval "
            "(hand-count 2-3 photos and run `survey calibrate`)"
        )
    return YieldInterval(
        n,
        d_mean,
        density,
        est.yield_t_ha,
        se,
        ci,
        dof,
        math.sqrt(cv_d2),
        math.sqrt(cv_r2),
        math.sqrt(cv_k2),
        math.sqrt(cv_w2),
        None if calibration is None else ratio,
        raw.yield_t_ha,
        tuple(warnings),
    )


# ---------------------------------------------------------------- `survey yield` command line


def _resolve_kernel_weight_g(args: argparse.Namespace) -> float:
    given = [
        (k, v)
        for k, v in (
            ("--kernel-weight-g", args.kernel_weight_g),
            ("--kernel-weight-kg", args.kernel_weight_kg),
            ("--tkw-g", args.tkw_g),
            ("--sample-kernels/--sample-weight-g", args.sample_weight_g),
        )
        if v is not None
    ]
    if len(given) != 1:
        raise YieldInputError(
            "give the kernel weight exactly one way: --kernel-weight-g W, "
            "--kernel-weight-kg W, --tkw-g TKW or --sample-kernels N --sample-weight-g G"
            + (f" (got {', '.join(k for k, _ in given)})" if given else "")
        )
    if args.kernel_weight_g is not None:
        return float(args.kernel_weight_g)
    if args.kernel_weight_kg is not None:
        return float(args.kernel_weight_kg) * 1000.0
    if args.tkw_g is not None:
        return float(args.tkw_g) / 1000.0
    if args.sample_kernels is None:
        raise YieldInputError("--sample-weight-g needs --sample-kernels N")
    return kernel_weight_from_sample(int(args.sample_kernels), float(args.sample_weight_g))


_TOML_KEYS = {
    "heads",
    "density",
    "area_m2",
    "kernels_per_head",
    "kernel_weight_g",
    "kernel_weight_kg",
    "tkw_g",
    "sample_kernels",
    "sample_weight_g",
}


def _apply_toml(args: argparse.Namespace) -> None:
    """Fill unset flags from a TOML file (flags given on the command line win)."""
    data = read_toml(args.config, YieldInputError, "yield config file")
    table = data.get("yield", data)
    unknown = set(table) - _TOML_KEYS
    if unknown:
        raise YieldInputError(f"{args.config}: unknown keys {sorted(unknown)} (known: {sorted(_TOML_KEYS)})")
    for key, value in table.items():
        if getattr(args, key, None) is None:
            if key in ("heads", "density") and not isinstance(value, list):
                value = [value]
            setattr(args, key, value)


def _run(args: argparse.Namespace) -> dict:
    if args.config:
        _apply_toml(args)
    kw_g = _resolve_kernel_weight_g(args)
    if args.kernels_per_head is None:
        raise YieldInputError("--kernels-per-head K is required")
    if (args.heads is None) == (args.density is None):
        raise YieldInputError("give either --heads N [N ...] with --area-m2 A, or --density D [D ...]")
    if args.heads is not None:
        if args.area_m2 is None:
            raise YieldInputError("--heads needs --area-m2 (the ground area of each sample)")
        densities = [head_density(float(h), float(args.area_m2)) for h in args.heads]
    else:
        densities = [float(d) for d in args.density]
    result = field_estimate(densities, float(args.kernels_per_head), kw_g)
    out = result.to_dict()
    if args.heads is not None:
        out["heads"] = [float(h) for h in args.heads]
        out["area_m2"] = float(args.area_m2)
    return out


def _tidy(value):
    """Floats to 12 significant digits for output (0.034, not 0.033999999999999996)."""
    if isinstance(value, float):
        return float(f"{value:.12g}")
    if isinstance(value, list):
        return [_tidy(v) for v in value]
    if isinstance(value, dict):
        return {k: _tidy(v) for k, v in value.items()}
    return value


def _format(out: dict) -> str:
    from tabulate import tabulate

    rows = [
        ("samples", out["n_samples"]),
        ("head density (heads/m²)", f"{out['heads_per_m2']:.1f}"),
        ("kernels per head", f"{out['kernels_per_head']:g}"),
        ("kernel weight (g)", f"{out['kernel_weight_g']:.4g}"),
        ("yield (kg/m²)", f"{out['yield_kg_m2']:.4f}"),
        ("yield (t/ha)", f"{out['yield_t_ha']:.3f}"),
    ]
    if out["heads_per_m2_se"] is not None:
        lo, hi = out["heads_per_m2_ci95"]
        ylo, yhi = out["yield_t_ha_ci95"]
        rows += [
            ("density SE (heads/m²)", f"{out['heads_per_m2_se']:.1f}"),
            ("density 95 % interval", f"{lo:.1f} – {hi:.1f}"),
            ("yield 95 % interval (t/ha)", f"{ylo:.3f} – {yhi:.3f}"),
        ]
    text = tabulate(rows, tablefmt="simple")
    for w in out["warnings"]:
        text += f"\nwarning: {w}"
    return text


def _handle(args: argparse.Namespace) -> int:
    try:
        out = _run(args)
    except YieldInputError as exc:
        if args.json:
            print(json.dumps({"error": str(exc)}))
        print(f"survey yield: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(_tidy(out), indent=2) if args.json else _format(out))
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--heads",
        type=float,
        nargs="+",
        metavar="N",
        help="head count of each sample photo/quadrat (each of area --area-m2)",
    )
    p.add_argument("--area-m2", type=float, help="ground area of one sample (m²)")
    p.add_argument(
        "--density", type=float, nargs="+", metavar="D", help="head density of each sample (heads/m²)"
    )
    p.add_argument("--kernels-per-head", type=float, metavar="K")
    p.add_argument("--kernel-weight-g", type=float, metavar="W", help="grams per kernel (e.g. 0.034)")
    p.add_argument(
        "--kernel-weight-kg", type=float, metavar="W", help="kg per kernel, as the thesis's script"
    )
    p.add_argument("--tkw-g", type=float, metavar="TKW", help="thousand-kernel weight (g per 1000 kernels)")
    p.add_argument(
        "--sample-kernels", type=int, metavar="N", help="kernels in a weighed sample (thesis: 150)"
    )
    p.add_argument("--sample-weight-g", type=float, metavar="G", help="weight of that sample (thesis: 5.1 g)")
    p.add_argument("--config", metavar="FILE.toml", help="read these inputs from TOML (flags win)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_handle)


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `survey yield` to the survey CLI."""
    return add_subcommand(
        subparsers,
        "yield",
        "yield from head counts (Section 6.3.2), validated, with a confidence interval",
        __doc__,
        add_arguments,
    )


def main(argv: Iterable[str] | None = None) -> int:
    return run_standalone("survey yield", add_arguments, argv)


if __name__ == "__main__":
    raise SystemExit(main())
