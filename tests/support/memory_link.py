"""Links to vehicles that exist only in memory, for tests that drive a link frame by frame.

``MemoryTransport`` is a ``hardware.transport`` transport whose reads return nothing and whose
writes are kept (``written``). ``memory_vehicles(plan)`` gives a boat and a ROV adapter on such
links, their vehicles already heard (HEARTBEAT, EKF origin and the ROV's frame map) so that they
send; ``VehicleVoice`` packs what a vehicle would say, for ``link.feed``. Nothing here opens a
socket or waits.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.ardurover import ArduRoverAdapter
from hardware.ardusub import ArduSubAdapter
from hardware.frames import FrameMap, GeoPoint, plan_to_geodetic
from hardware.link import LinkOptions, MavlinkLink
from hardware.transport import ConnectionSpec, parse_connection

SYSIDS = {"auv": 1, "asv": 2}
MAV_TYPES = {"auv": mavlink2.MAV_TYPE_SUBMARINE, "asv": mavlink2.MAV_TYPE_SURFACE_BOAT}


class MemoryTransport:
    def __init__(self, spec: ConnectionSpec) -> None:
        self.spec = spec
        self.written: list[bytes] = []
        self._lock = threading.Lock()

    def recv(self, timeout_s: float) -> bytes:
        time.sleep(min(timeout_s, 0.01))
        return b""

    def write(self, data: bytes) -> None:
        with self._lock:
            self.written.append(bytes(data))

    def take(self) -> list[bytes]:
        with self._lock:
            out, self.written = self.written, []
        return out

    def reopen(self) -> bool:
        return True

    def close(self) -> None:
        pass


def sent_messages(transport: MemoryTransport) -> list[mavlink2.MAVLink_message]:
    """Decode (and forget) what the link wrote."""
    parser = mavlink2.MAVLink(None, 0, 0)
    parser.robust_parsing = True
    out = []
    for frame in transport.take():
        out += [m for m in parser.parse_buffer(frame) or [] if m.get_type() != "BAD_DATA"]
    return out


@dataclass
class VehicleVoice:
    """Packs a vehicle's messages, stamped with its clock (``time_boot_ms``)."""

    system_id: int
    component_id: int = 1
    boot_ms: int = 10_000
    mav: mavlink2.MAVLink = field(init=False)

    def __post_init__(self) -> None:
        self.mav = mavlink2.MAVLink(None, self.system_id, self.component_id)

    def pack(self, msg: mavlink2.MAVLink_message) -> bytes:
        packet = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return packet

    def heartbeat(self, mav_type: int, *, armed: bool = True, mode: int = 4) -> bytes:
        flags = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        return self.pack(mavlink2.MAVLink_heartbeat_message(mav_type, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, flags, mode, 4, 3))

    def local_position(self, ned, velocity=(0.0, 0.0, 0.0)) -> bytes:
        self.boot_ms += 100
        return self.pack(mavlink2.MAVLink_local_position_ned_message(self.boot_ms, *(float(x) for x in ned), *(float(v) for v in velocity)))

    def global_position(self, ned, origin: GeoPoint) -> bytes:
        self.boot_ms += 100
        where = plan_to_geodetic(ned, origin)
        return self.pack(mavlink2.MAVLink_global_position_int_message(
            self.boot_ms, int(round(where.lat_deg * 1e7)), int(round(where.lon_deg * 1e7)), int(round(where.alt_m * 1000)), 0, 0, 0, 0, 0))


@dataclass
class MemoryVehicles:
    adapters: dict
    transports: dict[str, MemoryTransport]
    voices: dict[str, VehicleVoice]
    origin: GeoPoint

    def close(self) -> None:
        for adapter in self.adapters.values():
            adapter.link.close()

    def place(self, vehicle: str, ned) -> None:
        """Make ``vehicle`` report itself at plan ``ned``."""
        voice, link = self.voices[vehicle], self.adapters[vehicle].link
        if vehicle == "auv":
            link.feed(voice.local_position(self.adapters["auv"].frame_map.to_vehicle(ned)))
        else:
            link.feed(voice.global_position(ned, self.origin))


def memory_vehicles(origin: GeoPoint, *, rov_offset_ned=(0.0, 0.0, 0.0), start: bool = True) -> MemoryVehicles:
    """A boat and a ROV adapter on memory links, both heard; the ROV's frame map shifted by ``rov_offset_ned``."""
    transports: dict[str, MemoryTransport] = {}

    def factory(vehicle: str):
        def make(spec: ConnectionSpec) -> MemoryTransport:
            transports[vehicle] = MemoryTransport(spec)
            return transports[vehicle]
        return make

    links = {v: MavlinkLink(parse_connection(f"tcp:127.0.0.1:{5760 + i}"), name=v, options=LinkOptions(),
                            transport_factory=factory(v)) for i, v in enumerate(("auv", "asv"))}  # fmt: skip
    adapters = {"auv": ArduSubAdapter(links["auv"], plan_origin=origin, name="auv"),
                "asv": ArduRoverAdapter(links["asv"], plan_origin=origin, name="asv")}  # fmt: skip
    voices = {v: VehicleVoice(SYSIDS[v]) for v in adapters}
    for vehicle, adapter in adapters.items():
        if start:
            adapter.link.start()
        adapter.link.feed(voices[vehicle].heartbeat(MAV_TYPES[vehicle]))
    adapters["auv"].set_frame_map(FrameMap(tuple(float(x) for x in rov_offset_ned), "test"))
    return MemoryVehicles(adapters, transports, voices, origin)
