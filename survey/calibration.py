"""Calibration of detector counts from hand counts on a few photos (`survey calibrate`).

Agronomists check a counting method against hand counts of a few quadrats. Here a quadrat is a
capture: ``quadrats.csv`` gives, for 2 or more captures of a mission, the heads a person counted
in that photo's ground area. The detector's count of the same photo is in the mission store.

**Estimator: the ratio estimator** (Cochran, *Sampling Techniques*, 3rd ed., ch. 6)

    R̂ = Σ hand_j / Σ detected_j,           calibrated density = R̂ × mean detected density

chosen over a linear fit ``hand = a + b·detected`` because (1) the relation goes through the
origin — a photo with no heads gives no detections, and the detector's errors (missed occluded
heads, the odd false positive) scale with the number of heads, so the error is a proportion;
(2) the ratio has one parameter, so 2–3 quadrats leave 1–2 degrees of freedom for its
uncertainty, where a line would leave 0–1; (3) it is the best linear unbiased estimator when the
residual variance grows in proportion to the count, which is how counting errors behave.

Its standard error (Cochran eq. 6.9, no finite-population correction: a field has millions of
photo-sized areas) is ``SE(R̂) = sqrt(Σ (h_j − R̂ c_j)² / (m − 1) / m) / c̄`` with ``m − 1``
degrees of freedom; the yield interval (`survey.yield_model.calibrated_field_yield`) carries it.
A single quadrat has no variance and is refused, as are counts that are negative or not whole
numbers, captures the mission does not have, and quadrats where the detector found nothing.

``survey calibrate --counts quadrats.csv --mission ID`` with ``--db captures.sqlite`` (the capture
store `survey serve` keeps) or ``--server URL`` (a running `survey serve`) fits the ratio on the
mission's detector counts and stores it with the mission: every later ``/missions/ID/yield``
reports the calibrated yield and interval beside the raw one.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from survey.subcommand import add_subcommand, run_standalone

CAPTURE_COLUMNS = ("capture", "capture_id", "capture_index")
HEADS_COLUMNS = ("hand_heads", "heads")


class CalibrationError(ValueError):
    """The hand counts cannot calibrate the detector (file, values, or their match to the mission)."""


@dataclass(frozen=True)
class RatioCalibration:
    """True heads per detected head, fitted on ``n_quadrats`` hand-counted captures."""

    ratio: float
    ratio_se: float
    dof: int
    captures: tuple[str, ...]
    hand_heads: tuple[int, ...]
    detected_heads: tuple[int, ...]
    method: str = "ratio"

    @property
    def n_quadrats(self) -> int:
        return len(self.captures)

    @property
    def ratio_cv(self) -> float:
        return self.ratio_se / self.ratio

    def to_dict(self) -> dict:
        d = asdict(self)
        d.update(
            captures=list(self.captures),
            hand_heads=list(self.hand_heads),
            detected_heads=list(self.detected_heads),
            n_quadrats=self.n_quadrats,
        )
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> RatioCalibration:
        try:
            return cls(
                float(d["ratio"]),
                float(d["ratio_se"]),
                int(d["dof"]),
                tuple(str(c) for c in d["captures"]),
                tuple(int(h) for h in d["hand_heads"]),
                tuple(int(c) for c in d["detected_heads"]),
                str(d.get("method", "ratio")),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f"stored calibration is malformed ({exc})") from None


def fit_ratio(
    hand_heads: Sequence[int], detected_heads: Sequence[int], captures: Sequence[str] | None = None
) -> RatioCalibration:
    """Ratio estimator R̂ = Σh / Σc and its standard error (module docstring)."""
    h = [int(v) for v in hand_heads]
    c = [int(v) for v in detected_heads]
    if len(h) != len(c):
        raise CalibrationError(f"{len(h)} hand counts but {len(c)} detector counts")
    m = len(h)
    if m < 2:
        raise CalibrationError(
            f"{m} quadrat{'s' if m != 1 else ''}: calibration needs hand counts of at least 2 photos "
            "(one quadrat has no variance, so the calibration's uncertainty could not be known)"
        )
    if any(v < 0 for v in h + c):
        raise CalibrationError("head counts must be >= 0")
    if any(v == 0 for v in c):
        zero = [captures[i] if captures else str(i) for i, v in enumerate(c) if v == 0]
        raise CalibrationError(
            f"the detector found no heads on quadrat(s) {', '.join(zero)}: "
            "choose photos of the crop (a ratio needs detections)"
        )
    ratio = sum(h) / sum(c)
    c_mean = sum(c) / m
    s2 = sum((hj - ratio * cj) ** 2 for hj, cj in zip(h, c)) / (m - 1)  # Cochran eq. 6.9
    se = math.sqrt(s2 / m) / c_mean
    names = tuple(str(x) for x in captures) if captures is not None else tuple(str(i) for i in range(m))
    return RatioCalibration(ratio, se, m - 1, names, tuple(h), tuple(c))


def whole_count(value: object, where: str) -> int:
    """A hand count (CSV text or a JSON number) as an int; negatives, fractions and text refused."""
    if isinstance(value, bool):
        raise CalibrationError(f"{where}: head count {value!r} is not a number")
    if isinstance(value, (int, float)):
        v, shown = float(value), repr(value)
    else:
        shown = repr(str(value or "").strip())
        try:
            v = float(str(value or "").strip())
        except ValueError:
            raise CalibrationError(f"{where}: head count {shown} is not a number") from None
    if not math.isfinite(v) or v != int(v):
        raise CalibrationError(f"{where}: head count {shown} is not a whole number (heads are counted)")
    if v < 0:
        raise CalibrationError(f"{where}: head count {shown} is negative")
    return int(v)


def read_hand_counts(path: str | Path) -> dict[str, int]:
    """``capture,hand_heads`` rows (header required; column aliases in CAPTURE/HEADS_COLUMNS)."""
    p = Path(path)
    if not p.is_file():
        raise CalibrationError(f"hand-count file not found: {p}")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except (UnicodeDecodeError, OSError) as exc:
        raise CalibrationError(f"{p}: cannot read as UTF-8 text ({exc})") from None
    reader = csv.DictReader(text.splitlines())
    fields = [f.strip().lower() for f in (reader.fieldnames or [])]
    cap_col = next((f for f in CAPTURE_COLUMNS if f in fields), None)
    heads_col = next((f for f in HEADS_COLUMNS if f in fields), None)
    if cap_col is None or heads_col is None:
        raise CalibrationError(
            f"{p}: need a header with a capture column ({'/'.join(CAPTURE_COLUMNS)}) and a "
            f"count column ({'/'.join(HEADS_COLUMNS)}); got {reader.fieldnames}"
        )
    counts: dict[str, int] = {}
    for line_no, row in enumerate(reader, start=2):
        row = {(k or "").strip().lower(): (v or "") for k, v in row.items()}
        cap = row.get(cap_col, "").strip()
        if not cap and not row.get(heads_col, "").strip():
            continue  # blank line
        if not cap:
            raise CalibrationError(f"{p}:{line_no}: empty capture id")
        if cap in counts:
            raise CalibrationError(f"{p}:{line_no}: capture {cap!r} is listed twice")
        counts[cap] = whole_count(row.get(heads_col, ""), f"{p}:{line_no}")
    if not counts:
        raise CalibrationError(f"{p}: no hand counts")
    return counts


def calibrate_against(
    hand: Mapping[str, int], detected: Mapping[str, int], source: str = "hand counts"
) -> RatioCalibration:
    """Match hand counts to the mission's detector counts by capture id and fit the ratio.

    ``detected`` maps every capture id the mission knows (any alias: index or content id) to its
    detector count; a hand count naming a capture that is not there is an error.
    """
    unknown = [c for c in hand if c not in detected]
    if unknown:
        known = sorted(detected, key=lambda s: (len(s), s))[:12]
        raise CalibrationError(
            f"{source}: unknown capture(s) {', '.join(repr(u) for u in unknown)} "
            f"(this mission has {', '.join(known)}{' …' if len(detected) > 12 else ''})"
        )
    names = list(hand)
    return fit_ratio([hand[n] for n in names], [detected[n] for n in names], names)


def capture_aliases(records: Sequence[Mapping]) -> dict[str, int]:
    """Detector count of each counted capture under every name a person may use for it:
    its capture index (photo number), its full content id, and the id's first 12 characters."""
    out: dict[str, int] = {}
    for r in records:
        if r.get("status", "done") != "done" or r.get("heads") is None:
            continue
        names = [str(r["id"]), str(r["id"])[:12]] if r.get("id") else []
        if r.get("capture_index") is not None:
            names.append(str(int(r["capture_index"])))
        for n in names:
            out[n] = int(r["heads"])
    return out


# ---------------------------------------------------------------- `survey calibrate` command line


def _calibrate_db(db: str, mission: str, hand: dict[str, int], source: str) -> RatioCalibration:
    from survey.service.store import CaptureStore

    if not Path(db).is_file():
        raise CalibrationError(f"capture database not found: {db}")
    store = CaptureStore(Path(db))
    try:
        rows = store.mission(mission)
        if not rows:
            raise CalibrationError(f"{db}: no captures for mission {mission!r}")
        cal = calibrate_against(hand, capture_aliases(rows), source)
        store.set_calibration(mission, cal.to_dict())
        return cal
    finally:
        store.close()


def _calibrate_server(url: str, mission: str, hand: dict[str, int], token: str | None) -> RatioCalibration:
    import httpx

    headers = {"Authorization": f"Bearer {token}"} if token else {}
    try:
        r = httpx.put(
            f"{url.rstrip('/')}/missions/{mission}/calibration",
            json={"hand_counts": hand},
            headers=headers,
            timeout=30.0,
        )
    except httpx.HTTPError as exc:
        raise CalibrationError(f"{url}: {exc}") from None
    if r.status_code != 200:
        detail = (
            r.json().get("detail", r.text)
            if r.headers.get("content-type", "").startswith("application/json")
            else r.text
        )
        raise CalibrationError(f"{url}: HTTP {r.status_code}: {detail}")
    return RatioCalibration.from_dict(r.json()["calibration"])


def _handle(args: argparse.Namespace) -> int:
    try:
        if (args.db is None) == (args.server is None):
            raise CalibrationError(
                "give the mission's store: --db captures.sqlite or --server URL (one of them)"
            )
        hand = read_hand_counts(args.counts)
        cal = (
            _calibrate_db(args.db, args.mission, hand, str(args.counts))
            if args.db
            else _calibrate_server(args.server, args.mission, hand, args.token)
        )
    except CalibrationError as exc:
        if args.json:
            print(json.dumps({"error": str(exc)}))
        print(f"survey calibrate: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(cal.to_dict(), indent=2))
        return 0
    from tabulate import tabulate

    rows = [(c, h, d, f"{h / d:.3f}") for c, h, d in zip(cal.captures, cal.hand_heads, cal.detected_heads)]
    print(tabulate(rows, headers=("capture", "hand count", "detected", "ratio"), disable_numparse=True))
    print(
        f"\nratio estimator: {cal.ratio:.4f} true heads per detected head (SE {cal.ratio_se:.4f}, "
        f"{cal.dof} dof), stored with mission {args.mission}"
    )
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--counts",
        required=True,
        metavar="quadrats.csv",
        help="CSV with a header: capture (index or id), hand_heads",
    )
    p.add_argument("--mission", required=True, help="mission id the captures belong to")
    p.add_argument("--db", help="the capture store (SQLite) of `survey serve`")
    p.add_argument("--server", metavar="URL", help="a running `survey serve`, e.g. http://127.0.0.1:8080")
    p.add_argument("--token", help="bearer token for --server")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_handle)


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `survey calibrate` to the survey CLI."""
    return add_subcommand(
        subparsers,
        "calibrate",
        "calibrate the detector from hand counts of a few photos",
        __doc__,
        add_arguments,
    )


def main(argv: Iterable[str] | None = None) -> int:
    return run_standalone("survey calibrate", add_arguments, argv)


if __name__ == "__main__":
    raise SystemExit(main())
