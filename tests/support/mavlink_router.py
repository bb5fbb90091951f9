"""A small MAVLink router for the tests, routing as mavlink-router does on the boat's companion computer.

``MavlinkRouter(masters)`` connects as a TCP client to each vehicle (ArduPilot SITL's serial0) and
serves one TCP port on 127.0.0.1 for ground stations: every frame of every vehicle goes to every
ground station; a ground station's frame with a ``target_system`` goes to the vehicle whose
HEARTBEATs carry that system id, one without (HEARTBEAT, broadcasts) to every vehicle. Frames are
passed on as received (signed ones too). Its thread stops with ``stop()``.

(MAVProxy's ``--master A --master B --out X`` forwards both vehicles to one output too, but sends a
ground station's untargeted frames, its HEARTBEATs among them, to one master only: the other
vehicle's GCS failsafe would fire.)
"""

from __future__ import annotations

import select
import socket
import threading

from pymavlink.dialects.v20 import ardupilotmega as mavlink2


def _parser() -> mavlink2.MAVLink:
    mav = mavlink2.MAVLink(None, 0, 0)
    mav.robust_parsing = True
    return mav


class MavlinkRouter:
    def __init__(self, masters: list[tuple[str, int]]) -> None:
        self._masters = [socket.create_connection(address, timeout=5.0) for address in masters]
        for sock in self._masters:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.settimeout(0.2)
        self._master_parsers = {s: _parser() for s in self._masters}
        self._sysid: dict[socket.socket, int] = {}
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind(("127.0.0.1", 0))
        self._listener.listen(4)
        self.port = self._listener.getsockname()[1]
        self.url = f"tcp:127.0.0.1:{self.port}"
        self._clients: dict[socket.socket, mavlink2.MAVLink] = {}
        self.routed = {"targeted": 0, "broadcast": 0, "unroutable": 0}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="test-mavlink-router", daemon=True)
        self._thread.start()

    def _send(self, sock: socket.socket, data: bytes) -> None:
        try:
            sock.sendall(data)
        except OSError:
            pass

    def _from_vehicle(self, sock: socket.socket, data: bytes) -> None:
        for msg in self._master_parsers[sock].parse_buffer(data) or []:
            if msg.get_type() == "BAD_DATA":
                continue
            if msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 1 and msg.autopilot != mavlink2.MAV_AUTOPILOT_INVALID:
                self._sysid[sock] = msg.get_srcSystem()
            frame = bytes(msg.get_msgbuf())
            for client in list(self._clients):
                self._send(client, frame)

    def _from_gcs(self, client: socket.socket, data: bytes) -> None:
        for msg in self._clients[client].parse_buffer(data) or []:
            if msg.get_type() == "BAD_DATA":
                continue
            target = getattr(msg, "target_system", 0)
            frame = bytes(msg.get_msgbuf())
            if target == 0:
                self.routed["broadcast"] += 1
                receivers = self._masters
            else:
                receivers = [s for s in self._masters if self._sysid.get(s) == target]
                self.routed["targeted" if receivers else "unroutable"] += 1
            for sock in receivers:
                self._send(sock, frame)

    def _run(self) -> None:
        while not self._stop.is_set():
            readable = [self._listener, *self._masters, *self._clients]
            try:
                ready, _, _ = select.select(readable, [], [], 0.05)
            except (OSError, ValueError):
                return
            for sock in ready:
                if sock is self._listener:
                    client, _ = self._listener.accept()
                    client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                    client.settimeout(0.2)
                    self._clients[client] = _parser()
                    continue
                try:
                    data = sock.recv(65536)
                except OSError:
                    data = b""
                if sock in self._clients:
                    if not data:
                        self._clients.pop(sock)
                        sock.close()
                    else:
                        self._from_gcs(sock, data)
                elif data:
                    self._from_vehicle(sock, data)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        for sock in [self._listener, *self._masters, *self._clients]:
            try:
                sock.close()
            except OSError:
                pass
