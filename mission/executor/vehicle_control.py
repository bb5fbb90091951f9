"""Putting both vehicles into a state: GUIDED and armed, holding, disarmed.

``VehicleControl`` does it the same way every time: each vehicle's verb through its adapter
(``hardware.vehicle``: every ACK matched, every wait bounded), each result an event, and the
executor's expectations (``expect[v]["guided"]``, ``["armed"]``) kept in step, so that a
vehicle leaving GUIDED or disarming *without being told to* is recognised as a failsafe. Holds
go to both vehicles at once on their own threads: each reachable vehicle is put into its own
hold mode; an unreachable one keeps its last target until its own failsafes act.
"""

from __future__ import annotations

from typing import Callable

from coralguide.vehicles import ROV_FIRST, VEHICLES
from hardware.vehicle import VehicleAdapter
from mission.executor.failsafes import FailsafeOptions
from mission.executor.vehicle_profile import VehicleProfile

HEARTBEAT_WAIT_S = 2.5  # vehicle seconds: autopilots beat at 1 Hz
Emit = Callable[..., None]  # emit(kind, text, level, vehicle, **data)


class VehicleControl:
    def __init__(self, adapters: dict[str, VehicleAdapter], profiles: dict[str, VehicleProfile], emit: Emit,
                 failsafes: FailsafeOptions) -> None:
        self.adapters = adapters
        self.profiles = profiles  # each vehicle's hold (mission.executor.vehicle_profile)
        self._emit = emit
        self._failsafes = failsafes
        self._timebase = adapters["auv"].link.timebase
        self._wall = self._timebase.monotonic
        self.expect = {v: {"guided": False, "armed": False} for v in VEHICLES}

    def arm_both(self, *, force: bool) -> str | None:
        """GUIDED on both, then both armed (ROV first); None, or why not after disarming what was armed."""
        for vehicle in VEHICLES:
            result = self.adapters[vehicle].set_mode("GUIDED")
            self._emit("arming", str(result), "info" if result.ok else "error", vehicle)
            if not result.ok:
                self.disarm_all()
                return f"{vehicle} refused GUIDED: {result}"
            self.expect[vehicle]["guided"] = True
        for vehicle in ROV_FIRST:
            result = self.adapters[vehicle].arm(force=force)
            self._emit("arming", str(result), "info" if result.ok else "error", vehicle)
            if not result.ok:
                self.disarm_all()
                return f"{vehicle} refused to arm: {result}; nothing was moved"
            self.expect[vehicle]["armed"] = True
        return None

    def disarm_all(self) -> None:
        for vehicle, adapter in self.adapters.items():
            self.expect[vehicle] = {"guided": False, "armed": False}
            if adapter.state().armed:
                self._emit("arming", str(adapter.disarm()), "info", vehicle)

    def rearm(self, ask: Callable[[str, str], bool], *, force: bool) -> str | None:
        """Both back in GUIDED, a vehicle its own failsafe disarmed armed again once the operator
        agrees; None, or why not."""
        for vehicle in VEHICLES:
            adapter = self.adapters[vehicle]
            if not adapter.link.connected:
                return f"no link to {vehicle}"
            result = adapter.set_mode("GUIDED")
            self._emit("command", str(result), "info" if result.ok else "error", vehicle)
            if not result.ok:
                return str(result)
            self.expect[vehicle]["guided"] = True
        for vehicle in ROV_FIRST:
            adapter = self.adapters[vehicle]
            # Judge arming by a heartbeat heard now, not the last one before a link cut (the
            # vehicle's own failsafe may have disarmed it meanwhile).
            asked_wall = adapter.link.wall_clock()
            fresh = adapter.wait_vehicle_s(lambda _s, a=adapter: (a.link.stats.last_heartbeat_wall_s or -1.0) >= asked_wall,
                                           HEARTBEAT_WAIT_S)
            if fresh is None:
                return f"no heartbeat from {vehicle} within {HEARTBEAT_WAIT_S:g} s of its time"
            if not adapter.state().armed:
                if not ask("rearm", f"{vehicle} is disarmed. Arm it again to resume?"):
                    return f"{vehicle} stays disarmed (not confirmed)"
                result = adapter.arm(force=force)
                self._emit("arming", str(result), "info" if result.ok else "error", vehicle)
                if not result.ok:
                    return str(result)
            self.expect[vehicle]["armed"] = True
        return None

    def reachable(self, vehicle: str) -> bool:
        """Heard recently enough to be commanded (the link-loss failsafe's own thresholds)."""
        link = self.adapters[vehicle].link
        silence, silence_wall = link.silence_vehicle_s(), link.silence_wall_s()
        o = self._failsafes
        return link.connected and silence is not None and (silence <= o.link_loss_s or silence_wall <= o.link_loss_min_wall_s)

    def hold_both(self, reason: str, *, surface_rov: bool = False, level: str = "warning") -> None:
        """Both vehicles into their hold modes at once, in parallel; every result an event.
        ``surface_rov``: a vehicle that can dive goes up to the surface instead (the SURFACE failsafe)."""
        started = self._wall()
        results: dict[str, str] = {}

        def hold(vehicle: str) -> None:
            result = self.profiles[vehicle].hold(surfacing=surface_rov)
            results[vehicle] = str(result)
            self._emit("hold", f"{result} ({reason})", level if result.ok else "error", vehicle, ok=result.ok, reason=reason)

        threads = []
        for vehicle in VEHICLES:
            self.expect[vehicle]["guided"] = False
            if self.reachable(vehicle):
                threads.append(self._timebase.Thread(hold, f"hold-{vehicle}", args=(vehicle,)))
            else:
                results[vehicle] = "unreachable: its own failsafes act"
                self._emit("hold", f"{vehicle} unreachable ({reason}): it keeps its last target until its own failsafes act",
                           "warning", vehicle, ok=False, reason=reason)
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=5.0)
        took = self._wall() - started
        self._emit("hold", f"both hold ({reason}) in {took:.2f} s: " + "; ".join(f"{v}: {r}" for v, r in results.items()),
                   level, None, reason=reason, wall_s=took)
