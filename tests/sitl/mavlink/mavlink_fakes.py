"""Test doubles for the MAVLink personality: a kinematic vehicle and a stepped loop with a client.

``KinematicVehicle`` answers the ``Demand`` with a first-order velocity response (time
constant ``tau_s``) towards what each ControlKind asks for, so a position target is
approached, not jumped to. ``Loop`` steps vehicle and autopilot on a simulated clock
and collects what a real pymavlink client receives, without sleeping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from pymavlink import mavutil

from coralguide.geodesy import GeoPoint
from sitl.interface import ControlKind, Demand, DvlReading, GpsFix, SensorFrame, Truth
from sitl.mavlink.frames import SimFrame

ORIGIN = (47.0, 8.0, 0.0)


@dataclass
class KinematicVehicle:
    """First-order kinematic vehicle: velocity relaxes to the demanded one."""

    name: str = "auv"
    has_gps: bool = False
    has_dvl: bool = True
    start_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    max_speed_m_s: float = 1.0
    tau_s: float = 0.5
    gain_1_s: float = 0.8
    dvl_valid: bool = True
    gps_fix_type: int = 3
    time_s: float = 0.0
    demand: Demand = field(default_factory=Demand)
    demands_seen: list[ControlKind] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.position = np.array(self.start_ned, dtype=float)
        self.velocity = np.zeros(3)
        self.yaw = 0.0
        self._hold: np.ndarray | None = None
        self._kind: ControlKind | None = None
        self._frame = SimFrame(GeoPoint(*ORIGIN))

    def set_demand(self, demand: Demand) -> None:
        if demand.kind is not self._kind:
            self._kind = demand.kind
            self._hold = self.position.copy()
            self.demands_seen.append(demand.kind)
        self.demand = demand

    def _velocity_command(self) -> np.ndarray:
        d = self.demand
        limit = d.speed_limit_m_s or self.max_speed_m_s
        if not d.armed or d.kind in (ControlKind.IDLE, ControlKind.STOP):
            return np.zeros(3)
        if d.kind in (ControlKind.MANUAL, ControlKind.STABILIZE, ControlKind.DEPTH_HOLD):
            fwd, lat, down, _ = d.manual
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            v = self.max_speed_m_s * np.array([fwd * c - lat * s, fwd * s + lat * c, down])
            if d.kind is ControlKind.DEPTH_HOLD and d.depth_target_m is not None and abs(down) < 0.05:
                v[2] = self.gain_1_s * (d.depth_target_m - self.position[2])
            return v
        if d.kind is ControlKind.SURFACE:
            return np.array([0.0, 0.0, -0.5 if self.position[2] > 0.0 else 0.0])
        if d.kind is ControlKind.VELOCITY:
            v = np.zeros(3) if d.target_velocity_ned is None else np.asarray(d.target_velocity_ned, dtype=float)
            return _limit(v, limit)
        target = d.target_position_ned if d.kind in (ControlKind.POSITION, ControlKind.POSVEL) else None
        if target is None:
            target = self._hold
        v = self.gain_1_s * (np.asarray(target, dtype=float) - self.position)
        if d.kind is ControlKind.POSVEL and d.target_velocity_ned is not None:
            v = v + np.asarray(d.target_velocity_ned, dtype=float)
        return _limit(v, limit)

    def step(self, dt_s: float) -> None:
        command = self._velocity_command()
        self.velocity += (command - self.velocity) * min(1.0, dt_s / self.tau_s)
        self.position += self.velocity * dt_s
        if not self.has_dvl and self.has_gps:
            self.position[2] = 0.0
        self.time_s += dt_s

    def truth(self) -> Truth:
        return Truth(
            self.time_s, self.position.copy(), self.velocity.copy(), np.array([0.0, 0.0, self.yaw]),
            np.zeros(3), np.zeros(3),
        )

    def sensors(self) -> SensorFrame:
        gps = None
        if self.has_gps:
            where = self._frame.to_geodetic(self.position)
            gps = GpsFix(where.lat_deg, where.lon_deg, where.alt_m, self.velocity.copy(), self.gps_fix_type, 12, 0.8, 1.2)
        dvl = DvlReading(self.velocity.copy(), 5.0, self.dvl_valid, 0.01) if self.has_dvl else None
        depth = max(0.0, float(self.position[2]))
        return SensorFrame(
            self.time_s, np.array([0.0, 0.0, -9.80665]), np.zeros(3), np.array([0.2, 0.0, 0.4]),
            101325.0 + 9800.0 * depth, 18.0, 15.8, 2.5, 90, gps=gps, dvl=dvl,
        )


def _limit(v: np.ndarray, limit: float) -> np.ndarray:
    norm = float(np.linalg.norm(v[:2]))
    if norm > limit > 0:
        v = v.copy()
        v[:2] *= limit / norm
    return v


class Loop:
    """Steps a vehicle and its autopilot on a simulated clock; a pymavlink client talks to it."""

    def __init__(self, vehicle: KinematicVehicle, autopilot: Any, client: Any, dt_s: float = 0.02) -> None:
        self.vehicle = vehicle
        self.autopilot = autopilot
        self.client = client
        self.dt_s = dt_s
        self.now_s = 0.0
        self.received: list[Any] = []
        self.last_command_mark = 0
        self.on_step: list[Callable[[float], None]] = []

    def step(self, n: int = 1) -> list[Any]:
        """Advance ``n`` steps; returns the messages the client got meanwhile."""
        got: list[Any] = []
        for _ in range(n):
            self.now_s += self.dt_s
            for hook in self.on_step:
                hook(self.now_s)
            self.vehicle.step(self.dt_s)
            self.autopilot.update(self.now_s)
            got.extend(self.drain())
        return got

    def drain(self) -> list[Any]:
        got = []
        while True:
            msg = self.client.recv_match(blocking=False)
            if msg is None:
                break
            if msg.get_type() != "BAD_DATA":
                got.append(msg)
        self.received.extend(got)
        return got

    def mark(self) -> int:
        """Position in ``received`` to search from later (see ``run_until(since=...)``)."""
        return len(self.received)

    def run_until(self, predicate: Callable[[Any], bool], max_sim_s: float, *, since: int | None = None) -> Any | None:
        """First message satisfying ``predicate`` (already received after ``since``, or while stepping).

        None after ``max_sim_s`` of simulated time without one.
        """
        if since is not None:
            for msg in self.received[since:]:
                if predicate(msg):
                    return msg
        end = self.now_s + max_sim_s
        while self.now_s < end:
            for msg in self.step():
                if predicate(msg):
                    return msg
        return None

    def step_until(self, condition: Callable[[], bool], max_sim_s: float) -> bool:
        """Step until ``condition()`` holds; False after ``max_sim_s`` of simulated time."""
        end = self.now_s + max_sim_s
        while self.now_s < end:
            self.step()
            if condition():
                return True
        return False

    def collect(self, sim_s: float) -> list[Any]:
        """Everything received during ``sim_s`` of simulated time."""
        steps = max(1, int(round(sim_s / self.dt_s)))
        return self.step(steps)


def connect_client(url: str, *, source_system: int = 255) -> Any:
    """A pymavlink client for the endpoint's ``client_url``; it says hello so a udpin sim learns it."""
    conn = mavutil.mavlink_connection(url, source_system=source_system, source_component=190, dialect="ardupilotmega")
    conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return conn


def ack_for(command: int) -> Callable[[Any], bool]:
    """Predicate: the COMMAND_ACK of ``command``."""
    return lambda m: m.get_type() == "COMMAND_ACK" and m.command == command


def of_type(name: str, **fields: Any) -> Callable[[Any], bool]:
    """Predicate: a message of type ``name`` whose fields equal ``fields``."""
    return lambda m: m.get_type() == name and all(getattr(m, k) == v for k, v in fields.items())


def texts(messages: list[Any]) -> list[str]:
    """STATUSTEXT texts in order, chunked ones (same non-zero id) joined back together."""
    out: list[str] = []
    last_id = 0
    for m in messages:
        if m.get_type() != "STATUSTEXT":
            continue
        if m.id != 0 and m.id == last_id:
            out[-1] += m.text
        else:
            out.append(m.text)
        last_id = m.id
    return out


def command(loop: Loop, cmd: int, *params: float, target_system: int = 1, max_sim_s: float = 2.0) -> Any | None:
    """Send COMMAND_LONG ``cmd`` and return its COMMAND_ACK (None if none came)."""
    p = list(params) + [0.0] * (7 - len(params))
    loop.last_command_mark = loop.mark()
    loop.client.mav.command_long_send(target_system, 1, cmd, 0, *p)
    return loop.run_until(ack_for(cmd), max_sim_s)


def stream_manual_control(loop: Loop, target: int = 1, every_s: float = 0.1) -> Callable[[], None]:
    """Send neutral MANUAL_CONTROL on the simulated clock; returns a function that stops it."""
    state = {"next": 0.0, "on": True}

    def hook(now_s: float) -> None:
        if state["on"] and now_s >= state["next"]:
            state["next"] = now_s + every_s
            loop.client.mav.manual_control_send(target, 0, 0, 500, 0, 0)

    loop.on_step.append(hook)

    def stop() -> None:
        state["on"] = False

    return stop


def stream_heartbeats(loop: Loop, every_s: float = 1.0) -> Callable[[], None]:
    """Send GCS heartbeats on the simulated clock; returns a function that stops them."""
    state = {"next": 0.0, "on": True}

    def hook(now_s: float) -> None:
        if state["on"] and now_s >= state["next"]:
            state["next"] = now_s + every_s
            loop.client.mav.heartbeat_send(6, 8, 0, 0, 0)

    loop.on_step.append(hook)

    def stop() -> None:
        state["on"] = False

    return stop
