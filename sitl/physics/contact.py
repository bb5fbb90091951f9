"""Vehicle contact with obstacles and the seabed: detection, push-out, one event per contact.

The vehicle is a sphere of the scenario's ``radius_m``. A contact starts when the sphere
penetrates an obstacle (or the seabed); the vehicle is then pushed back onto the
surface along the distance field's gradient and the velocity component into the
surface is removed, so it can slide along but never pass through. The contact ends
once the sphere is ``release_m`` clear again; each start is one event.

Checks are skipped while the vehicle cannot have reached anything: the distance
fields are 1-Lipschitz, so after a check with clearance ``c`` no contact is possible
until the vehicle has moved ``c`` from where it was checked.
"""

from __future__ import annotations

import math

from sitl.interface import SimEvent
from sitl.physics.body import RigidBody
from sitl.physics.geometry import WorldGeometry


class ContactMonitor:
    """Contact state of one vehicle against the world."""

    def __init__(self, geometry: WorldGeometry, vehicle: str, radius_m: float, *, release_m: float = 0.05) -> None:
        self.geometry = geometry
        self.vehicle = vehicle
        self.radius_m = radius_m
        self.release_m = release_m
        self.in_obstacle = False
        self.in_seabed = False
        self._checked = (math.inf, math.inf, math.inf)
        self._free_m = -1.0
        self.min_clearance_m = math.inf  # at the last check (surface of the sphere to the world)

    def resolve(self, body: RigidBody, current_ned_m_s: tuple[float, float, float], time_s: float) -> list[SimEvent]:
        """Check the body after a physics step; push it out if it penetrates. Returns new events."""
        n, e, d = body.north_m, body.east_m, body.down_m
        cn, ce, cd = self._checked
        free = self._free_m
        if free > 0.0 and (n - cn) ** 2 + (e - ce) ** 2 + (d - cd) ** 2 < free * free:
            return []
        events: list[SimEvent] = []
        g = self.geometry
        d_obs = g.obstacle_distance(n, e, d) - self.radius_m
        if d_obs < 0.0:
            normal = g.obstacle_normal(n, e, d)
            self._push(body, normal, -d_obs, current_ned_m_s)
            if not self.in_obstacle:
                events.append(self._event(time_s, "collision", "hit obstacle", body))
            self.in_obstacle = True
            d_obs = 0.0
        elif d_obs > self.release_m:
            self.in_obstacle = False
        n, e, d = body.north_m, body.east_m, body.down_m
        d_sea = g.seabed_clearance(n, e, d) - self.radius_m
        if d_sea < 0.0 and not body.surface_locked:
            normal = g.seabed_normal(n, e, d)
            self._push(body, normal, -d_sea, current_ned_m_s)
            if not self.in_seabed:
                events.append(self._event(time_s, "seabed", "touched seabed", body))
            self.in_seabed = True
            d_sea = 0.0
        elif d_sea > self.release_m:
            self.in_seabed = False
        clearance = min(d_obs, d_sea)
        self.min_clearance_m = clearance
        self._checked = (body.north_m, body.east_m, body.down_m)
        # In or near contact: check every step until clearly free again.
        self._free_m = clearance if clearance > self.release_m else -1.0
        return events

    def _push(self, body: RigidBody, normal: tuple[float, float, float], depth_m: float, current: tuple[float, float, float]) -> None:
        nn, ne, nd = normal
        if body.surface_locked:
            h = math.hypot(nn, ne)
            if h < 1e-9:
                return
            nn, ne, nd = nn / h, ne / h, 0.0
        push = depth_m + 1e-6
        body.north_m += nn * push
        body.east_m += ne * push
        if not body.surface_locked:
            body.down_m += nd * push
        inward = body.vn * nn + body.ve * ne + body.vd * nd
        if inward < 0.0:
            body.set_ground_velocity(body.vn - inward * nn, body.ve - inward * ne, body.vd - inward * nd, current)

    def _event(self, time_s: float, kind: str, what: str, body: RigidBody) -> SimEvent:
        text = f"{self.vehicle.upper()} {what} N{body.north_m:.1f} E{body.east_m:.1f} D{body.down_m:.1f}"
        return SimEvent(time_s=time_s, vehicle=self.vehicle, kind=kind, text=text[:50])
