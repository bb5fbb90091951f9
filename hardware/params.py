"""Reading and setting a vehicle's parameters by name, with bounded waits.

ArduPilot answers PARAM_REQUEST_READ by name with one PARAM_VALUE (index -1 on the wire
as 65535), and does not answer at all for a name it does not have, so a read that
times out after its retries means "no such parameter on this firmware" (ArduPilot 4.7
renamed several, e.g. SYSID_MYGCS -> MAV_GCS_SYSID: ``read_first`` takes the names to
try in order). PARAM_SET is confirmed by the PARAM_VALUE echo; values are floats on the
wire whatever their type.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.link import AUTOPILOT_COMPONENT_ID, MavlinkLink

PARAM_NAME_MAX = 16


def _name_of(msg: mavlink2.MAVLink_message) -> str:
    raw = msg.param_id
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return raw.rstrip("\x00")


@dataclass(frozen=True)
class ParamValue:
    name: str
    value: float
    type: int


class ParamClient:
    """Parameter reads and writes for one vehicle. Waits never run on the link's thread."""

    def __init__(self, link: MavlinkLink, *, timeout_s: float = 0.7, retries: int = 1, settle_s: float = 0.25,
                 wall_seconds: Callable[[float], float] = lambda s: s) -> None:
        """Waits are in vehicle seconds, turned into wall seconds by ``wall_seconds`` (a
        simulator at a speed-up answers that much sooner)."""
        self._link = link
        self._wall_seconds = wall_seconds
        self._settle_s = settle_s
        self._timeout_s = timeout_s
        self._retries = retries
        self._values: dict[str, ParamValue] = {}
        self._cond = link.timebase.Condition()
        self._clock = link.timebase.monotonic
        link.subscribe("PARAM_VALUE", callback=self._on_value, maxlen=0)

    @property
    def cache(self) -> dict[str, ParamValue]:
        """Every parameter value heard so far (reads, sets and other tools' traffic)."""
        with self._cond:
            return dict(self._values)

    def _on_value(self, msg: mavlink2.MAVLink_message, _wall_s: float) -> None:
        value = ParamValue(_name_of(msg), float(msg.param_value), int(msg.param_type))
        with self._cond:
            self._values[value.name] = value
            self._cond.notify_all()

    def _wait(self, name: str, predicate, timeout_s: float) -> ParamValue | None:
        with self._cond:
            self._cond.wait_for(lambda: name in self._values and predicate(self._values[name]), timeout=timeout_s)
            value = self._values.get(name)
            return value if value is not None and predicate(value) else None

    def read(self, name: str, *, timeout_s: float | None = None, retries: int | None = None) -> ParamValue | None:
        """The parameter's current value, or None if the vehicle does not answer (no such name)."""
        if len(name) > PARAM_NAME_MAX:
            raise ValueError(f"parameter name {name!r} is longer than {PARAM_NAME_MAX} characters")
        target = self._link.system_id
        if target is None:
            return None
        with self._cond:
            self._values.pop(name, None)
        for _ in range((self._retries if retries is None else retries) + 1):
            self._link.send(mavlink2.MAVLink_param_request_read_message(target, AUTOPILOT_COMPONENT_ID, name.encode("ascii"), -1))
            value = self._wait(name, lambda _v: True, self._wall_seconds(self._timeout_s if timeout_s is None else timeout_s))
            if value is not None:
                return value
        return None

    def read_first(self, names: Sequence[str]) -> ParamValue | None:
        """The first of ``names`` the vehicle has (old and new names of one parameter)."""
        found = self.read_many(names)
        return next((found[name] for name in names if found.get(name) is not None), None)

    def read_many(self, names: Iterable[str], *, timeout_s: float | None = None) -> dict[str, ParamValue | None]:
        """Read several parameters at once: every request goes out together, then one bounded
        wait per retry round for the answers (a name without an answer is None)."""
        wanted = list(dict.fromkeys(names))
        for name in wanted:
            if len(name) > PARAM_NAME_MAX:
                raise ValueError(f"parameter name {name!r} is longer than {PARAM_NAME_MAX} characters")
        target = self._link.system_id
        if target is None:
            return {name: None for name in wanted}
        with self._cond:
            for name in wanted:
                self._values.pop(name, None)
        wait = self._wall_seconds(self._timeout_s if timeout_s is None else timeout_s)
        for _ in range(self._retries + 1):
            with self._cond:
                missing = [n for n in wanted if n not in self._values]
            if not missing:
                break
            for name in missing:
                self._link.send(mavlink2.MAVLink_param_request_read_message(target, AUTOPILOT_COMPONENT_ID, name.encode("ascii"), -1))
            self._wait_answers(missing, wait)
        with self._cond:
            return {name: self._values.get(name) for name in wanted}

    def _wait_answers(self, names: list[str], timeout_s: float) -> None:
        """Until all of ``names`` are answered, or ``timeout_s``; once some have been answered and
        nothing more came for ``settle_s``, the rest are taken as absent (ArduPilot answers the
        names it has, queued in order, and ignores the others)."""
        deadline = self._clock() + timeout_s
        settle = self._wall_seconds(self._settle_s)
        with self._cond:
            count = sum(n in self._values for n in names)
            quiet_since = self._clock()
            while count < len(names):
                now = self._clock()
                if now >= deadline or (count > 0 and now - quiet_since >= settle):
                    return
                self._cond.wait(timeout=min(deadline - now, settle))
                new_count = sum(n in self._values for n in names)
                if new_count != count:
                    count, quiet_since = new_count, self._clock()

    def set(self, name: str, value: float, *, param_type: int = mavlink2.MAV_PARAM_TYPE_REAL32, tolerance: float = 1e-4) -> bool:
        """Set a parameter and wait for the vehicle's echo of the new value; False if none came."""
        target = self._link.system_id
        if target is None:
            return False
        with self._cond:
            self._values.pop(name, None)
        for _ in range(self._retries + 1):
            self._link.send(mavlink2.MAVLink_param_set_message(target, AUTOPILOT_COMPONENT_ID, name.encode("ascii"), float(value), param_type))
            echoed = self._wait(name, lambda v: abs(v.value - value) <= tolerance * max(1.0, abs(value)), self._wall_seconds(self._timeout_s))
            if echoed is not None:
                return True
        return False
