"""Run Ultralytics with no network: environment, settings and a local font, set before import.

Ultralytics, left alone, resolves DNS at import to decide whether it is online, syncs settings
and anonymous events, pip-installs missing requirements, downloads weights named like
``yolov8n.pt`` and downloads ``Arial.ttf`` for plots (its ``check_font`` does that even under
``YOLO_OFFLINE``). On a drone over a field that means waiting on timeouts. So, before the first
``import ultralytics``:

* ``YOLO_OFFLINE=1`` (no DNS probe, no events/sync), ``YOLO_AUTOINSTALL=false``;
* ``YOLO_CONFIG_DIR`` = a project-local directory (settings.json lands there, not in ~/.config);
* settings ``sync=False``;
* a local TTF (matplotlib's DejaVu Sans, free licence) copied in as ``Arial.ttf`` and
  ``Arial.Unicode.ttf`` so ``check_font`` finds a font and never goes online.

Weights paths are checked by the callers (`survey.counting.yolo`) before Ultralytics sees them.
"""

from __future__ import annotations

import os
import shutil
import warnings
from pathlib import Path

_FONT_NAMES = ("Arial.ttf", "Arial.Unicode.ttf")


def project_cache_dir() -> Path:
    """``$WHEATCOPTER_CACHE_DIR``, else ``.cache/`` in the source checkout, else ~/.cache/wheatcopter."""
    env = os.environ.get("WHEATCOPTER_CACHE_DIR")
    if env:
        return Path(env).expanduser().resolve()
    root = Path(__file__).resolve().parents[2]
    if (root / "pyproject.toml").is_file():
        return root / ".cache"
    return Path.home() / ".cache" / "wheatcopter"


def _install_local_font(config_dir: Path) -> None:
    from matplotlib import font_manager

    target_dir = config_dir / "Ultralytics"
    target_dir.mkdir(parents=True, exist_ok=True)
    missing = [n for n in _FONT_NAMES if not (target_dir / n).is_file()]
    if not missing:
        return
    src = Path(font_manager.findfont("DejaVu Sans", fallback_to_default=True))
    for name in missing:
        tmp = target_dir / (name + ".tmp")
        shutil.copyfile(src, tmp)
        os.replace(tmp, target_dir / name)


def configure_offline(config_dir: Path | None = None) -> Path:
    """Set the offline environment and return the Ultralytics config dir. Safe to call often.

    Must run before ``import ultralytics`` to take full effect; if Ultralytics was imported
    earlier without it, a warning says so (its online probe has already run).
    """
    import sys

    cfg = Path(config_dir) if config_dir is not None else project_cache_dir() / "ultralytics"
    cfg = cfg.resolve()
    already = "ultralytics" in sys.modules
    if already and os.environ.get("YOLO_OFFLINE") != "1":
        warnings.warn(
            "ultralytics was imported before configure_offline(): its online probe "
            "has run; import survey.counting.offline first",
            stacklevel=2,
        )
    os.environ["YOLO_OFFLINE"] = "1"
    os.environ["YOLO_AUTOINSTALL"] = "false"
    os.environ.setdefault("YOLO_VERBOSE", "false")
    if not already:
        os.environ["YOLO_CONFIG_DIR"] = str(cfg)
    else:  # the config dir was fixed at import; put the font where Ultralytics looks
        from ultralytics.utils import USER_CONFIG_DIR

        cfg = Path(USER_CONFIG_DIR).parent
    cfg.mkdir(parents=True, exist_ok=True)
    _install_local_font(cfg)
    return cfg


def import_ultralytics():  # -> module; typed loosely so this file needs no torch to import
    """Configure offline operation, import Ultralytics, turn settings sync off, return the module."""
    from survey.counting.detector import VisionStackMissingError

    configure_offline()
    try:
        import ultralytics
        from ultralytics import settings
    except ImportError as exc:
        raise VisionStackMissingError(
            f"the vision stack is not installed ({exc}); run `make setup-vision` or "
            "`pip install -e '.[vision]'`"
        ) from None
    if settings.get("sync", True):
        settings.update({"sync": False})
    return ultralytics
