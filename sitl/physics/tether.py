"""The tether between the two vehicles: a catenary for its shape, a stiff spring when taut.

Shape: ``coralguide.tether.catenary_points`` between the two attachment points with the
scenario's length (the same model the planner uses), recomputed at ``shape_rate_hz``
(default 5 Hz: one shape, the catenary solve plus the obstacle distances of its points,
costs about 0.2 ms, more than a physics step of both vehicles; the shape only feeds
reporting and contact checks). Parts of the cable
that the catenary puts below the seabed rest on it; points inside an obstacle are
pushed out onto its surface (a display approximation: the pull still acts along the
chord, the cable does not wrap round the obstacle).

Force: while the chord is longer than the length, a spring-damper along the chord
(``stiffness_n_m``, ``damping_n_s_m``, tension never negative, capped at
``max_tension_n``) pulls both attachment points together, evaluated every physics
step. A slack cable pulls nothing (its weight in water is neglected). With the default
stiffness the tether stretches 2 cm under 100 N and the coupled mode (about 24 rad/s)
is well inside the stability limit of a 100 Hz step.

Contacts: a snag starts when an interior lumped point enters an obstacle and ends when
every point is ``release_m`` clear again; resting on the seabed likewise. Each start is
one event.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coralguide.tether import catenary_points
from coralguide.world import World
from sitl.interface import SimEvent, TetherStatus
from sitl.physics.geometry import WorldGeometry

Triple = tuple[float, float, float]


@dataclass(frozen=True)
class TetherParams:
    """Elastic and reporting figures of the tether."""

    stiffness_n_m: float = 5000.0
    damping_n_s_m: float = 150.0
    max_tension_n: float = 2000.0
    taut_ratio: float = 0.99  # chord / length at or above which the tether is "taut"
    slack_ratio: float = 0.97  # below this a taut tether counts as slack again (hysteresis)
    shape_rate_hz: float = 5.0
    release_m: float = 0.05


class TetherModel:
    """State of the tether; the world feeds it attachment points and velocities."""

    def __init__(self, length_m: float, n_points: int, world: World, params: TetherParams | None = None) -> None:
        if length_m <= 0:
            raise ValueError("tether length must be positive")
        self.length_m = float(length_m)
        self.n_points = int(n_points)
        self.world = world
        self.params = params or TetherParams()
        self._geometry = WorldGeometry(world)
        self.chord_m = 0.0
        self.tension_n = 0.0
        self.taut = False
        self.snagged = False
        self.on_seabed = False
        self.min_clearance_m = math.inf
        self.points_ned = np.zeros((self.n_points, 3))
        self._next_shape_s = 0.0

    # ------------------------------------------------------------------ force, every step

    def forces(self, asv_attach: Triple, auv_attach: Triple, asv_vel: Triple, auv_vel: Triple) -> tuple[Triple, Triple]:
        """NED forces [N] on the ASV and on the AUV from the tether now."""
        dn = auv_attach[0] - asv_attach[0]
        de = auv_attach[1] - asv_attach[1]
        dd = auv_attach[2] - asv_attach[2]
        chord = math.sqrt(dn * dn + de * de + dd * dd)
        self.chord_m = chord
        stretch = chord - self.length_m
        if stretch <= 0.0 or chord < 1e-9:
            self.tension_n = 0.0
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        un, ue, ud = dn / chord, de / chord, dd / chord
        rate = (auv_vel[0] - asv_vel[0]) * un + (auv_vel[1] - asv_vel[1]) * ue + (auv_vel[2] - asv_vel[2]) * ud
        p = self.params
        tension = p.stiffness_n_m * stretch + p.damping_n_s_m * rate
        tension = 0.0 if tension < 0.0 else p.max_tension_n if tension > p.max_tension_n else tension
        self.tension_n = tension
        f = (tension * un, tension * ue, tension * ud)
        return f, (-f[0], -f[1], -f[2])

    # ------------------------------------------------------------------ shape, at shape_rate_hz

    def shape_due(self, time_s: float) -> bool:
        return time_s + 1e-9 >= self._next_shape_s

    def update_shape(self, time_s: float, asv_attach: Triple, auv_attach: Triple) -> list[SimEvent]:
        """Recompute the shape, snag and seabed state; returns the events that start now."""
        p = self.params
        self._next_shape_s = max(self._next_shape_s + 1.0 / p.shape_rate_hz, time_s + 0.5 / p.shape_rate_hz)
        events: list[SimEvent] = []
        first = np.asarray(asv_attach, float)
        second = np.asarray(auv_attach, float)
        pts = catenary_points(first, second, self.length_m, self.n_points)
        chord = float(np.linalg.norm(second - first))

        # Taut with hysteresis.
        ratio = chord / self.length_m
        if not self.taut and ratio >= p.taut_ratio:
            self.taut = True
            events.append(SimEvent(time_s, "tether", "tether_taut", f"Tether taut {chord:.1f}/{self.length_m:.1f} m"))
        elif self.taut and ratio < p.slack_ratio:
            self.taut = False

        # The cable cannot hang through the seabed: it lies on it.
        inner = pts[1:-1]
        bed = self.world.seabed.depth(inner[:, :2])
        below = inner[:, 2] > bed
        if below.any():
            inner[below, 2] = bed[below]
        sea_clear = float(np.min(bed - inner[:, 2])) if inner.size else math.inf
        if below.any() and not self.on_seabed:
            self.on_seabed = True
            events.append(SimEvent(time_s, "tether", "tether_seabed", "Tether touching seabed"))
        elif self.on_seabed and sea_clear > p.release_m:
            self.on_seabed = False

        obs = self.world.obstacle_distance(inner) if self.world.obstacles else np.full(len(inner), math.inf)
        min_obs = float(obs.min()) if obs.size else math.inf
        self.min_clearance_m = min(min_obs, sea_clear)
        inside = obs <= 0.0
        if inside.any():
            g = self._geometry
            for i in np.flatnonzero(inside):
                n, e, d = inner[i]
                nn, ne, nd = g.obstacle_normal(float(n), float(e), float(d))
                push = -float(obs[i]) + 1e-6
                inner[i] += (nn * push, ne * push, nd * push)
            if not self.snagged:
                self.snagged = True
                k = int(np.flatnonzero(inside)[0])
                n, e, d = inner[k]
                events.append(SimEvent(time_s, "tether", "tether_snag", f"Tether snag N{n:.1f} E{e:.1f} D{d:.1f}"[:50]))
        elif self.snagged and min_obs > p.release_m:
            self.snagged = False
        self.points_ned = pts
        return events

    def status(self) -> TetherStatus:
        """The tether as last computed (shape at ``shape_rate_hz``, chord and tension per step)."""
        return TetherStatus(
            points_ned=self.points_ned.copy(),
            chord_m=self.chord_m,
            length_m=self.length_m,
            tension_n=self.tension_n,
            taut=self.taut,
            snagged=self.snagged,
            min_clearance_m=self.min_clearance_m,
        )
