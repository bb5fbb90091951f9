"""AUTO's walk through a stored mission: which item is current and when it is reached.

Pure bookkeeping on simulation time: ``MissionRun.advance`` is told where the vehicle
is and returns what happened (an item reached, the mission finished); the autopilot
sends MISSION_ITEM_REACHED and decides what the vehicle does at the end. NAV_WAYPOINT
(param1 = hold seconds), NAV_LOITER_UNLIM (hold forever) and NAV_RETURN_TO_LAUNCH are
flown; every other item is skipped, as this simulator has no DO_ commands to run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from sitl.interface import Vec3
from sitl.mavlink.mission import NAV_LOITER_UNLIM, NAV_RETURN_TO_LAUNCH, NAV_WAYPOINT, MissionItem

_FLOWN = (NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_RETURN_TO_LAUNCH)
# AP_Mission::Mission_Command::type(): the name in "Mission: <seq> <type>"
TYPE_NAMES = {NAV_WAYPOINT: "WP", NAV_LOITER_UNLIM: "LoitUnlim", NAV_RETURN_TO_LAUNCH: "RTL"}


@dataclass(frozen=True)
class Reached:
    """Item ``seq`` was reached ``distance_m`` from its position."""

    seq: int
    distance_m: float


@dataclass(frozen=True)
class Finished:
    """The last item is done."""


@dataclass
class MissionRun:
    """Progress through a mission; item 0 (home) is never flown."""

    seq: int = 1
    reached_at_s: float | None = None
    started: bool = False
    complete: bool = False
    target_ned: Vec3 | None = None
    announced_seq: int | None = None  # the item "Mission: <seq> <type>" was said for

    def to_announce(self, items: list[MissionItem], item_ned: Callable[[MissionItem], Vec3 | None]) -> str | None:
        """AP_Mission::start_command's "Mission: <seq> <type>" when the current item is new
        (said on entering AUTO, armed or not, and at each item started); else None."""
        if self.complete or len(items) <= 1 or not self._select(items, item_ned):
            return None
        if self.announced_seq == self.seq:
            return None
        self.announced_seq = self.seq
        return f"Mission: {self.seq} {TYPE_NAMES[items[self.seq].command]}"

    def advance(
        self,
        items: list[MissionItem],
        now_s: float,
        position_ned: Vec3,
        *,
        radius_m: float,
        item_ned: Callable[[MissionItem], Vec3 | None],
    ) -> list[Reached | Finished]:
        """One AUTO step: pick the current flyable item, check arrival and hold time."""
        if self.complete or len(items) <= 1:
            return []
        self.started = True
        if not self._select(items, item_ned):
            return self._finish()
        item = items[self.seq]
        if self.target_ned is None or item.command == NAV_LOITER_UNLIM:
            return []
        distance = float(np.linalg.norm(np.asarray(position_ned, dtype=float) - self.target_ned))
        events: list[Reached | Finished] = []
        if self.reached_at_s is None:
            if distance > radius_m:
                return []
            self.reached_at_s = now_s
            events.append(Reached(self.seq, distance))
        hold_s = item.param1 if item.command == NAV_WAYPOINT and math.isfinite(item.param1) else 0.0
        if now_s - self.reached_at_s < max(0.0, hold_s):
            return events
        self.seq += 1
        self.reached_at_s = None
        if not self._select(items, item_ned):
            events.extend(self._finish())
        return events

    def _select(self, items: list[MissionItem], item_ned: Callable[[MissionItem], Vec3 | None]) -> bool:
        """Skip to the next flyable item and take its target; False past the last item."""
        while self.seq < len(items):
            item = items[self.seq]
            target = item_ned(item) if item.command in _FLOWN else None
            if target is not None:
                self.target_ned = target
                return True
            self.seq += 1
        return False

    def _finish(self) -> list[Reached | Finished]:
        self.complete, self.target_ned = True, None
        return [Finished()]
