"""A scripted MAVLink peer for the link tests: a "vehicle" whose every answer the test decides.

It listens on a UDP port on 127.0.0.1 (the link under test connects with ``udpout:``), or
serves TCP, and runs its own thread: it sends HEARTBEATs from the components it is told to,
stamps ATTITUDE with a ``time_boot_ms`` that runs ``clock_rate`` times faster than the wall
(a simulator at a speed-up), and answers COMMAND_LONG and PARAM_* through callables the test
provides. Everything it receives is kept in ``received``.
"""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2


@dataclass
class FakeBehaviour:
    system_id: int = 1
    mav_type: int = mavlink2.MAV_TYPE_SUBMARINE
    components: tuple[int, ...] = (1,)  # which components send HEARTBEATs
    clock_rate: float = 1.0
    telemetry_hz: float = 20.0
    on_command: Callable[[object], list[tuple[int, int]]] | None = None  # -> [(command, result)] ACKs to send now
    params: dict[str, float] = field(default_factory=dict)
    send_heartbeats: bool = True


class FakeVehicle:
    """A MAVLink peer on UDP 127.0.0.1:<port>; ``url`` is what the link connects to."""

    def __init__(self, behaviour: FakeBehaviour | None = None) -> None:
        self.behaviour = behaviour or FakeBehaviour()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._sock.settimeout(0.005)
        self.port = self._sock.getsockname()[1]
        self.url = f"udpout:127.0.0.1:{self.port}"
        self._peer: tuple[str, int] | None = None
        self._mavs: dict[int, mavlink2.MAVLink] = {}
        self._parser = mavlink2.MAVLink(None, 0, 0)
        self._parser.robust_parsing = True
        self.received: list[mavlink2.MAVLink_message] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self._boot_offset_s = 0.0
        self.silent = False
        self._thread = threading.Thread(target=self._run, daemon=True, name="fake-vehicle")

    def start(self) -> "FakeVehicle":
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self._sock.close()

    def __enter__(self) -> "FakeVehicle":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def reboot(self) -> None:
        """The vehicle's clock starts again from 0."""
        self._t0 = time.monotonic()

    def time_boot_ms(self) -> int:
        return int((time.monotonic() - self._t0) * self.behaviour.clock_rate * 1000)

    def mav(self, component: int = 1) -> mavlink2.MAVLink:
        if component not in self._mavs:
            self._mavs[component] = mavlink2.MAVLink(None, self.behaviour.system_id, component)
        return self._mavs[component]

    def send(self, msg: mavlink2.MAVLink_message, component: int = 1) -> None:
        if self._peer is None or self.silent:
            return
        self._sock.sendto(msg.pack(self.mav(component)), self._peer)
        self.mav(component).seq = (self.mav(component).seq + 1) % 256

    def send_raw(self, data: bytes) -> None:
        if self._peer is not None:
            self._sock.sendto(data, self._peer)

    def of_type(self, name: str) -> list[mavlink2.MAVLink_message]:
        with self._lock:
            return [m for m in self.received if m.get_type() == name]

    def _run(self) -> None:
        next_hb = next_tm = 0.0
        while not self._stop.is_set():
            try:
                data, address = self._sock.recvfrom(65535)
                self._peer = address
                for msg in self._parser.parse_buffer(data) or []:
                    if msg.get_type() == "BAD_DATA":
                        continue
                    with self._lock:
                        self.received.append(msg)
                    self._answer(msg)
            except socket.timeout:
                pass
            except OSError:
                return
            now = time.monotonic()
            b = self.behaviour
            if b.send_heartbeats and now >= next_hb:
                next_hb = now + 1.0 / b.clock_rate
                for component in b.components:
                    autopilot = mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA if component == 1 else mavlink2.MAV_AUTOPILOT_INVALID
                    mav_type = b.mav_type if component == 1 else mavlink2.MAV_TYPE_ONBOARD_CONTROLLER
                    self.send(mavlink2.MAVLink_heartbeat_message(mav_type, autopilot, 81, 19, 3, 3), component)
            if now >= next_tm:
                next_tm = now + 1.0 / b.telemetry_hz
                self.send(mavlink2.MAVLink_attitude_message(self.time_boot_ms(), 0.0, 0.0, 0.5, 0.0, 0.0, 0.0))

    def _answer(self, msg: mavlink2.MAVLink_message) -> None:
        b = self.behaviour
        kind = msg.get_type()
        if kind == "COMMAND_LONG" and b.on_command is not None:
            for command, result in b.on_command(msg):
                self.send(mavlink2.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        elif kind == "PARAM_REQUEST_READ":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
            if name in b.params:
                self.send(mavlink2.MAVLink_param_value_message(name.encode(), b.params[name], mavlink2.MAV_PARAM_TYPE_REAL32, len(b.params), 65535))
        elif kind == "PARAM_SET":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
            if name in b.params:
                b.params[name] = msg.param_value
                self.send(mavlink2.MAVLink_param_value_message(name.encode(), msg.param_value, msg.param_type, len(b.params), 65535))
