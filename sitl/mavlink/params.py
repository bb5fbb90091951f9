"""ArduPilot-style parameter table and the parameter protocol's value rules.

Values travel as floats (MAVLink PARAM_VALUE/PARAM_SET); ``MAV_PARAM_TYPE`` tells the
stored type. Integer parameters are cast the way AP_Param::set_float does (a small
rounding bias, then clamped to the type's range); non-finite values are ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Iterable, Iterator


class ParamType(IntEnum):
    """MAV_PARAM_TYPE values ArduPilot uses."""

    INT8 = 2
    INT16 = 4
    INT32 = 6
    REAL32 = 9


_INT_LIMITS: dict[ParamType, tuple[int, int]] = {
    ParamType.INT8: (-128, 127),
    ParamType.INT16: (-32768, 32767),
    ParamType.INT32: (-(2**31), 2**31 - 1),
}

NAME_MAX_CHARS = 16


@dataclass(frozen=True)
class ParamSpec:
    """One parameter's name, stored type and default value."""

    name: str
    type: ParamType
    default: float


def coerce(value: float, param_type: ParamType) -> float | None:
    """Value as stored for ``param_type``; None if it cannot be stored (NaN, inf)."""
    if not math.isfinite(value):
        return None
    if param_type == ParamType.REAL32:
        return float(value)
    low, high = _INT_LIMITS[param_type]
    biased = value + math.copysign(0.01, value)  # AP_Param::set_float rounding addition
    return float(min(max(int(biased), low), high))


class ParamStore:
    """Ordered parameter table: index order is the PARAM_REQUEST_LIST order."""

    def __init__(self, specs: Iterable[ParamSpec]) -> None:
        self._specs: list[ParamSpec] = []
        self._index: dict[str, int] = {}
        self._values: list[float] = []
        for spec in specs:
            if len(spec.name) > NAME_MAX_CHARS:
                raise ValueError(f"parameter name {spec.name!r} is longer than {NAME_MAX_CHARS} characters")
            if spec.name in self._index:
                raise ValueError(f"parameter {spec.name!r} is defined twice")
            value = coerce(spec.default, spec.type)
            if value is None:
                raise ValueError(f"parameter {spec.name!r} has a non-finite default")
            self._index[spec.name] = len(self._specs)
            self._specs.append(spec)
            self._values.append(value)

    def __len__(self) -> int:
        return len(self._specs)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def __iter__(self) -> Iterator[str]:
        return (s.name for s in self._specs)

    def get(self, name: str) -> float:
        """Current value of ``name`` (KeyError if unknown)."""
        return self._values[self._index[name]]

    def get_int(self, name: str) -> int:
        """Current value of ``name`` as an int."""
        return int(self.get(name))

    def index_of(self, name: str) -> int | None:
        """Position of ``name`` in the list, None if unknown."""
        return self._index.get(name)

    def entry(self, index: int) -> tuple[str, float, ParamType] | None:
        """(name, value, type) at ``index``, None if out of range."""
        if not 0 <= index < len(self._specs):
            return None
        spec = self._specs[index]
        return spec.name, self._values[index], spec.type

    def set(self, name: str, value: float) -> bool:
        """Store ``value`` cast to the parameter's type; False if unknown name or bad value."""
        index = self._index.get(name)
        if index is None:
            return False
        stored = coerce(value, self._specs[index].type)
        if stored is None:
            return False
        self._values[index] = stored
        return True


def decode_param_id(raw: str | bytes) -> str:
    """PARAM_* ``param_id`` as a plain name (16 chars, NUL padding removed)."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return raw.split("\x00", 1)[0][:NAME_MAX_CHARS]
