"""MAVLink personalities of the simulated vehicles: ArduSub (BlueROV2) and ArduRover (BlueBoat).

Typical wiring, one per vehicle, stepped by the world loop on the simulated clock::

    endpoint = open_endpoint("udpin:127.0.0.1:14551")   # client: udpout:127.0.0.1:14551
    auv = ArduSubAutopilot(world.vehicle("auv"), [endpoint], system_id=1,
                           origin=(lat_deg, lon_deg, alt_m))
    while running:
        world.step(dt_s)
        for event in world.drain_events():
            auv.report_event(event)
        auv.update(world.time_s)
"""

from sitl.mavlink.ardurover import ArduRoverAutopilot
from sitl.mavlink.ardusub import ArduSubAutopilot
from sitl.mavlink.autopilot import AutopilotOptions, SimAutopilot
from sitl.mavlink.endpoint import MavlinkEndpoint, TcpServerEndpoint, UdpEndpoint, open_endpoint

__all__ = [
    "ArduRoverAutopilot",
    "ArduSubAutopilot",
    "AutopilotOptions",
    "MavlinkEndpoint",
    "SimAutopilot",
    "TcpServerEndpoint",
    "UdpEndpoint",
    "open_endpoint",
]
