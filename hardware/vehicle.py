"""What ArduSub and ArduRover adapters share: modes, arming, origin, messages, texts.

A ``VehicleAdapter`` wraps one ``MavlinkLink`` and gives the executor verbs instead of
messages: ``set_mode("GUIDED")``, ``arm()``, ``hold()``, ``send_setpoint(...)``, and
``state()`` (a ``VehicleState`` in the plan frame). Mode names and numbers come from
pymavlink's tables; every command's COMMAND_ACK is matched to it (``hardware.commands``)
and every wait is bounded. When the firmware refuses, the reason it gave in STATUSTEXT
("Mode change failed: GUIDED requires position", "PreArm: ...") comes back with the result.

Subclasses (``hardware.ardusub``, ``hardware.ardurover``) say which firmware, which modes
hold, how setpoints are encoded and which parameters matter.
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections import deque
from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.commands import CommandClient, CommandOutcome
from hardware.frames import FrameMap, GeodeticLike, GeoPoint
from hardware.link import AUTOPILOT_COMPONENT_ID, MavlinkLink
from hardware.params import ParamClient
from hardware.setpoints import Setpoint
from hardware.signing import SigningKey, signing_timestamp
from hardware.streams import COMMON_RATES_HZ, StreamRequester
from hardware.telemetry import TelemetryDecoder, VehicleState

FORCE_ARM_MAGIC = 2989
FORCE_DISARM_MAGIC = 21196
_TEXT_WINDOW_S = 2.0  # STATUSTEXTs this recent explain a refusal


@dataclass(frozen=True)
class StatusText:
    wall_s: float
    severity: int
    text: str


@dataclass(frozen=True)
class ActionResult:
    """The outcome of a verb: ``ok``, the command outcome, and the firmware's own words."""

    ok: bool
    what: str
    outcome: CommandOutcome | None = None
    texts: tuple[str, ...] = ()

    def __str__(self) -> str:
        why = f" ({'; '.join(self.texts)})" if self.texts else ""
        result = f": {self.outcome.result_name}" if self.outcome is not None and not self.ok else ""
        return f"{self.what} {'done' if self.ok else 'refused'}{result}{why}"


class VehicleAdapter(ABC):
    """One vehicle over one link, spoken to as its firmware expects."""

    firmware: str = ""
    expected_mav_types: frozenset[int] = frozenset()
    mode_names: dict[int, str] = {}
    position_source: str = "local"

    def __init__(self, link: MavlinkLink, *, plan_origin: GeodeticLike, name: str | None = None,
                 extra_rates_hz: dict[int, float] | None = None) -> None:
        self.link = link
        self.name = name or link.name
        self.plan_origin = plan_origin
        self.commands = CommandClient(link)
        self.params = ParamClient(link, wall_seconds=self.vehicle_wait_s)
        self._texts: deque[StatusText] = deque(maxlen=200)
        self._text_listeners: list[Callable[[StatusText], None]] = []
        self._texts_lock = threading.Lock()
        self.telemetry = TelemetryDecoder(link, mode_names=self.mode_names, plan_origin=plan_origin,
                                          position_source=self.position_source, on_statustext=self._on_text)
        self.streams = StreamRequester(link, self.commands, {**COMMON_RATES_HZ, **self.firmware_rates_hz(), **(extra_rates_hz or {})})
        self.mode_numbers = {name: number for number, name in self.mode_names.items()}

    def firmware_rates_hz(self) -> dict[int, float]:
        """Messages (id -> Hz) this firmware's adapter wants beyond the common ones."""
        return {}

    # ------------------------------------------------------------------ state and texts

    def state(self) -> VehicleState:
        return self.telemetry.snapshot()

    @property
    def frame_map(self) -> FrameMap | None:
        return self.telemetry.frame_map

    def set_frame_map(self, frame_map: FrameMap) -> None:
        self.telemetry.set_frame_map(frame_map)

    def on_statustext(self, listener: Callable[[StatusText], None]) -> None:
        self._text_listeners.append(listener)

    def recent_texts(self, since_wall_s: float) -> list[StatusText]:
        with self._texts_lock:
            return [t for t in self._texts if t.wall_s >= since_wall_s]

    def _on_text(self, severity: int, text: str, wall_s: float) -> None:
        item = StatusText(wall_s, severity, text)
        with self._texts_lock:
            self._texts.append(item)
        for listener in self._text_listeners:
            listener(item)

    def _texts_since(self, wall_s: float, *prefixes: str) -> tuple[str, ...]:
        texts = [t.text for t in self.recent_texts(wall_s - 0.05)]
        if prefixes:
            texts = [t for t in texts if any(t.startswith(p) or p in t for p in prefixes)]
        return tuple(dict.fromkeys(texts))

    # ------------------------------------------------------------------ waiting

    def vehicle_wait_s(self, vehicle_seconds: float, *, floor_s: float = 0.15) -> float:
        """Wall seconds to wait for ``vehicle_seconds`` of the vehicle's time: shorter against a
        simulator at a speed-up, never below ``floor_s`` (a network's round trip)."""
        rate = self.link.clock.rate if self.link.clock.known else 1.0
        return max(floor_s, vehicle_seconds / max(rate, 1e-3))

    def wait_until(self, predicate: Callable[[VehicleState], bool], timeout_s: float, poll_s: float = 0.02) -> VehicleState | None:
        """Poll the telemetry until ``predicate(state)`` holds; None after ``timeout_s`` (wall)."""
        wall = self.link.wall_clock
        deadline = wall() + timeout_s
        while True:
            state = self.state()
            if predicate(state):
                return state
            if wall() >= deadline:
                return None
            self.link.timebase.sleep(poll_s)

    def wait_vehicle_s(self, predicate: Callable[[VehicleState], bool], vehicle_seconds: float, *,
                       floor_s: float = 0.2, poll_s: float = 0.01) -> VehicleState | None:
        """Like ``wait_until``, for ``vehicle_seconds`` of the vehicle's own time (its clock may run
        at a simulator's speed-up): at least ``floor_s`` and at most ``vehicle_seconds + 5`` wall seconds."""
        wall, clock = self.link.wall_clock, self.link.clock
        started_wall, started_v = wall(), clock.now_s()
        cap = started_wall + vehicle_seconds + 5.0
        while True:
            state = self.state()
            if predicate(state):
                return state
            now_wall, now_v = wall(), clock.now_s()
            if started_v is None:
                started_v = now_v
            elapsed_v = now_v - started_v if now_v is not None and started_v is not None else now_wall - started_wall
            if (elapsed_v >= vehicle_seconds and now_wall - started_wall >= floor_s) or now_wall >= cap:
                return None
            self.link.timebase.sleep(poll_s)

    def wait_heartbeat(self, timeout_s: float) -> VehicleState | None:
        """The first state with a heartbeat from the vehicle's autopilot."""
        return self.wait_until(lambda s: s.mode is not None, timeout_s)

    # ------------------------------------------------------------------ verbs

    def set_mode(self, mode: str, *, timeout_s: float = 3.0) -> ActionResult:
        """Change mode (MAV_CMD_DO_SET_MODE), confirmed by the ACK and the next HEARTBEAT."""
        number = self.mode_numbers.get(mode.upper())
        if number is None:
            known = ", ".join(sorted(self.mode_numbers))
            raise ValueError(f"{self.firmware} has no mode {mode!r}; its modes are {known}")
        started = self.link.wall_clock()
        outcome = self.commands.run(mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number,
                                    timeout_s=min(1.0, timeout_s), retries=2)
        what = f"{self.name}: mode {mode.upper()}"
        if not outcome.accepted:
            return ActionResult(False, what, outcome, self._texts_since(started, "mode", "Mode"))
        confirmed = self.wait_vehicle_s(lambda s: s.mode == number, timeout_s, floor_s=0.5)
        return ActionResult(confirmed is not None, what, outcome, () if confirmed else ("no HEARTBEAT in the new mode",))

    def arm(self, *, force: bool = False, timeout_s: float = 3.0) -> ActionResult:
        """Arm; ``force`` skips the pre-arm checks (only when the operator asked for it)."""
        started = self.link.wall_clock()
        outcome = self.commands.run(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1, FORCE_ARM_MAGIC if force else 0,
                                    timeout_s=min(1.5, timeout_s), retries=1)
        what = f"{self.name}: arm" + (" (forced)" if force else "")
        if not outcome.accepted:
            return ActionResult(False, what, outcome, self._texts_since(started, "PreArm", "Arm", "arm"))
        confirmed = self.wait_vehicle_s(lambda s: s.armed, timeout_s, floor_s=0.5)
        return ActionResult(confirmed is not None, what, outcome, () if confirmed else ("HEARTBEAT still disarmed",))

    def disarm(self, *, force: bool = False, timeout_s: float = 3.0) -> ActionResult:
        started = self.link.wall_clock()
        outcome = self.commands.run(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, FORCE_DISARM_MAGIC if force else 0,
                                    timeout_s=min(1.5, timeout_s), retries=1)
        what = f"{self.name}: disarm" + (" (forced)" if force else "")
        if not outcome.accepted:
            return ActionResult(False, what, outcome, self._texts_since(started, "Disarm", "disarm"))
        confirmed = self.wait_vehicle_s(lambda s: not s.armed, timeout_s, floor_s=0.5)
        return ActionResult(confirmed is not None, what, outcome)

    def request_message(self, msg_id: int, *, timeout_s: float = 1.0) -> CommandOutcome:
        """MAV_CMD_REQUEST_MESSAGE: one copy of ``msg_id`` (e.g. GPS_GLOBAL_ORIGIN, HOME_POSITION)."""
        return self.commands.run(mavlink2.MAV_CMD_REQUEST_MESSAGE, msg_id, timeout_s=timeout_s, retries=1)

    def read_origin(self, *, timeout_s: float = 2.0) -> GeoPoint | None:
        """The EKF origin (GPS_GLOBAL_ORIGIN), asked for and waited on; None if it has none."""
        current = self.state().ekf_origin
        if current is not None:
            return current
        outcome = self.request_message(mavlink2.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, timeout_s=min(1.0, timeout_s))
        if outcome.result not in (None, mavlink2.MAV_RESULT_ACCEPTED):
            return None  # ArduPilot refuses to send an origin it does not have
        state = self.wait_vehicle_s(lambda s: s.ekf_origin is not None, timeout_s, floor_s=0.3)
        return state.ekf_origin if state else None

    def set_origin(self, origin: GeodeticLike, *, timeout_s: float = 3.0, attempts: int = 4) -> GeoPoint | None:
        """SET_GPS_GLOBAL_ORIGIN (ArduPilot takes one per boot); the origin the vehicle then reports.
        Sent again (the same origin: harmless) while no origin comes back, as a lossy link may drop either."""
        target = self.link.system_id
        if target is None:
            return None
        for _ in range(attempts):
            self.link.send(mavlink2.MAVLink_set_gps_global_origin_message(
                target, int(round(origin.lat_deg * 1e7)), int(round(origin.lon_deg * 1e7)), int(round(origin.alt_m * 1000)), 0))
            found = self.read_origin(timeout_s=timeout_s / attempts)
            if found is not None:
                return found
        return None

    def setup_signing(self, key: SigningKey, *, require: bool = True) -> None:
        """SETUP_SIGNING to the vehicle (unsigned, as it has no key yet), then sign this link."""
        target = self.link.system_id
        if target is None:
            raise RuntimeError(f"{self.name}: no vehicle heard yet; cannot set up signing")
        stamp = signing_timestamp(self.link.timebase.time())
        for _ in range(2):  # a lost datagram would leave the vehicle without the key
            self.link.send(mavlink2.MAVLink_setup_signing_message(target, AUTOPILOT_COMPONENT_ID, list(key.secret), stamp))
        if key.is_disable:
            self.link.disable_signing()
        else:
            self.link.enable_signing(key, require=require)

    def vehicle_time_ms(self) -> int:
        """The vehicle's clock now [ms since boot], for the time_boot_ms of outgoing targets."""
        now = self.link.clock.now_s()
        return int(now * 1000) if now is not None else 0

    # ------------------------------------------------------------------ firmware-specific

    @abstractmethod
    def send_setpoint(self, setpoint: Setpoint) -> bool:
        """Send one GUIDED target (plan frame); False if the link dropped it."""

    @abstractmethod
    def hold(self) -> ActionResult:
        """Stop and hold in the firmware's own hold mode."""

    @abstractmethod
    def check_type(self, state: VehicleState) -> str | None:
        """None if the heartbeat says this is the right firmware and frame, else why not."""
