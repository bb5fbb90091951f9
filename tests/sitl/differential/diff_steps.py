"""Playing differential steps on one vehicle's link and recording what it answered.

``play(link, step, budget)`` acts (a MAVLink exchange, a motion, a silence), watches for
``step.window_s`` of the vehicle's clock and returns an ``Answer``: the COMMAND_ACK (or
MISSION_ACK) result, the mode and arming at the end, the STATUSTEXTs matching the step's
patterns, where the vehicle went by SIM_STATE truth (``moved_ned``, plan-frame metres),
message rates, and a kind-specific ``value``. Nothing here knows which simulator is on the
other end: the same bytes go to the built-in simulator and to real SITL.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from pymavlink import mavutil

from diff_link import LinkTimeout, ProbeLink, Text
from diff_scenarios import Step

M = mavutil.mavlink
SUB_MODES = {**{v: k for k, v in mavutil.mode_mapping_sub.items()}, "MOTORDETECT": 20, "SURFTRAK": 21}
ROVER_MODES = {v: k for k, v in mavutil.mode_mapping_rover.items()}
# SET_POSITION_TARGET type_mask presets (POSITION_TARGET_TYPEMASK)
MASKS = {
    "POS": 0x0DF8,  # position only, yaw and yaw rate ignored
    "VEL": 0x0DC7,  # velocity only
    "POSVEL": 0x0DC0,  # position and velocity
    "POS_YAW": 0x09F8,  # position and yaw
    "VEL_YAW": 0x09C7,  # velocity and yaw
    "POSVEL_YAW": 0x09C0,
    "YAW_RATE": 0x05FF,  # yaw rate only
    "VEL_YAW_RATE": 0x05C7,  # velocity and yaw rate
    "YAW": 0x09FF,  # yaw only
    "POS_ACCEL": 0x0C38,  # position and acceleration (accel not ignored)
    "POSVELACC": 0x0C00,  # everything but yaw and yaw rate
}
STARVED_S = 5.0  # vehicle seconds without our heartbeat that make a step unreliable (harness failsafes: 10-15 s)
HEARTBEAT_WAIT_S = 1.5  # vehicle seconds: HEARTBEAT comes at 1 Hz


@dataclass
class Answer:
    """What one simulator answered to one step (None: that part did not apply or never came)."""

    ack: int | None = None
    mode: str | None = None
    armed: bool | None = None
    texts: list[str] = field(default_factory=list)
    moved_ned: list[float] | None = None
    rates_hz: dict[str, float] | None = None
    value: Any = None
    time_s: float | None = None
    all_texts: list[str] = field(default_factory=list)  # every STATUSTEXT of the window (reported, not judged)
    start_s: float = 0.0
    end_s: float = 0.0
    error: str | None = None  # the step could not be played: why
    wall_s: float = 0.0  # how long it took (wall seconds)
    gcs_gap_s: float = 0.0  # the longest stretch without our heartbeat, vehicle seconds (see ProbeLink)


@dataclass(frozen=True)
class Budget:
    """Wall-clock bounds: a generous multiple of the simulated time a wait needs at ``speedup``."""

    speedup: float
    slack_s: float = 30.0

    def wall_s(self, vehicle_s: float) -> float:
        return self.slack_s + 6.0 * vehicle_s / max(self.speedup, 1.0)


def mode_number(link: ProbeLink, name: str) -> int:
    table = SUB_MODES if link.sub else ROVER_MODES
    if name not in table:
        raise ValueError(f"no mode {name!r} for {'ArduSub' if link.sub else 'ArduRover'}; use one of {sorted(table)}")
    return table[name]


def mode_name(link: ProbeLink, number: int | None) -> str | None:
    if number is None:
        return None
    table = SUB_MODES if link.sub else ROVER_MODES
    return next((k for k, v in table.items() if v == number), str(number))


def _enum(prefix: str, name: str | int) -> int:
    if isinstance(name, int):
        return name
    full = name if name.startswith(prefix) else prefix + name
    value = getattr(M, full, None)
    if value is None:
        raise ValueError(f"unknown {prefix}* name {name!r}")
    return int(value)


def _message_id(name: str | int) -> int:
    return _enum("MAVLINK_MSG_ID_", name)


def _matched(texts: list[Text], patterns: tuple[str, ...]) -> list[str]:
    """The matched parts of the texts any pattern matches: sorted, each once."""
    out = set()
    for pattern in patterns:
        for t in texts:
            m = re.search(pattern, t.text)
            if m:
                out.add(m.group(0))
    return sorted(out)


def _ack(link: ProbeLink, since_s: float, command: int, budget: Budget, window_s: float) -> int | None:
    """The result of the first ACK of ``command`` since ``since_s``; None if none came within
    the window (at least 1 s of the vehicle's clock)."""
    limit_s = since_s + max(window_s, 1.0)

    def probe() -> int | None:
        acks = link.acks_since(since_s, command)
        if acks:
            return acks[0].result
        return -1 if link.time_s > limit_s else None

    try:
        result = link.wait_for(f"COMMAND_ACK {command}", probe, budget.wall_s(max(window_s, 1.0)))
    except LinkTimeout:
        return None
    return None if result == -1 else result


def _finish(link: ProbeLink, step: Step, answer: Answer, start_s: float, budget: Budget) -> Answer:
    """Watch the rest of the window, then fill in the state and texts."""
    end = start_s + step.window_s
    link.wait_for(f"vehicle time {end:.1f} s", lambda: link.time_s >= end, budget.wall_s(step.window_s))
    # the mode and arming at the end are those of a HEARTBEAT sent after it (1 Hz)
    link.wait_for("a HEARTBEAT after the window", lambda: link.count_between("HEARTBEAT", end, 1e12) > 0,
                  budget.wall_s(HEARTBEAT_WAIT_S))
    texts = link.texts_between(start_s, end)
    mode, armed = link.state()
    answer.mode = mode_name(link, mode)
    answer.armed = armed
    answer.texts = _matched(texts, step.texts)
    answer.all_texts = [t.text for t in texts]
    answer.start_s, answer.end_s = start_s, end
    wall0 = link.step_wall_start_s
    answer.wall_s = round(time.monotonic() - wall0, 2)
    if link.heartbeat:
        answer.gcs_gap_s = round(link.keepalive_gap_s(start_s, answer.end_s, wall0, time.monotonic()), 2)
        if answer.gcs_gap_s > STARVED_S:
            answer.error = (f"the ground station fell behind: {answer.gcs_gap_s:.1f} s of vehicle time without a "
                            f"heartbeat from it (the machine is too loaded for speed-up {budget.speedup:g})")
    return answer


def _moved(link: ProbeLink, start_s: float, end_s: float) -> list[float] | None:
    a, b = link.truth_at(start_s), link.truth_at(end_s)
    if a is None or b is None:
        return None
    return [round(float(v), 3) for v in b[0] - a[0]]


# ---------------------------------------------------------------------- the kinds


def _connect(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    link.wait_for("an autopilot heartbeat", lambda: link.mode is not None and link.time_s >= 0, budget.wall_s(5.0))
    _want_truth(link, budget)
    start = link.time_s
    answer = _finish(link, step, Answer(), start, budget)
    answer.value = {"type": link.mav_type, "autopilot": link.autopilot}
    return answer


def _want_truth(link: ProbeLink, budget: Budget) -> None:
    """SIM_STATE (the simulator's truth) at 10 Hz: asked until it is acknowledged (a binary
    just started may not take it at once)."""
    for _ in range(5):
        since = link.time_s
        link.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SIM_STATE, 100_000)
        if _ack(link, since, M.MAV_CMD_SET_MESSAGE_INTERVAL, budget, 1.0) == M.MAV_RESULT_ACCEPTED:
            return


def _sleep(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    start = link.time_s
    link.wait_vehicle_s(float(step.get("for_s")), budget.wall_s(float(step.get("for_s"))))
    return _finish(link, step, Answer(), start, budget)


def _set_origin(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    """SET_GPS_GLOBAL_ORIGIN where the vehicle is (by truth, on the surface): what a ground
    station does for a ROV without GPS. ``value``: whether a GPS_GLOBAL_ORIGIN came back and
    how far (m) from where it was sent."""
    truth = link.wait_for("SIM_STATE", link.latest_truth, budget.wall_s(5.0))
    ned = truth[0].copy()
    ned[2] = 0.0
    lat, lon, alt = link.to_geodetic(ned)
    start = link.time_s
    link.send(lambda mav: mav.set_gps_global_origin_send(link.sysid, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                          int(round(alt * 1000)), 0))
    answer = _finish(link, step, Answer(), start, budget)
    got = [m for m in [link.rec.latest.get("GPS_GLOBAL_ORIGIN")] if m is not None and link.count_between(
        "GPS_GLOBAL_ORIGIN", start, answer.end_s) > 0]
    if got:
        where = link.to_plan(got[0].latitude * 1e-7, got[0].longitude * 1e-7, got[0].altitude / 1000.0)
        answer.value = {"origin": True, "off_m": round(float(np.linalg.norm(where - ned)), 1)}
    else:
        answer.value = {"origin": False}
    return answer


def _wait_position(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    """Wait until EKF_STATUS_REPORT says the EKF has an absolute horizontal position and is not
    in constant-position mode (what a ground station waits for before GUIDED and arming);
    ``time_s`` is the vehicle time of the first report that said so."""
    timeout = float(step.get("timeout_s", 90.0))
    start = link.time_s
    reached = link.wait_for("an EKF absolute position", lambda: link.ekf_position_since_s, budget.wall_s(timeout))
    answer = _finish(link, step, Answer(), link.time_s, budget)
    answer.time_s = round(reached, 1)
    answer.start_s = start
    return answer


def _set_mode(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    start = link.time_s
    link.command(M.MAV_CMD_DO_SET_MODE, 1, mode_number(link, str(step.get("mode"))))
    answer = Answer(ack=_ack(link, start, M.MAV_CMD_DO_SET_MODE, budget, step.window_s))
    return _finish(link, step, answer, start, budget)


def _arm(link: ProbeLink, step: Step, budget: Budget, arm: bool) -> Answer:
    start = link.time_s
    magic = (2989 if arm else 21196) if step.get("force", False) else 0
    link.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1 if arm else 0, magic)
    answer = Answer(ack=_ack(link, start, M.MAV_CMD_COMPONENT_ARM_DISARM, budget, step.window_s))
    return _finish(link, step, answer, start, budget)


def _command(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    command = _enum("MAV_CMD_", step.get("command"))
    params = [float(p) for p in step.get("params", [])]
    start = link.time_s
    frame = step.get("int_frame")
    if frame is not None:  # COMMAND_INT: params 5, 6 are lat/lon * 1e7
        p = params + [0.0] * (7 - len(params))
        link.send(lambda mav: mav.command_int_send(link.sysid, 1, _enum("MAV_FRAME_", frame), command, 0, 0,
                                                   *p[:4], int(p[4]), int(p[5]), p[6]))
    else:
        link.command(command, *params)
    answer = Answer(ack=_ack(link, start, command, budget, step.window_s))
    answer = _finish(link, step, answer, start, budget)
    expect = step.get("expect_message")
    if expect:
        answer.value = {expect: link.count_between(expect, start, answer.end_s) > 0}
    return answer


def _param_read(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    names = [str(n) for n in step.get("names")]
    start = link.time_s
    for name in names:
        link.send(lambda mav, n=name: mav.param_request_read_send(link.sysid, 1, n.encode(), -1))
    answer = _finish(link, step, Answer(), start, budget)
    values: dict[str, float | None] = {}
    with link._lock:  # noqa: SLF001 - the link's own record
        for name in names:
            got = [v for t, v, _ in link.rec.params.get(name, []) if t >= start]
            values[name] = round(got[-1], 4) if got else None
    answer.value = values
    return answer


def _param_set(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    name, value = str(step.get("name")), float(step.get("value"))
    start = link.time_s
    link.send(lambda mav: mav.param_set_send(link.sysid, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32))
    answer = _finish(link, step, Answer(), start, budget)
    with link._lock:  # noqa: SLF001
        got = [v for t, v, _ in link.rec.params.get(name, []) if t >= start]
    answer.value = {name: round(got[-1], 4) if got else None}
    return answer


def _target(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    """SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT: ``offset_ned`` is the displacement wanted,
    expressed in plan NED whatever the frame (the harness turns it into the frame's own
    coordinates from what the vehicle reports); ``repeat_hz`` re-sends it during the window."""
    send = _target_sender(link, step)
    start = link.time_s
    repeat = step.get("repeat_hz")
    send()
    if repeat:
        period = 1.0 / float(repeat)
        end = start + step.window_s
        last = [start]

        def resend() -> bool:
            if link.time_s >= end:
                return True
            if link.time_s - last[0] >= period:
                last[0] = link.time_s
                send()
            return False

        link.wait_for("the end of the re-sent target's window", resend, budget.wall_s(step.window_s), poll_s=0.005)
    answer = _finish(link, step, Answer(), start, budget)
    answer.moved_ned = _moved(link, start, answer.end_s)
    a, b = link.truth_at(start), link.truth_at(answer.end_s)
    if a is not None and b is not None:
        answer.value = {"yaw_change_deg": round(math.degrees(math.remainder(b[1] - a[1], 2 * math.pi)), 1)}
    return answer


def _target_sender(link: ProbeLink, step: Step) -> Callable[[], None]:
    message = str(step.get("message"))
    frame_name = str(step.get("frame"))
    frame = _enum("MAV_FRAME_", frame_name)
    mask_spec = step.get("mask")
    mask = MASKS[mask_spec] if isinstance(mask_spec, str) else int(mask_spec)
    offset = np.array(step.get("offset_ned", [0.0, 0.0, 0.0]), dtype=float)
    vel = np.array(step.get("velocity_ned", [0.0, 0.0, 0.0]), dtype=float)
    acc = np.array(step.get("accel_ned", [0.0, 0.0, 0.0]), dtype=float)
    yaw = math.radians(float(step.get("yaw_deg", 0.0)))
    yaw_rate = math.radians(float(step.get("yaw_rate_deg_s", 0.0)))
    latest = link.rec.latest
    att = link.wait_for("ATTITUDE", lambda: latest.get("ATTITUDE"), 30.0)
    heading = float(att.yaw)
    body = frame_name.startswith("BODY")

    def to_body(v: np.ndarray) -> np.ndarray:
        c, s = math.cos(heading), math.sin(heading)
        return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]])

    if message == "LOCAL_NED":
        if frame_name == "LOCAL_NED":
            local = link.wait_for("LOCAL_POSITION_NED", lambda: latest.get("LOCAL_POSITION_NED"), 30.0)
            pos = np.array([local.x, local.y, local.z]) + offset
        else:
            pos = to_body(offset) if body else offset
        v = to_body(vel) if body else vel
        a = to_body(acc) if body else acc
        x, y, z = (float(p) for p in pos)

        def send() -> None:
            link.send(lambda mav: mav.set_position_target_local_ned_send(
                0, link.sysid, 1, frame, mask, x, y, z, *(float(c) for c in v), *(float(c) for c in a), yaw, yaw_rate))

        return send
    if message != "GLOBAL_INT":
        raise ValueError(f"step {step.id}: message {message!r}; use LOCAL_NED or GLOBAL_INT")
    gpi = link.wait_for("GLOBAL_POSITION_INT", lambda: latest.get("GLOBAL_POSITION_INT"), 30.0)
    here = link.to_plan(gpi.lat * 1e-7, gpi.lon * 1e-7, gpi.alt / 1000.0)
    lat, lon, alt_amsl = link.to_geodetic(here + offset)
    relative = gpi.relative_alt / 1000.0 - float(offset[2])
    alt = {"GLOBAL_INT": alt_amsl, "GLOBAL": alt_amsl}.get(frame_name, relative)
    if step.get("alt_from") == "zero":
        alt = -float(offset[2])
    lat_int, lon_int = int(round(lat * 1e7)), int(round(lon * 1e7))

    def send_global() -> None:
        link.send(lambda mav: mav.set_position_target_global_int_send(
            0, link.sysid, 1, frame, mask, lat_int, lon_int, alt, *(float(c) for c in vel), *(float(c) for c in acc),
            yaw, yaw_rate))

    return send_global


def _streams(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    start = link.time_s
    answer = _finish(link, step, Answer(), start, budget)
    span = max(answer.end_s - start, 1e-3)
    answer.rates_hz = {m: round(link.count_between(m, start, answer.end_s) / span, 2) for m in step.get("messages")}
    return answer


def _data_stream(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    """REQUEST_DATA_STREAM (``stream``: a MAV_DATA_STREAM name, ``rate_hz``; 0 stops it),
    then the rates of ``messages`` over the window after half a second to settle."""
    stream = _enum("MAV_DATA_STREAM_", step.get("stream"))
    rate = int(step.get("rate_hz"))
    start = link.time_s
    link.send(lambda mav: mav.request_data_stream_send(link.sysid, 1, stream, rate, 1 if rate > 0 else 0))
    _want_truth(link, budget)  # the truth stays at 10 Hz
    settle = link.time_s + 0.5
    link.wait_for("the new rates to settle", lambda: link.time_s >= settle, budget.wall_s(1.0))
    answer = _finish(link, step, Answer(), settle, budget)
    span = max(answer.end_s - settle, 1e-3)
    answer.rates_hz = {m: round(link.count_between(m, settle, answer.end_s) / span, 2) for m in step.get("messages")}
    answer.start_s = start
    return answer


def _message_interval(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    name = str(step.get("message"))
    start = link.time_s
    link.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, _message_id(name), float(step.get("interval_us")))
    ack = _ack(link, start, M.MAV_CMD_SET_MESSAGE_INTERVAL, budget, 1.0)
    settle = link.time_s + 0.5
    link.wait_for("the new interval to settle", lambda: link.time_s >= settle, budget.wall_s(1.0))
    answer = _finish(link, step, Answer(ack=ack), settle, budget)
    span = max(answer.end_s - settle, 1e-3)
    answer.rates_hz = {name: round(link.count_between(name, settle, answer.end_s) / span, 2)}
    answer.start_s = start
    return answer


def _mission_exchange(link: ProbeLink, start_s: float) -> list[tuple[float, Any]]:
    with link._lock:  # noqa: SLF001
        return [(t, m) for t, m in link.rec.mission if t >= start_s]


def _mission_upload(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    """MISSION_COUNT, then each item the vehicle asks for (as MISSION_ITEM_INT, or MISSION_ITEM
    with ``use_int = false``); item 0 is home. ``value``: the requests (kind, seq) in order
    and the MISSION_ACK type."""
    items = [dict(i) for i in step.get("items")]
    use_int = bool(step.get("use_int", True))
    gpi = link.wait_for("GLOBAL_POSITION_INT", lambda: link.rec.latest.get("GLOBAL_POSITION_INT"), 30.0)
    here = link.to_plan(gpi.lat * 1e-7, gpi.lon * 1e-7, gpi.alt / 1000.0)
    start = link.time_s
    link.send(lambda mav: mav.mission_count_send(link.sysid, 1, len(items), 0))
    served: list[list[Any]] = []
    deadline_s = start + step.window_s + 10.0

    def pump() -> Any:
        for t, msg in _mission_exchange(link, start):
            kind = msg.get_type()
            if kind == "MISSION_ACK":
                return msg
            if kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT") and [kind, msg.seq, t] not in served:
                served.append([kind, msg.seq, t])
                _send_item(link, items, msg.seq, here, use_int)
        return -1 if link.time_s > deadline_s else None

    ack = link.wait_for("MISSION_ACK", pump, budget.wall_s(step.window_s + 10.0))
    answer = _finish(link, step, Answer(), start, budget)
    answer.ack = None if ack == -1 else int(ack.type)
    answer.value = {"requests": [[k, s] for k, s, _ in served], "ack": answer.ack}
    return answer


def _send_item(link: ProbeLink, items: list[dict[str, Any]], seq: int, here: np.ndarray, use_int: bool) -> None:
    if not 0 <= seq < len(items):
        return
    item = items[seq]
    command = _enum("MAV_CMD_", item.get("command", "NAV_WAYPOINT"))
    frame = _enum("MAV_FRAME_", item.get("frame", "GLOBAL_RELATIVE_ALT"))
    north, east, down = (float(v) for v in item.get("offset_ned", [0.0, 0.0, 0.0]))
    lat, lon, _ = link.to_geodetic(here + np.array([north, east, 0.0]))
    params = [float(p) for p in item.get("params", [0, 0, 0, 0])]
    if use_int:
        link.send(lambda mav: mav.mission_item_int_send(link.sysid, 1, seq, frame, command, 0, 1, *params,
                                                        int(round(lat * 1e7)), int(round(lon * 1e7)), -down, 0))
    else:
        link.send(lambda mav: mav.mission_item_send(link.sysid, 1, seq, frame, command, 0, 1, *params,
                                                    lat, lon, -down, 0))


def _mission_download(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    start = link.time_s
    link.send(lambda mav: mav.mission_request_list_send(link.sysid, 1, 0))
    count = link.wait_for("MISSION_COUNT", lambda: next(
        (m.count for t, m in _mission_exchange(link, start) if m.get_type() == "MISSION_COUNT"), None),
        budget.wall_s(step.window_s + 5.0))
    items = []
    for seq in range(count):
        asked = link.time_s
        link.send(lambda mav, s=seq: mav.mission_request_int_send(link.sysid, 1, s, 0))
        item = link.wait_for(f"MISSION_ITEM_INT {seq}", lambda s=seq, a=asked: next(
            (m for t, m in _mission_exchange(link, a) if m.get_type() == "MISSION_ITEM_INT" and m.seq == s), None),
            budget.wall_s(5.0))
        items.append([item.seq, item.command, item.frame])
    link.send(lambda mav: mav.mission_ack_send(link.sysid, 1, 0, 0))
    answer = _finish(link, step, Answer(), start, budget)
    if step.get("home") == "either":
        # item 0 is home, written back whenever the firmware re-sets home: only the rest is judged
        answer.value = {"items_after_home": [i for i in items if i[0] > 0], "count_after_home": max(count - 1, 0)}
    else:
        answer.value = {"count": count, "items": items}
    return answer


def _mission_clear(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    start = link.time_s
    link.send(lambda mav: mav.mission_clear_all_send(link.sysid, 1, 0))
    ack = link.wait_for("MISSION_ACK", lambda: next(
        (m.type for t, m in _mission_exchange(link, start) if m.get_type() == "MISSION_ACK"), None),
        budget.wall_s(step.window_s + 5.0))
    answer = _finish(link, step, Answer(ack=int(ack)), start, budget)
    answer.value = {"ack": int(ack)}
    return answer


def _silence(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    """No GCS heartbeat (``heartbeat = false``) and/or no pilot input (``pilot = false``) for
    the window; both come back when the next step starts (``play``), so that what the vehicle
    says on their return falls in that step's window and not between two steps."""
    link.resume_after_silence = (True, link.pilot)
    start = link.time_s
    if not step.get("heartbeat", True):
        link.heartbeat = False
    if not step.get("pilot", True):
        link.pilot = None
    return _finish(link, step, Answer(), start, budget)


def _disconnect(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    """Close the TCP connection, stay away ``for_s`` vehicle seconds (judged from the clock
    seen after reconnecting), reconnect, then watch the window."""
    away = float(step.get("for_s"))
    before = link.time_s
    wall0 = time.monotonic()
    t0 = link.time_s
    rate = _achieved_speed(link)
    link.close()
    time.sleep(away / rate)
    link.open()
    link.wait_for("the clock after reconnecting", lambda: link.time_s > t0 + 0.5, budget.wall_s(5.0))
    while link.time_s - before < away and time.monotonic() - wall0 < budget.wall_s(away):
        time.sleep(0.01)  # the simulator ran slower than it did before: the window starts later
    answer = _finish(link, step, Answer(), link.time_s, budget)
    answer.value = {"away_s_at_least": away, "away_s": round(answer.start_s - before, 1)}
    answer.texts = _matched(link.texts_between(before, answer.end_s), step.texts)
    return answer


def _achieved_speed(link: ProbeLink, span_wall_s: float = 0.5) -> float:
    t0, w0 = link.time_s, time.monotonic()
    time.sleep(span_wall_s)
    speed = (link.time_s - t0) / (time.monotonic() - w0)
    return max(speed, 0.5)


def _pilot(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    """Hold a pilot input for the window (sub: MANUAL_CONTROL x, y, z, r; boat: RC override
    {channel: pwm}), then neutral again."""
    pilot = link.pilot
    raw = step.get("input")
    link.pilot = tuple(int(v) for v in raw) if isinstance(raw, list) else {int(k): int(v) for k, v in dict(raw).items()}
    start = link.time_s
    try:
        answer = _finish(link, step, Answer(), start, budget)
    finally:
        link.pilot = pilot
    answer.moved_ned = _moved(link, start, answer.end_s)
    return answer


PLAYERS: dict[str, Callable[[ProbeLink, Step, Budget], Answer]] = {
    "connect": _connect,
    "sleep": _sleep,
    "set_origin": _set_origin,
    "wait_position": _wait_position,
    "set_mode": _set_mode,
    "arm": lambda link, step, budget: _arm(link, step, budget, True),
    "disarm": lambda link, step, budget: _arm(link, step, budget, False),
    "command": _command,
    "param_read": _param_read,
    "param_set": _param_set,
    "target": _target,
    "streams": _streams,
    "message_interval": _message_interval,
    "data_stream": _data_stream,
    "mission_upload": _mission_upload,
    "mission_download": _mission_download,
    "mission_clear": _mission_clear,
    "silence": _silence,
    "disconnect": _disconnect,
    "pilot": _pilot,
}


def play(link: ProbeLink, step: Step, budget: Budget) -> Answer:
    """Play ``step`` on ``link``; a step that cannot be played returns an Answer with ``error``."""
    try:
        if step.do != "connect":
            link.sync(budget.wall_s(2.0))
        if link.resume_after_silence is not None:
            (link.heartbeat, link.pilot), link.resume_after_silence = link.resume_after_silence, None
        link.step_wall_start_s = time.monotonic()
        return PLAYERS[step.do](link, step, budget)
    except (LinkTimeout, ValueError, OSError) as exc:
        return Answer(error=f"{type(exc).__name__}: {exc}", start_s=link.time_s, end_s=link.time_s)
