"""The whole built-in simulator stepped by the test on its simulated clock, with a pymavlink
client per vehicle on loopback UDP: deterministic in simulated time, never waits on the wall.

``SteppedSim`` ticks ``SimulatorRunner`` itself (no thread, no pacing), drains both
clients after every tick and keeps what each received, so a test asserts on simulated
times and messages, whatever the machine's load.
"""

from __future__ import annotations

from typing import Any, Callable

from pymavlink import mavutil

from coralguide.scenario import load_scenario
from sitl.runner import SimulatorConfig, SimulatorRunner, open_endpoints

SYSIDS = {"auv": 1, "asv": 2}


class SteppedSim:
    """A ``SimulatorRunner`` for ``scenario`` with ``config``; ``client[v]`` talks to vehicle ``v``."""

    def __init__(self, scenario: str = "open", config: SimulatorConfig | None = None, *, tcp: bool = False,
                 dvl: Any = None, **config_fields: Any) -> None:
        config = config or SimulatorConfig(speedup=0, **config_fields)
        spec = "tcpin:127.0.0.1:0" if tcp else "udpin:127.0.0.1:0"
        endpoints = open_endpoints({"asv": [spec], "auv": [spec]})
        self.runner = SimulatorRunner(load_scenario(scenario), endpoints, config, dvl=dvl)
        self.client: dict[str, Any] = {}
        self.received: dict[str, list[tuple[float, Any]]] = {"auv": [], "asv": []}
        self.on_tick: list[Callable[[float], None]] = []
        for vehicle, eps in self.runner.endpoints.items():
            url = eps[0].client_url if tcp else f"udpout:127.0.0.1:{eps[0].port}"
            conn = mavutil.mavlink_connection(url, source_system=255, source_component=190, autoreconnect=False)
            conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self.client[vehicle] = conn

    @property
    def time_s(self) -> float:
        return self.runner.time_s

    def tick(self) -> None:
        for hook in self.on_tick:
            hook(self.runner.time_s)
        self.runner.tick()
        now = self.runner.time_s
        for vehicle, conn in self.client.items():
            try:
                while (msg := conn.recv_match(blocking=False)) is not None:
                    if msg.get_type() != "BAD_DATA":
                        self.received[vehicle].append((now, msg))
            except OSError:
                pass  # a closed link (link-close fault): nothing to read

    def run(self, sim_s: float) -> None:
        end = self.time_s + sim_s
        while self.time_s < end - 1e-9:
            self.tick()

    def run_until(self, vehicle: str, predicate: Callable[[Any], bool], max_sim_s: float) -> Any | None:
        """The first message from ``vehicle`` after now that satisfies ``predicate``; None after ``max_sim_s``."""
        seen = len(self.received[vehicle])
        end = self.time_s + max_sim_s
        while self.time_s < end:
            self.tick()
            for _t, msg in self.received[vehicle][seen:]:
                if predicate(msg):
                    return msg
            seen = len(self.received[vehicle])
        return None

    def command(self, vehicle: str, cmd: int, *params: float, max_sim_s: float = 2.0) -> Any | None:
        """COMMAND_LONG ``cmd`` to ``vehicle``; its COMMAND_ACK, None if none came."""
        p = list(params) + [0.0] * (7 - len(params))
        self.client[vehicle].mav.command_long_send(SYSIDS[vehicle], 1, cmd, 0, *p)
        return self.run_until(vehicle, lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd, max_sim_s)

    def set_mode(self, vehicle: str, mode: int) -> int | None:
        """MAV_CMD_DO_SET_MODE with a custom mode; the ACK's result."""
        ack = self.command(vehicle, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, mode)
        return None if ack is None else ack.result

    def arm(self, vehicle: str) -> int | None:
        ack = self.command(vehicle, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        return None if ack is None else ack.result

    def texts(self, vehicle: str) -> list[tuple[float, str]]:
        """(simulated time received, text) of every STATUSTEXT from ``vehicle``."""
        return [(t, m.text) for t, m in self.received[vehicle] if m.get_type() == "STATUSTEXT"]

    def first_text_time(self, vehicle: str, text: str) -> float | None:
        return next((t for t, s in self.texts(vehicle) if text in s), None)

    def last(self, vehicle: str, kind: str) -> Any | None:
        return next((m for _t, m in reversed(self.received[vehicle]) if m.get_type() == kind), None)

    def set_origin(self, vehicle: str = "auv") -> None:
        o = self.runner.scenario.origin
        self.client[vehicle].mav.set_gps_global_origin_send(
            SYSIDS[vehicle], int(o.lat_deg * 1e7), int(o.lon_deg * 1e7), int(o.alt_m * 1000)
        )

    def keep_gcs_alive(self, every_s: float = 0.5) -> None:
        """Heartbeat and neutral MANUAL_CONTROL to both vehicles on the simulated clock."""
        state = {"next": 0.0}

        def hook(now_s: float) -> None:
            if now_s >= state["next"]:
                state["next"] = now_s + every_s
                for vehicle, conn in self.client.items():
                    conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                    conn.mav.manual_control_send(SYSIDS[vehicle], 0, 0, 500, 0, 0)

        self.on_tick.append(hook)

    def ready(self, vehicle: str, mode: int, max_sim_s: float = 5.0) -> None:
        """``vehicle`` in custom ``mode`` and armed (the ROV gets its EKF origin first); fails the test if not."""
        if vehicle == "auv":
            self.set_origin("auv")
        end = self.time_s + max_sim_s
        while self.time_s < end:
            if self.set_mode(vehicle, mode) == 0 and self.arm(vehicle) == 0:
                return
            self.run(0.2)
        raise AssertionError(f"{vehicle} never took mode {mode} and armed")

    def heartbeat_mode(self, vehicle: str) -> tuple[int, bool, int] | None:
        """(custom_mode, armed, system_status) of the last HEARTBEAT from ``vehicle``."""
        hb = next((m for _t, m in reversed(self.received[vehicle])
                   if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == SYSIDS[vehicle]), None)  # fmt: skip
        if hb is None:
            return None
        return hb.custom_mode, bool(hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED), hb.system_status

    def close(self) -> None:
        for conn in self.client.values():
            try:
                conn.close()
            except OSError:
                pass
        self.runner.close()

    def __enter__(self) -> "SteppedSim":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
