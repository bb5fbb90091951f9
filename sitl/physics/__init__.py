"""Physics of the simulated vehicles: hulls, thrusters, controllers, sensors, tether, contacts.

The firmware's controllers (ArduSub- and ArduRover-shaped) live here too, because they
turn the personality's ``Demand`` into motor outputs every physics step. Plain floats
throughout the per-step code: numpy on 3-vectors costs more than the arithmetic.
``sitl.world.SimWorld`` puts the pieces together.
"""

from sitl.physics.current import CurrentModel, OrnsteinUhlenbeckCurrent, SinusoidalCurrent, UniformCurrent
from sitl.physics.sensors import (
    BatterySensorConfig,
    CompassConfig,
    DvlSensorConfig,
    GpsConfig,
    ImuConfig,
    PressureConfig,
    SensorConfig,
)
from sitl.physics.tether import TetherParams
from sitl.physics.vehicles import SimAsv, SimAuv

__all__ = [
    "BatterySensorConfig",
    "CompassConfig",
    "CurrentModel",
    "DvlSensorConfig",
    "GpsConfig",
    "ImuConfig",
    "OrnsteinUhlenbeckCurrent",
    "PressureConfig",
    "SensorConfig",
    "SimAsv",
    "SimAuv",
    "SinusoidalCurrent",
    "TetherParams",
    "UniformCurrent",
]
