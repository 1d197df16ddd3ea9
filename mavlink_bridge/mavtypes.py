"""Type names for pymavlink's objects. pymavlink builds its message classes from the MAVLink XML
and ships no type information, so to mypy each of these is Any; the names say what a parameter
or a return value is (a message, the encoder) where the type itself cannot."""

from __future__ import annotations

from typing import Any, TypeAlias

# A decoded or built MAVLink message (pymavlink.dialects.v20.common.MAVLink_message subclasses).
MAVLinkMessage: TypeAlias = Any
# pymavlink's encoder/decoder state for one link (pymavlink.dialects.v20.common.MAVLink).
MAVLinkCodec: TypeAlias = Any
