"""The vehicle's parameters: a typed store (`ParamStore`), the single place where a parameter's
name, type, range and value live.

The vehicle registers its PX4-named parameters (MIS_TAKEOFF_ALT, RTL_RETURN_ALT, MPC_XY_CRUISE,
...) and its controller gains as `ParamDef`s and reads values back; ground stations change them
through the bridge's parameter protocol (mavlink_bridge.params: PARAM_REQUEST_LIST / READ / SET).

Types are PX4's two (`ParamType`; numbered as MAV_PARAM_TYPE, which QGC .params files use too).
INT32 values travel *byte-wise* on the wire (mavlink_bridge.params.encode_wire); int32 bit
patterns that are float32 *signalling* NaNs (0x7F800001-0x7FBFFFFF and 0xFF800001-0xFFBFFFFF,
i.e. ints in [2139095041, 2143289343] or [-8388607, -4194305]) are quietened by Python's float
conversion and do not survive that, so `ParamDef` refuses INT32 ranges that reach them.
"""

from __future__ import annotations

import enum
import math
import re
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path


class ParamType(enum.IntEnum):
    """PX4's parameter types, numbered as MAV_PARAM_TYPE (and QGC .params files)."""

    INT32 = 6
    REAL32 = 9


REAL32 = ParamType.REAL32
INT32 = ParamType.INT32
TYPE_NAMES: dict[int, str] = {REAL32: "REAL32", INT32: "INT32"}  # the types a ParamDef may have
_NAME_RE = re.compile(r"^[A-Za-z0-9_]{1,16}$")
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1
# Signalling-NaN float32 patterns, as signed int32 ranges (see module docstring).
_SNAN_RANGES = ((0x7F800001, 0x7FBFFFFF), (-8388607, -4194305))


class ParamError(ValueError):
    """A parameter definition or value is invalid; the message names the parameter."""


OnChange = Callable[[str, float], None]


@dataclass(frozen=True, slots=True)
class ParamDef:
    """One parameter. `on_change(name, value)` is called after a successful set; raising
    ValueError from it refuses the new value (the old one is restored)."""

    name: str
    default: float
    type: int = REAL32
    min: float = -math.inf
    max: float = math.inf
    description: str = ""
    on_change: OnChange | None = field(default=None, compare=False)
    # SI unit of the value ("" for counts, enums and ratios) and where the default comes from
    # ("PX4", "PX4 MC", "airframe: why"); docs/commander.md's parameter table prints both.
    unit: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        if not _NAME_RE.match(self.name):
            raise ParamError(f"parameter name {self.name!r} must be 1-16 characters [A-Za-z0-9_]")
        if self.type not in TYPE_NAMES:
            raise ParamError(f"parameter {self.name}: type {self.type} is not REAL32 (9) or INT32 (6)")
        if not (self.min <= self.max):
            raise ParamError(f"parameter {self.name}: min {self.min} > max {self.max}")
        if self.type == INT32:
            lo = _INT32_MIN if math.isinf(self.min) else self.min
            hi = _INT32_MAX if math.isinf(self.max) else self.max
            if lo < _INT32_MIN or hi > _INT32_MAX or lo != int(lo) or hi != int(hi):
                raise ParamError(f"parameter {self.name}: INT32 range [{self.min}, {self.max}] is not int32")
        problem = self.check(self.default)
        if problem:
            raise ParamError(f"parameter {self.name}: default {self.default!r}: {problem}")

    def effective_range(self) -> tuple[float, float]:
        if self.type == INT32:
            lo = _INT32_MIN if math.isinf(self.min) else int(self.min)
            hi = _INT32_MAX if math.isinf(self.max) else int(self.max)
            return lo, hi
        return self.min, self.max

    def check(self, value: float) -> str:
        """'' if `value` is acceptable, else why not."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return "not a number"
        if math.isnan(value):
            return "NaN"
        if self.type == INT32:
            if math.isinf(value) or value != int(value):
                return "not an integer"
            if any(a <= value <= b for a, b in _SNAN_RANGES):
                return "int32 value in the float32 signalling-NaN range cannot be sent byte-wise"
        lo, hi = self.effective_range()
        if value < lo or value > hi:
            return f"out of range [{lo}, {hi}]"
        if self.type == REAL32 and math.isfinite(value) and abs(value) > 3.4028234663852886e38:
            return "does not fit a float32"
        return ""


class ParamStore:
    """Ordered parameters with stable indices 0..N-1 (the order of registration)."""

    def __init__(self, defs: list[ParamDef] | tuple[ParamDef, ...] = ()) -> None:
        self._defs: list[ParamDef] = []
        self._index: dict[str, int] = {}
        self._values: dict[str, float] = {}
        self._listeners: list[Callable[[str, float], None]] = []
        self.register(*defs)

    def add_listener(self, callback: Callable[[str, float], None]) -> None:
        """`callback(name, value)` after every successful set, whoever made it (the MAVLink
        server uses it to announce PARAM_VALUE on every link, as PX4 does when a value changes)."""
        self._listeners.append(callback)

    # --- definition -----------------------------------------------------------------------
    def register(self, *defs: ParamDef) -> None:
        for d in defs:
            if d.name in self._index:
                raise ParamError(f"parameter {d.name} registered twice")
            self._index[d.name] = len(self._defs)
            self._defs.append(d)
            self._values[d.name] = int(d.default) if d.type == INT32 else float(d.default)

    # --- access ----------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._defs)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def __iter__(self) -> Iterator[ParamDef]:
        return iter(self._defs)

    def __getitem__(self, name: str) -> float:
        try:
            return self._values[name]
        except KeyError:
            raise ParamError(f"no parameter named {name!r}") from None

    def get(self, name: str, default: float | None = None) -> float | None:
        return self._values.get(name, default)

    def definition(self, name: str) -> ParamDef:
        try:
            return self._defs[self._index[name]]
        except KeyError:
            raise ParamError(f"no parameter named {name!r}") from None

    def index_of(self, name: str) -> int:
        return self._index.get(name, -1)

    def by_index(self, index: int) -> ParamDef | None:
        return self._defs[index] if 0 <= index < len(self._defs) else None

    def values(self) -> dict[str, float]:
        return dict(self._values)

    # --- change ----------------------------------------------------------------------------
    def try_set(self, name: str, value: float) -> str:
        """Set `name` to `value`; '' on success, else the reason it was refused (value kept)."""
        if name not in self._index:
            return f"no parameter named {name!r}"
        d = self._defs[self._index[name]]
        problem = d.check(value)
        if problem:
            return f"{name}: {value!r} {problem}"
        new = int(value) if d.type == INT32 else float(struct.unpack("<f", struct.pack("<f", value))[0])
        old = self._values[name]
        self._values[name] = new
        if d.on_change is not None and new != old:
            try:
                d.on_change(name, new)
            except ValueError as exc:
                self._values[name] = old
                return f"{name}: {value!r} refused: {exc}"
        for listener in self._listeners:
            listener(name, new)
        return ""

    def set(self, name: str, value: float) -> None:
        """Like `try_set` but raises ParamError naming the problem."""
        problem = self.try_set(name, value)
        if problem:
            raise ParamError(problem)

    def load_file(self, path: str | Path) -> int:
        """Load values from a QGC/PX4 `.params` file (`sys comp NAME VALUE TYPE`, tab/space
        separated, `#` comments) or plain `NAME VALUE` lines. Returns the number set. Unknown
        names and bad values raise ParamError naming the line."""
        count = 0
        for lineno, raw in enumerate(Path(path).read_text().splitlines(), 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.replace(",", " ").split()
            if len(parts) >= 4 and parts[0].isdigit() and parts[1].isdigit():
                name, text = parts[2], parts[3]
            elif len(parts) == 2:
                name, text = parts
            else:
                raise ParamError(f"{path}:{lineno}: cannot read {raw!r} (want 'NAME VALUE' or QGC format)")
            try:
                value = float(text)
            except ValueError:
                raise ParamError(f"{path}:{lineno}: {name}: {text!r} is not a number") from None
            problem = self.try_set(name, value)
            if problem:
                raise ParamError(f"{path}:{lineno}: {problem}")
            count += 1
        return count
