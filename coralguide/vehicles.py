"""The pair's names, one definition for every room: ``asv`` (the BlueBoat on the surface) and
``auv`` (the BlueROV2 below), in that order wherever a plan, a scenario or a run log lists them."""

from __future__ import annotations

VEHICLES: tuple[str, str] = ("asv", "auv")
