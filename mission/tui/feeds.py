"""Feeding the console's model: the executor's bus, and the vehicles while the executor is idle.

``LiveFeed`` subscribes to the ``EventBus`` with its own bounded queue and thread (the bus
never waits for it) and hands the model the run log's dicts. Events the operator must see
at once (a state change, a failsafe, a link event, a question) also ``nudge`` the console,
which redraws on its own loop; everything else is drawn at the console's throttled rate.

``StandbyFeed`` reads the adapters' latest telemetry (no MAVLink of its own: what the links
already heard) a few times a second, so the vehicle panels show link, mode, battery and fix
before preflight and while the executor waits at a gate, when it publishes no snapshots.
"""

from __future__ import annotations

import logging
import threading
from typing import Callable

from hardware.vehicle import VehicleAdapter
from mission.events import EventBus, MissionEvent, MissionSnapshot
from mission.executor.snapshot import vehicle_snapshot
from mission.tui.model import ConsoleModel

log = logging.getLogger(__name__)
URGENT_KINDS = frozenset({"state", "failsafe", "link", "command", "hold", "replan", "contact", "registration", "release"})


class LiveFeed:
    """The bus into the model; ``nudge()`` (thread-safe, non-blocking) for urgent events."""

    def __init__(self, bus: EventBus, model: ConsoleModel, *, nudge: Callable[[], None] | None = None, maxlen: int = 2000) -> None:
        self.model = model
        self.nudge = nudge
        self.subscriber = bus.subscribe("tui", on_snapshot=self._on_snapshot, on_event=self._on_event, maxlen=maxlen)

    def _on_snapshot(self, snapshot: MissionSnapshot) -> None:
        self.model.add_snapshot(snapshot.to_dict())

    def _on_event(self, event: MissionEvent) -> None:
        self.model.add_event(event.to_dict())
        if self.nudge is not None and (event.kind in URGENT_KINDS or event.level in ("error", "critical")):
            self.nudge()


class StandbyFeed:
    """Polls the adapters' state every ``period_s`` (wall) into ``model.add_standby``."""

    def __init__(self, adapters: dict[str, VehicleAdapter], model: ConsoleModel, *, period_s: float = 0.5) -> None:
        self.adapters = adapters
        self.model = model
        self.period_s = period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="tui-standby", daemon=True)

    def start(self) -> "StandbyFeed":
        self._thread.start()
        return self

    def poll(self) -> None:
        """One reading of both vehicles into the model."""
        vehicles = {}
        for vehicle, adapter in self.adapters.items():
            state = adapter.state()
            vehicles[vehicle] = vehicle_snapshot(adapter, state, None, None, None, None).to_dict()
        self.model.add_standby(vehicles)

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            try:
                self.poll()
            except Exception:  # noqa: BLE001 - a telemetry oddity must not end the panel updates
                log.exception("standby poll failed")

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)
