"""Where the ROV's dead-reckoned frame sits in the plan frame: registered at rest, then watched.

A BlueROV2 has no absolute position: its autopilot dead-reckons LOCAL_POSITION_NED from
where its EKF started, and CoralGuide maps that frame into the plan's (``hardware.frames``).
Registration fixes that map, and it is only as good as the moment it is taken, so:

- **At rest only.** ``start`` and ``N,E`` ("the ROV is there now") wait, bounded in vehicle
  time, until the ROV's own velocity over ground (its DVL-aided EKF) stays below
  ``rest_speed_m_s`` for ``rest_hold_s``; a ROV still drifting when the wait ends is a
  blocking preflight failure that says how fast it moves and what to do instead.
- **Two beliefs must agree.** The ROV's EKF origin gives a second map. A ``start``/``N,E``
  registration more than ``origin_tolerance_m`` from it is refused unless the operator
  accepts it at the ``registration`` gate (``--yes`` does not; see ``mission.flight``).
- **Each registration carries its uncertainty**: ``sigma_m``, the 1-sigma of the horizontal
  position it asserts (the operator's placement for ``start``/``N,E``; None for ``origin``,
  whose accuracy is whoever set the origin's).
- **Watched afterwards.** ``TrackWatch`` integrates the ROV's reported velocity from the
  registration on; right before arming and before the plan starts, the executor asks whether
  the autopilot's position (what the executor believes) still agrees with where that track
  puts the ROV: an EKF reset, a reboot or a replaced frame map shows up there.

See docs/user-guide.md (registration) for the operator's side.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Callable

import numpy as np

from hardware.frames import FrameMap
from hardware.telemetry import VehicleState
from hardware.vehicle import VehicleAdapter

REGISTRATION_FIXES = ("put the ROV at its plan start and let it settle", "--auv-registration origin (trust its EKF origin)",
                      "--auv-registration N,E (where it is now, plan metres)", "--auv-registration ugps (Water Linked UGPS)")


@dataclass(frozen=True)
class RegistrationOptions:
    """How carefully the ROV is registered. Speeds m/s, times vehicle seconds, distances m."""

    rest_speed_m_s: float = 0.03  # horizontal speed over ground below which the ROV is at rest
    rest_hold_s: float = 2.0  # ... for this long
    rest_timeout_s: float = 30.0  # wait at most this long for it to come to rest
    origin_tolerance_m: float = 1.0  # start / N,E against the EKF origin's map
    placement_sigma_m: float = 0.25  # 1-sigma of "it is at its start" (the operator's placement)
    track_tolerance_m: float = 0.5  # the track check's floor ...
    track_tolerance_per_m: float = 0.05  # ... plus this fraction of the distance travelled since


@dataclass(frozen=True)
class Registration:
    """One registration: the map it set, how, its 1-sigma (None: not known to CoralGuide),
    the ROV's local and plan positions at that moment, and the gap to the origin's map."""

    how: str
    frame_map: FrameMap
    sigma_m: float | None
    local_ned: np.ndarray
    plan_ned: np.ndarray
    vehicle_time_s: float | None
    origin_gap_m: float | None
    text: str

    def describe(self) -> str:
        sigma = f"±{self.sigma_m:.2f} m" if self.sigma_m is not None else "± unknown (the origin's setter's accuracy)"
        return f"{self.how} {sigma}: {self.text}"


@dataclass(frozen=True)
class RestResult:
    at_rest: bool
    speed_m_s: float | None  # the horizontal speed over ground when the wait ended
    waited_s: float


def horizontal_speed_m_s(state: VehicleState) -> float | None:
    v = state.local_velocity_ned
    return None if v is None else float(math.hypot(float(v[0]), float(v[1])))


def wait_at_rest(adapter: VehicleAdapter, options: RegistrationOptions) -> RestResult:
    """Wait (at most ``rest_timeout_s`` of vehicle time) for the ROV to stay at rest over ground."""
    since: list[float | None] = [None]
    first: list[float | None] = [None]
    last_speed: list[float | None] = [None]

    def resting(state: VehicleState) -> bool:
        t, speed = state.local_time_s, horizontal_speed_m_s(state)
        last_speed[0] = speed
        if t is None or speed is None:
            return False
        first[0] = t if first[0] is None else first[0]
        if speed >= options.rest_speed_m_s:
            since[0] = None
            return False
        since[0] = t if since[0] is None else since[0]
        return t - since[0] >= options.rest_hold_s

    state = adapter.wait_vehicle_s(resting, options.rest_timeout_s + options.rest_hold_s, poll_s=0.02)
    now = adapter.state().local_time_s
    waited = (now - first[0]) if now is not None and first[0] is not None else 0.0
    return RestResult(state is not None, last_speed[0], waited)


def moving_text(rest: RestResult, options: RegistrationOptions, what: str) -> str:
    speed = "unknown" if rest.speed_m_s is None else f"{rest.speed_m_s:.2f} m/s"
    return (f"the ROV still moves over ground ({speed} by its own DVL/EKF velocity, at rest is below "
            f"{options.rest_speed_m_s:g} m/s for {options.rest_hold_s:g} s) after {rest.waited_s:.0f} s of waiting: "
            f"registering it {what} now would carry that drift into the whole mission. Fixes: "
            + "; ".join(REGISTRATION_FIXES))


def disagreement_text(registration: Registration, by_origin: FrameMap, options: RegistrationOptions) -> str:
    """The two positions the ROV's beliefs give now, and the fixes."""
    local = registration.local_ned
    asserted = registration.frame_map.to_plan(local)
    by_origin_plan = by_origin.to_plan(local)
    return (f"{registration.how} registration puts the ROV at plan N {asserted[0]:.2f} E {asserted[1]:.2f} m, its EKF origin's map at "
            f"N {by_origin_plan[0]:.2f} E {by_origin_plan[1]:.2f} m: {registration.origin_gap_m:.2f} m apart (tolerance "
            f"{options.origin_tolerance_m:g} m). One of them is wrong. Fixes: " + "; ".join(REGISTRATION_FIXES))


@dataclass(frozen=True)
class TrackAgreement:
    """The executor's belief (the autopilot's position mapped to the plan) against the ROV's own
    track since registration; horizontal metres."""

    gap_m: float
    tolerance_m: float
    travelled_m: float
    belief_ned: np.ndarray
    track_ned: np.ndarray
    jumps: int = 0  # position steps its velocity did not account for (EKF resets)
    rebooted: bool = False  # its clock ran backwards since registration

    @property
    def ok(self) -> bool:
        return self.gap_m <= self.tolerance_m and not self.rebooted

    def text(self, when: str) -> str:
        verdict = "agree" if self.ok else "DISAGREE"
        return (f"{when}: the ROV's belief N {self.belief_ned[0]:.2f} E {self.belief_ned[1]:.2f} m and its own track since "
                f"registration N {self.track_ned[0]:.2f} E {self.track_ned[1]:.2f} m {verdict} ({self.gap_m:.2f} m, tolerance "
                f"{self.tolerance_m:.2f} m after {self.travelled_m:.1f} m travelled, {self.jumps} jumps)"
                + ("; it rebooted since: its dead-reckoned frame is gone, register it again" if self.rebooted else ""))


class TrackWatch:
    """The ROV's own track since registration, message by message (the adapter's telemetry, on
    the link's thread).

    Each step of the autopilot's local position is compared with what its reported velocity
    says it moved. The track follows the positions, except across a **jump**: a step more than
    ``jump_m`` from its velocity's (an EKF reset, a position source snapping it) is replaced by
    the velocity's, and counted. A steady correction of a real EKF (a fix nudging the position a
    few centimetres a step) is not a jump; a reset of tens of centimetres is. Gaps of more than
    ``max_gap_s`` follow the positions (nothing to judge them by), and a vehicle clock running
    backwards is a reboot: its dead-reckoned frame is gone. So the belief and the track part
    only by jumps, a reboot or a map replaced behind the registration's back.
    """

    def __init__(self, adapter: VehicleAdapter, registration: Registration, options: RegistrationOptions,
                 *, max_gap_s: float = 1.0, jump_m: float = 0.3) -> None:
        self.adapter = adapter
        self.registration = registration
        self.options = options
        self.max_gap_s = max_gap_s
        self.jump_m = jump_m
        self._lock = threading.Lock()
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None  # time, local position, velocity
        self._track = np.zeros(2)
        self._travelled = 0.0
        self.bridged = 0
        self.jumps = 0
        self.rebooted = False
        self._active = True
        state = adapter.state()
        if state.local_time_s is not None and state.local_position_ned is not None and state.local_velocity_ned is not None:
            self._last = (state.local_time_s, np.asarray(registration.local_ned[:2], float), np.asarray(state.local_velocity_ned[:2], float))
        adapter.telemetry.on_update(self._on_update)

    def close(self) -> None:
        self._active = False

    def _on_update(self, msg_type: str) -> None:
        if not self._active or msg_type != "LOCAL_POSITION_NED":
            return
        state = self.adapter.state()
        t, p, v = state.local_time_s, state.local_position_ned, state.local_velocity_ned
        if t is None or p is None or v is None:
            return
        p, v = np.asarray(p[:2], float), np.asarray(v[:2], float)
        with self._lock:
            if self._last is not None:
                t0, p0, v0 = self._last
                dt = t - t0
                if dt < -1.0:
                    self.rebooted = True
                if dt <= 0:
                    return
                step = p - p0
                if dt > self.max_gap_s:
                    self.bridged += 1
                else:
                    by_velocity = 0.5 * (v0 + v) * dt
                    if float(np.linalg.norm(step - by_velocity)) > self.jump_m:
                        self.jumps += 1
                        step = by_velocity
                self._track += step
                self._travelled += float(np.linalg.norm(step))
            self._last = (t, p, v)

    def shift(self, step_ne: np.ndarray) -> None:
        """The map was corrected by ``step_ne`` (north, east m; ``mission.executor.ugps``): the belief moves
        by it on purpose, and so does the track it is checked against."""
        with self._lock:
            self._track += np.asarray(step_ne, float)[:2]

    def agreement(self, state: VehicleState | None = None) -> TrackAgreement | None:
        """Belief against track now (None until the ROV has a mapped position)."""
        state = state or self.adapter.state()
        if state.position_plan_ned is None:
            return None
        with self._lock:
            track = np.asarray(self.registration.plan_ned[:2], float) + self._track
            travelled, jumps, rebooted = self._travelled, self.jumps, self.rebooted
        belief = np.asarray(state.position_plan_ned[:2], float)
        tolerance = self.options.track_tolerance_m + self.options.track_tolerance_per_m * travelled
        return TrackAgreement(float(np.linalg.norm(belief - track)), tolerance, travelled, belief, track, jumps, rebooted)




class RegistrationKeeper:
    """The ROV's registration on record, with its uncertainty, and watched (the executor's).

    ``event(kind, text, level, vehicle, **data)`` publishes: each registration and each check
    is a ``registration`` event (``how``, ``sigma_m``, ``offset_ned``, ``shift_m``; a check's
    ``check``, ``gap_m``, ``tolerance_m``, ``ok``).
    """

    def __init__(self, adapter: VehicleAdapter, options: RegistrationOptions, event: Callable[..., None]) -> None:
        self.adapter = adapter
        self.options = options
        self._event = event
        self.current: Registration | None = None
        self.track: TrackWatch | None = None

    def registered(self, registration: Registration, track: TrackWatch | None = None) -> None:
        """On record, and watched: by ``track`` (started when it was taken) or from now on."""
        self.current = registration
        level = "info" if registration.how != "keep" else "warning"
        self._event("registration", f"ROV registered {registration.describe()}", level, "auv", how=registration.how,
                    sigma_m=registration.sigma_m, offset_ned=list(registration.frame_map.offset_ned), shift_m=registration.origin_gap_m)
        if self.track is not None and self.track is not track:
            self.track.close()
        self.track = track or TrackWatch(self.adapter, registration, self.options)

    def shift(self, step_ne: np.ndarray) -> None:
        """The map was corrected on purpose (``mission.executor.ugps``): so is the track it is checked against."""
        if self.track is not None:
            self.track.shift(step_ne)

    def problem(self, when: str) -> str | None:
        """Why the registration no longer holds ``when`` (the belief against the ROV's own track), or None."""
        if self.track is None:
            return None
        agreement = self.track.agreement()
        if agreement is None:
            return f"{when}: the ROV reports no position to check its registration by"
        text = agreement.text(when)
        self._event("registration", text, "info" if agreement.ok else "error", "auv", check=when, gap_m=agreement.gap_m,
                    tolerance_m=agreement.tolerance_m, ok=agreement.ok)
        return None if agreement.ok else f"registration no longer holds: {text}"
