"""Reading the project's TOML files (gains, fuzzy ranges, vehicle parameters, sitl --params,
survey yield configs) with one set of clear errors: a missing, unreadable, non-UTF-8 or
malformed file raises the caller's error type naming the file, never a bare OSError,
UnicodeDecodeError or TOMLDecodeError."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any


def read_toml(
    path: str | Path, error: type[Exception], what: str = "file", label: str | None = None
) -> dict[str, Any]:
    """The parsed file. error: the exception type to raise (built from one message string);
    what: what the file is, for "not found" ("gains file"); label: how messages name the file
    (default: its path)."""
    p = Path(path)
    name = str(p) if label is None else label
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise error(f"{name}: {what} not found") from None
    except OSError as exc:  # a folder, no permission, ...
        raise error(f"{name}: cannot read {what}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise error(f"{name}: not valid TOML: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{name}: not valid TOML: {exc}") from None
