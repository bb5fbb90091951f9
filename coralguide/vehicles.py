"""The pair's names, one definition for every room: ``asv`` (the BlueBoat on the surface) and
``auv`` (the BlueROV2 below), in that order wherever a plan, a scenario or a run log lists them.

``ROV_FIRST`` is the same pair where the ROV goes first: the simulator steps, seeds and lists
its vehicles in that order, the mission clock prefers the ROV's clock, and preflight checks and
the executor arms the ROV before the boat.
``hardware/`` imports nothing of ours: its shared radio's roles (``hardware.radio.ROLE_TYPES``)
name the same two, and ``tests/hardware/test_radio.py`` holds them to ``VEHICLES``.
"""

from __future__ import annotations

VEHICLES: tuple[str, str] = ("asv", "auv")
ROV_FIRST: tuple[str, str] = ("auv", "asv")
