"""Model cards: what a weights file is, how it was made, how it scored, and its SHA-256.

A card is a JSON file beside its weights (``NAME.pt`` → ``NAME.card.json``). It records the
training command and preset, the synthetic data spec (sizes, GSD and density ranges, seeds), the
epochs, the validation metrics, the inference settings chosen on the validation split (confidence
threshold, tile and overlap) and the weights' SHA-256. `verified_weights` refuses a weights file
whose digest is not the card's — a truncated copy, a retrained file under the old name, a
git-lfs pointer — before any of it is loaded.

The detector the project ships (`shipped_weights`) lives in ``survey/models/`` with its card; it
was trained by ``survey train --preset hero9`` and nothing is trained or downloaded at run time.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from survey.counting.detector import CountingError, WeightsNotFoundError

MODELS_DIR = Path(__file__).resolve().parents[1] / "models"
SHIPPED_NAME = "wheat_heads_yolov8n_hero9"
CARD_SUFFIX = ".card.json"


class ModelCardError(CountingError, ValueError):
    """A model card is missing, malformed, or does not describe the weights beside it."""


class WeightsChecksumError(ModelCardError):
    """The weights file's SHA-256 is not the one its card records."""


def sha256_file(path: str | Path, chunk_bytes: int = 1 << 20) -> str:
    """Hex SHA-256 of a file, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(chunk_bytes), b""):
            h.update(chunk)
    return h.hexdigest()


def card_path_for(weights: str | Path) -> Path:
    """``dir/NAME.pt`` → ``dir/NAME.card.json``."""
    p = Path(weights)
    return p.with_name(p.stem + CARD_SUFFIX)


@dataclass(frozen=True)
class InferenceSettings:
    """How the detector is meant to be run: chosen on the validation split, never the test fields."""

    conf: float
    iou: float = 0.6
    tile_px: int = 320
    overlap_px: int = 96
    gsd_mm_px_range: tuple[float, float] = (1.2, 2.2)


@dataclass(frozen=True)
class ModelCard:
    """Everything needed to know what the weights are and to make them again."""

    name: str
    weights_file: str
    sha256: str
    architecture: str
    command: str
    preset: dict[str, Any]
    data: dict[str, Any]
    epochs: int
    imgsz: int
    train_seconds: float
    validation: dict[str, Any]
    inference: InferenceSettings
    size_bytes: int
    notes: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["notes"] = list(self.notes)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "card") -> ModelCard:
        try:
            inf = dict(d["inference"])
            inf["gsd_mm_px_range"] = tuple(inf.get("gsd_mm_px_range", (1.2, 2.2)))
            return cls(**{**d, "inference": InferenceSettings(**inf), "notes": tuple(d.get("notes", ()))})
        except (KeyError, TypeError) as exc:
            raise ModelCardError(f"{source}: not a model card ({exc})") from None

    def write(self, path: str | Path) -> Path:
        p = Path(path)
        p.write_text(json.dumps(self.to_dict(), indent=2) + "\n")
        return p


def read_card(path: str | Path) -> ModelCard:
    p = Path(path)
    if not p.is_file():
        raise ModelCardError(f"model card not found: {p}")
    try:
        data = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ModelCardError(f"{p}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ModelCardError(f"{p}: not a model card (expected a JSON object)")
    return ModelCard.from_dict(data, str(p))


def verify_weights(weights: str | Path, card: ModelCard) -> Path:
    """The weights path if its SHA-256 is the card's, else `WeightsChecksumError`."""
    w = Path(weights)
    if not w.is_file():
        raise WeightsNotFoundError(f"weights file not found: {w}")
    digest = sha256_file(w)
    if digest != card.sha256:
        raise WeightsChecksumError(
            f"{w}: SHA-256 {digest[:16]}… does not match its model card ({card.sha256[:16]}…): the file "
            "is not the one the card describes (corrupt copy, git-lfs pointer, or retrained without a new card)"
        )
    return w


def verified_weights(weights: str | Path) -> tuple[Path, ModelCard | None]:
    """Weights and their card when one lies beside them (checked); (weights, None) without a card."""
    w = Path(weights)
    card_file = card_path_for(w)
    if not card_file.is_file():
        return w, None
    card = read_card(card_file)
    return verify_weights(w, card), card


def shipped_weights() -> tuple[Path, ModelCard]:
    """The detector shipped in the repository, checked against its card."""
    w = MODELS_DIR / f"{SHIPPED_NAME}.pt"
    if not w.is_file():
        raise WeightsNotFoundError(
            f"the shipped detector is missing: {w} (reinstall the package, or make it again with "
            "`survey train --preset hero9 --ship`)"
        )
    path, card = verified_weights(w)
    if card is None:
        raise ModelCardError(f"the shipped detector has no model card: {card_path_for(w)}")
    return path, card
