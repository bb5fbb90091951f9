"""A running ArduPilot SITL pair and how it is started: ``start_ardupilot`` returns an
``ArduPilotSession`` (the two binaries, and with ``Physics.JSON`` this project's world and
its JSON bridge behind them).

The ROV boots on the surface above its start, with either physics, as a real BlueROV2 is
switched on: the mission's first phase dives it to its start. ArduSub must boot there for
its depth to be right. It has no stored pressure zero after ``-w`` (BARO1_GND_PRESS 0), so
its first reading becomes depth 0 (``AP_Baro::update``); any later reading above that zero
becomes the new zero (``Sub::read_barometer`` -> ``update_calibration``, armed or not); and
the EKF origin takes its altitude from SITL's GPS (which works under water) when the EKF
first uses it. A buoyant ROV booted at 7.5 m floats up unpowered while the firmware boots,
its zero following it up, and the origin is set part way: measured on ArduSub 4.7-dev, origin
at 5.0 m depth, ROV at 0.55 m when armed, every depth then read 4.5 m deep, so a 7.5 m
target was held at 2.8 m. Booted on the surface, the zero and the origin are both the
surface.
"""

from __future__ import annotations

import os
import time
from dataclasses import replace

import numpy as np

from coralguide.scenario import Scenario
from sitl.ardupilot.bridge import SUB_MOTORS, JsonBridge, documented_json_port
from sitl.ardupilot.launcher import AUV_INSTANCE, ASV_INSTANCE, ArduPilotPair, PairOptions, SitlLaunchError, find_binaries
from sitl.ardupilot.params import Physics
from sitl.physics.current import CurrentModel
from sitl.world import SimWorld


_DIVE_STEP_M = 0.25


def surface_boot(scenario: Scenario) -> Scenario:
    """``scenario`` with the ROV starting on the surface (down 0) above its start: where it
    boots. The goal, limits and everything else are unchanged."""
    north, east, _ = scenario.auv.start_ned
    return replace(scenario, auv=replace(scenario.auv, start_ned=(float(north), float(east), 0.0)))


def dive_obstruction_m(scenario: Scenario) -> float | None:
    """The shallowest depth (m) at which the ROV, going straight down from the surface to its
    start, would touch an obstacle or the seabed; None when that column is clear."""
    north, east, down = scenario.auv.start_ned
    depths = np.append(np.arange(0.0, float(down), _DIVE_STEP_M), float(down))
    points = np.column_stack([np.full_like(depths, north), np.full_like(depths, east), depths])
    touching = scenario.world.clearance(points, scenario.auv.radius_m + 1.0) < scenario.auv.radius_m
    return float(depths[np.argmax(touching)]) if touching.any() else None


class ArduPilotSession:
    """Both binaries running, with this project's world and JSON bridge behind them when
    the physics is ``Physics.JSON``. Made by ``start_ardupilot``; stop with ``stop()`` or
    use it as a context manager.

    ``auv_boot_ned`` is where the ROV booted (plan frame: on the surface above its start);
    ``auv_start_ned`` the scenario's start it must dive to before the plan begins.
    """

    def __init__(self, pair: ArduPilotPair, physics: Physics, bridge: JsonBridge | None = None,
                 world: SimWorld | None = None, *, scenario: Scenario | None = None) -> None:
        self.pair = pair
        self.physics = physics
        self.bridge = bridge  # None with built-in physics
        self.world = world  # None with built-in physics
        self.scenario = scenario
        self.auv_start_ned = None if scenario is None else tuple(float(v) for v in scenario.auv.start_ned)
        self.auv_boot_ned = None if scenario is None else surface_boot(scenario).auv.start_ned

    @property
    def auv_url(self) -> str:
        """MAVLink connection string of the ArduSub (BlueROV2) binary."""
        return self.pair.auv.mavlink_url

    @property
    def asv_url(self) -> str:
        """MAVLink connection string of the ArduRover (BlueBoat) binary."""
        return self.pair.asv.mavlink_url

    def describe(self) -> str:
        """Human-readable lines: physics, and per vehicle its binary, instance, system id,
        MAVLink URL, JSON port (if any) and log file."""
        opt = self.pair.options
        lines = [f"ArduPilot SITL, physics: {self.physics.value}, speedup {opt.speedup:g}, folder {self.pair.workdir}"]
        surface = ((opt.surface_sub_params.sysid, "BlueROV2 at the surface") if opt.asv_vehicle == "bluerov2"
                   else (opt.boat_params.sysid, "BlueBoat"))
        for process, sysid, kind in ((self.pair.auv, opt.sub_params.sysid, "BlueROV2"), (self.pair.asv, *surface)):
            spec = process.spec
            json_part = f", JSON physics UDP {spec.ports.sim_out_udp}" if spec.uses_json else f", model {spec.model}"
            lines.append(
                f"  {process.name} ({kind}, {spec.binary.name} -I {spec.instance}, sysid {sysid}): "
                f"{process.mavlink_url}{json_part}, log {process.log_path}"
            )
        if self.scenario is not None and self.auv_boot_ned is not None and self.auv_start_ned is not None:
            n, e, _ = self.auv_boot_ned
            lines.append(f"  the ROV boots on the surface at N {n:.2f} E {e:.2f} m; dive it to its start "
                         f"depth {self.auv_start_ned[2]:.2f} m before the plan")
            blocked = dive_obstruction_m(self.scenario)
            if blocked is not None:
                lines.append(f"  warning: straight down from there the ROV meets an obstacle at {blocked:.2f} m")
        return "\n".join(lines)

    def check(self) -> None:
        """Raise ``SitlLaunchError`` if a binary has exited or the bridge thread failed."""
        for process in self.pair.processes:
            code = process.returncode
            if code is not None:
                raise SitlLaunchError(
                    f"{process.spec.binary.name} ({process.name}) exited with code {code}; "
                    f"see its log {process.log_path}:\n{process.log_tail()}"
                )
        failure = None if self.bridge is None else self.bridge.failure
        if failure is not None:
            raise SitlLaunchError(f"the JSON physics bridge stopped: {failure!r}")

    def serve(self, duration_s: float | None = None, poll_s: float = 0.5) -> None:
        """Block while both run: return after ``duration_s`` (None: until interrupted), raise
        ``SitlLaunchError`` as soon as a binary exits or the bridge fails."""
        deadline = None if duration_s is None else time.monotonic() + duration_s
        while deadline is None or time.monotonic() < deadline:
            self.check()
            time.sleep(poll_s if deadline is None else max(0.0, min(poll_s, deadline - time.monotonic())))
        self.check()

    def stop(self) -> None:
        """Stop both binaries, then the bridge. Idempotent."""
        try:
            self.pair.stop()
        finally:
            if self.bridge is not None:
                self.bridge.close()

    def __enter__(self) -> "ArduPilotSession":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def start_ardupilot(
    sitl_dir: str | os.PathLike[str],
    scenario: Scenario,
    *,
    physics: Physics = Physics.BUILTIN,
    current: tuple[float, float, float] | CurrentModel | None = None,
    seed: int = 0,
    physics_rate_hz: float = 400.0,
    workdir: str | os.PathLike[str] | None = None,
    options: PairOptions | None = None,
) -> ArduPilotSession:
    """Start ArduSub and ArduRover SITL for ``scenario`` and return the running session.

    The boat boots at its start; the ROV on the surface above its start (``surface_boot``),
    with either physics: a built-in model starts at its ``--home``, which is there.

    With ``Physics.JSON`` the ``SimWorld`` (``current``: NED m/s or a ``CurrentModel``;
    ``seed``; ``physics_rate_hz``, 400 = ArduSub's loop rate and the binaries' JSON frame
    rate) and its ``JsonBridge`` start first, on ArduPilot's documented JSON ports 9002/9012
    when ``options.documented_ports`` and on free ports otherwise, and the binaries are
    pointed at them. ``current``, ``seed`` and ``physics_rate_hz`` are unused with
    ``Physics.BUILTIN``. Blocks until both binaries accept MAVLink
    (``options.ready_timeout_s``); on any failure everything started is stopped and
    ``SitlLaunchError`` (or ``OSError`` for a JSON port in use) is raised.
    """
    opt = options or PairOptions()
    if physics is Physics.BUILTIN:
        pair = ArduPilotPair.from_scenario(sitl_dir, scenario, workdir=workdir,
                                           options=replace(opt, auv_json_port=None, asv_json_port=None))
        pair.start()
        return ArduPilotSession(pair, physics, scenario=scenario)
    find_binaries(sitl_dir)  # fail on a wrong folder before binding anything
    world = SimWorld(surface_boot(scenario), current=current, seed=seed, physics_rate_hz=physics_rate_hz)
    ports = ({"auv": documented_json_port(AUV_INSTANCE), "asv": documented_json_port(ASV_INSTANCE)}
             if opt.documented_ports else {"auv": 0, "asv": 0})
    # A BlueROV2 in the surface role is driven by ArduSub's six motors, as the ROV is.
    bridge = JsonBridge(world, ports=ports, motor_maps={"asv": SUB_MOTORS} if scenario.asv_vehicle == "bluerov2" else None)
    try:
        bridge.start()
        pair = ArduPilotPair.from_scenario(sitl_dir, scenario, workdir=workdir, options=replace(
            opt, auv_json_port=bridge.port("auv"), asv_json_port=bridge.port("asv")))
        session = ArduPilotSession(pair, physics, bridge, world, scenario=scenario)
        pair.start()
    except BaseException:
        bridge.close()
        raise
    return session
