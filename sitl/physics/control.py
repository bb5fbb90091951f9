"""The onboard controllers of both vehicles (ArduSub- and ArduRover-shaped).

``SubController`` (BlueROV2) lives in ``sub_control.py``, ``BoatController`` (BlueBoat)
in ``boat_control.py``; this module is the one place callers import them from.
"""

from sitl.physics.boat_control import BoatControlParams, BoatController
from sitl.physics.sub_control import SubControlParams, SubController

__all__ = ["BoatControlParams", "BoatController", "SubControlParams", "SubController"]
