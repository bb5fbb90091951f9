"""Preflight: everything checked before anything moves, each item pass/fail with its reason.

Items, in order (each reported the moment it is decided, so a checklist fills in live):
links up; two distinct vehicles; firmware and frame as the plan needs them (ArduRover boat,
ArduSub submarine); the ROV's EKF origin (set to the plan's origin by CoralGuide only if
nobody set one) and its registration in the plan frame; the estimators ready (GUIDED needs
a position: real SITL takes 20-45 s after boot, so this waits, bounded, in vehicle time);
the boat's GPS fix; batteries; the failsafe and speed parameters; the plan itself re-checked
as ``coralguide check`` does, with its speeds against the vehicles' profile limits; and each
vehicle's distance to its plan start (within ``start_tolerance_m``, or within
``approach_range_m`` for the executor to fly it there first).

Blocking items stop the mission; warnings are reported and the operator decides.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from coralguide.planfile import PlanData
from coralguide.vehicles import ROV_FIRST
from coralguide.verify import check_plan
from hardware.frames import FrameMap
from hardware.param_checks import check_params
from hardware.radio import radio_of
from hardware.vehicle import VehicleAdapter
from mission.executor.plan_track import PlanTrack
from mission.executor.registration import Registration, RegistrationOptions, TrackWatch, disagreement_text, moving_text, wait_at_rest
from mission.executor.radio import radio_missing
from mission.executor.ugps import UgpsOptions, register_by_ugps
from mission.executor.vehicle_profile import VehicleProfile


@dataclass(frozen=True)
class PreflightItem:
    name: str
    vehicle: str | None
    passed: bool
    reason: str
    blocking: bool = True

    def __str__(self) -> str:
        mark = "PASS" if self.passed else ("FAIL" if self.blocking else "WARN")
        who = f"{self.vehicle}: " if self.vehicle else ""
        return f"[{mark}] {self.name:16s} {who}{self.reason}"


@dataclass
class PreflightReport:
    items: list[PreflightItem] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(item.passed or not item.blocking for item in self.items)

    @property
    def failures(self) -> list[PreflightItem]:
        return [item for item in self.items if not item.passed and item.blocking]

    @property
    def warnings(self) -> list[PreflightItem]:
        return [item for item in self.items if not item.passed and not item.blocking]

    def summary(self) -> str:
        return "\n".join(str(item) for item in self.items)


@dataclass(frozen=True)
class PreflightOptions:
    """``auv_registration``: "start" (the ROV is at its plan start now, horizontally), "origin"
    (trust its EKF origin), "N,E" (it is at that plan-frame position now), "ugps" (by its Water
    Linked UGPS fixes: ``mission.executor.ugps``), or "keep" (the frame map
    the ROV's adapter already has: ``--resume`` set it from the run log); ``registration`` how
    carefully (``mission.executor.registration``)."""

    link_timeout_s: float = 15.0  # wall
    ekf_timeout_s: float = 120.0  # vehicle seconds: real SITL needs 20-45 s after boot
    min_battery_pct: float = 30.0
    start_tolerance_m: float = 0.5
    approach_range_m: float = 15.0
    auv_registration: str = "start"
    set_rov_origin: bool = True
    apply_param_suggestions: bool = False
    gcs_system_id: int = 255
    registration: RegistrationOptions = field(default_factory=RegistrationOptions)
    ugps: UgpsOptions = field(default_factory=UgpsOptions)


class Preflight:
    """Runs the checklist on both vehicles; ``report(item)`` is called for each item as decided.
    ``profiles``: each vehicle's role and firmware (``mission.executor.vehicle_profile``), which
    decide the items that differ between an ArduSub and an ArduRover vehicle."""

    def __init__(self, adapters: dict[str, VehicleAdapter], profiles: dict[str, VehicleProfile], plan: PlanData,
                 options: PreflightOptions, report: Callable[[PreflightItem], None], *,
                 confirm: Callable[[str, str], bool] = lambda _gate, _question: False, ugps=None) -> None:
        self.adapters = adapters
        self.profiles = profiles
        self.plan = plan
        self.track = PlanTrack(plan)
        self.options = options
        self._report_cb = report
        self._timebase = adapters["auv"].link.timebase
        self._sleep = self._timebase.sleep
        self.result = PreflightReport()
        self.plan_origin = plan.origin
        self.parameters: dict[str, dict[str, float]] = {}
        self._confirm = confirm  # the operator's answer at a gate (here: "registration")
        self.ugps = ugps  # (mission.executor.ugps.UgpsFixes, LocalHistory) of the ROV's USBL, or None
        self.registration: Registration | None = None
        self.rov_track: TrackWatch | None = None  # the ROV's own track since its registration (mission.executor.registration)
        self.origin_set_here = False  # CoralGuide set the ROV's EKF origin (to the plan's) in this preflight

    def _add(self, name: str, vehicle: str | None, passed: bool, reason: str, *, blocking: bool = True) -> bool:
        item = PreflightItem(name, vehicle, passed, reason, blocking)
        self.result.items.append(item)
        self._report_cb(item)
        return passed

    def run(self) -> PreflightReport:
        """The whole checklist; stops early only when a later item cannot be judged."""
        if not self._links():
            return self.result
        self._types()
        for adapter in self.adapters.values():
            adapter.streams.request()
        for vehicle in self.adapters:
            self.profiles[vehicle].start_pilot_input()
        for vehicle in ROV_FIRST:  # the ROV, and a BlueROV2 in the surface role
            if self.profiles[vehicle].needs_origin:
                self._rov_origin(vehicle)
        ready = self._estimators()
        if self.ugps is not None:
            self._ugps_topside()
        if ready.get("auv"):
            self._registration()
        if ready.get("asv") and self.profiles["asv"].needs_origin:
            self._surface_registration()
        self._gps()
        self._battery()
        self._params()
        self._plan()
        if all(ready.values()):
            self._starts()
        return self.result

    # ------------------------------------------------------------------ items

    def _links(self) -> bool:
        clock = self._timebase.monotonic
        deadline = clock() + self.options.link_timeout_s
        radio = radio_of(a.link for a in self.adapters.values())  # one radio for the pair (hardware.radio), or None
        up = {}
        for vehicle, adapter in self.adapters.items():
            state = adapter.wait_heartbeat(max(0.1, deadline - clock()))
            up[vehicle] = state is not None
            self._add("link", vehicle, up[vehicle],
                      f"system {state.system_id}, {adapter.link.spec.text}" + (" (the one radio)" if radio else "") if state else
                      radio_missing(radio, vehicle, self.options.link_timeout_s) if radio else
                      f"no HEARTBEAT from an autopilot on {adapter.link.spec.text} within {self.options.link_timeout_s:g} s")
        problems = radio.problems() if radio is not None else []
        for problem in problems:
            self._add("radio", None, False, problem)
        if not all(up.values()) or problems:
            return False
        ids = {v: a.link.system_id for v, a in self.adapters.items()}
        if ids["asv"] == ids["auv"]:
            return self._add("distinct_ids", None, False,
                             f"both vehicles report system id {ids['asv']}: give one another id (MAV_SYSID, or SYSID_THISMAV "
                             f"before ArduPilot 4.7) and reboot it")
        foreign = {v: a.link.foreign_autopilots for v, a in self.adapters.items() if a.link.foreign_autopilots}
        text = f"boat {ids['asv']}, ROV {ids['auv']}" + (f"; other autopilots heard: {foreign}" if foreign else "")
        return self._add("distinct_ids", None, True, text)

    def _types(self) -> None:
        for vehicle, adapter in self.adapters.items():
            problem = adapter.check_type(adapter.state())
            self._add("firmware", vehicle, problem is None, problem or f"{adapter.firmware}, MAV_TYPE {adapter.state().mav_type}")

    def _rov_origin(self, vehicle: str) -> None:
        """The EKF origin of a vehicle on its local frame (the ROV, a BlueROV2 in the surface role):
        read, or set to the plan's when it has none."""
        rov = self.adapters[vehicle]
        origin = rov.read_origin(timeout_s=2.0)
        if origin is not None:
            self._add("rov_origin", vehicle, True, f"EKF origin {origin.lat_deg:.7f}, {origin.lon_deg:.7f}, {origin.alt_m:.1f} m (set by the vehicle or another tool)")
            return
        if not self.options.set_rov_origin:
            self._add("rov_origin", vehicle, False, "no EKF origin and --no-set-origin given: set one (e.g. BlueOS's DVL extension or QGC)")
            return
        origin = rov.set_origin(self.plan_origin)
        if vehicle == "auv":
            self.origin_set_here = origin is not None
        self._add("rov_origin", vehicle, origin is not None,
                  f"EKF origin set to the plan's origin {self.plan_origin.lat_deg:.7f}, {self.plan_origin.lon_deg:.7f}" if origin
                  else "SET_GPS_GLOBAL_ORIGIN sent but no GPS_GLOBAL_ORIGIN came back")

    def _wait_vehicle_s(self, adapter: VehicleAdapter, seconds: float, predicate) -> bool:
        """Wait up to ``seconds`` of the vehicle's time (bounded in wall time too)."""
        return adapter.wait_vehicle_s(predicate, seconds, poll_s=0.02) is not None

    def _estimators(self) -> dict[str, bool]:
        ready = {}
        for vehicle in ROV_FIRST:
            adapter = self.adapters[vehicle]
            def has_position(s, local=adapter.position_source == "local"):
                usable = s.ekf is not None and s.ekf.has_absolute_position
                return usable and (s.local_position_ned is not None if local else s.global_position is not None)
            ok = self._wait_vehicle_s(adapter, self.options.ekf_timeout_s, has_position)
            if ok and self.profiles[vehicle].waits_for_home:
                ok = self._wait_for_home(adapter)
            state = adapter.state()
            flags = ", ".join(state.ekf.flag_names()) if state.ekf else "no EKF_STATUS_REPORT"
            ready[vehicle] = ok
            self._add("estimator", vehicle, ok, f"EKF has a position ({flags})" if ok else
                      f"no absolute position after {self.options.ekf_timeout_s:g} s of vehicle time ({flags}); GUIDED would be refused")
        return ready

    def _wait_for_home(self, adapter: VehicleAdapter) -> bool:
        for _ in range(10):
            if adapter.state().home is not None:
                return True
            adapter.request_message(mavlink2.MAVLINK_MSG_ID_HOME_POSITION, timeout_s=0.5)
            if self._wait_vehicle_s(adapter, 2.0, lambda s: s.home is not None):
                return True
        return adapter.state().home is not None

    def _ugps_topside(self) -> None:
        """The Water Linked UGPS topside answers, in an API version the client reads."""
        from hardware.ugps import UgpsError

        client = self.ugps[0].feed.client
        try:
            about = client.about()
        except UgpsError as exc:
            self._add("ugps", "auv", False, str(exc))
            return
        counters = self.ugps[0].feed.counters
        self._add("ugps", "auv", True, f"UGPS topside {client.base_url}: {about.product_name} {about.version_short}; "
                  f"{counters.fixes} fixes so far ({counters.invalid} invalid)")

    def _registration(self) -> None:
        """Register the ROV's dead-reckoned frame in the plan frame (``mission.executor.registration``)."""
        rov = self.adapters["auv"]
        o = self.options.registration
        state = rov.state()
        origin = state.ekf_origin or self.plan_origin
        by_origin = FrameMap.from_origins(origin, self.plan_origin)
        how = self.options.auv_registration
        local = np.asarray(state.local_position_ned, dtype=float)
        if how == "keep" and rov.frame_map is not None:  # --resume (mission.executor.resume): registered from the log
            self._register(Registration("keep", rov.frame_map, None, local, rov.frame_map.to_plan(local), state.local_time_s, None,
                                        f"kept from the run log ({rov.frame_map.how}): plan = EKF + "
                                        f"{tuple(round(x, 2) for x in rov.frame_map.offset_ned)} m"))
            return
        if how == "ugps":
            if self.ugps is None:
                self._add("registration", "auv", False, "--auv-registration ugps needs the UGPS topside: give --ugps http://HOST[:PORT] "
                          "(Water Linked's default 192.168.2.94)")
                return
            registration, why = register_by_ugps(rov, self.ugps[0], self.ugps[1], self.options.ugps, sleep=self._sleep)
            if registration is None:
                self._add("registration", "auv", False, why)
                return
            gap = registration.frame_map.shift_m(by_origin)
            self._register(replace(registration, origin_gap_m=gap, text=registration.text + f": {gap:.2f} m from its origin's map"))
            return
        if how == "origin":
            setter = "set by CoralGuide to the plan's origin: right only if its dead reckoning started there" \
                if self.origin_set_here else "set by the vehicle or another tool"
            self._register(Registration("origin", by_origin, None, local, by_origin.to_plan(local), state.local_time_s, 0.0,
                                        f"by its EKF origin ({setter})"))
            return
        if how == "start":
            here_plan, what = self.track.start("auv"), "at its plan start"
        else:
            try:
                n, e = (float(x) for x in how.split(","))
            except ValueError:
                self._add("registration", "auv", False, f"--auv-registration {how!r}: use start, origin, N,E (plan metres) or ugps")
                return
            here_plan, what = np.array([n, e, 0.0]), f"at plan ({n:g}, {e:g})"
        rest = wait_at_rest(rov, o)
        if not rest.at_rest:
            self._add("registration", "auv", False, moving_text(rest, o, what))
            return
        state = rov.state()
        local = np.asarray(state.local_position_ned, dtype=float)
        frame_map = by_origin.registered(local, here_plan, axes="ne")
        gap = frame_map.shift_m(by_origin)
        registration = Registration(how, frame_map, o.placement_sigma_m, local, frame_map.to_plan(local), state.local_time_s, gap,
                                    f"{what} now, at rest (horizontally; depth from its pressure sensor): {gap:.2f} m from its "
                                    f"origin's map")
        if gap > o.origin_tolerance_m:
            question = disagreement_text(registration, by_origin, o)
            if not self._confirm("registration", question + ". Fly on this registration anyway?"):
                self._add("registration", "auv", False, question)
                return
            registration = replace(registration, text=registration.text + " (accepted by the operator)")
        self._register(registration)

    def _register(self, registration: Registration) -> None:
        self.adapters["auv"].set_frame_map(registration.frame_map)
        self.registration = registration
        self.rov_track = TrackWatch(self.adapters["auv"], registration, self.options.registration)  # its track from this moment on
        self._add("registration", "auv", True, registration.describe())

    def _surface_registration(self) -> None:
        """Where the surface BlueROV2's EKF frame sits in the plan frame.

        REGISTRATION OF THE SURFACE ROV - one place, to be routed through the ROV registration
        being rewritten: for now the same map the ROV's "origin" registration makes (its EKF
        origin, set to the plan's above, names its local (0, 0)).
        """
        rov = self.adapters["asv"]
        state = rov.state()
        by_origin = FrameMap.from_origins(state.ekf_origin or self.plan_origin, self.plan_origin)
        local = np.asarray(state.local_position_ned if state.local_position_ned is not None else np.zeros(3), dtype=float)
        registration = Registration("origin", by_origin, None, local, by_origin.to_plan(local), state.local_time_s, 0.0,
                                    "by its EKF origin (its DVL's dead reckoning starts there)")
        rov.set_frame_map(by_origin)
        self._add("registration", "asv", True, registration.describe())

    def _gps(self) -> None:
        """The boat's GPS fix; a BlueROV2 in the surface role has no GPS (its position source is
        checked as the ROV's is: ``_estimators``)."""
        if not self.profiles["asv"].has_gps:
            return
        state = self.adapters["asv"].state()
        fix = state.gps_fix_type
        ok = fix is not None and fix >= 3
        self._add("gps_fix", "asv", ok, f"GPS fix type {fix}, {state.gps_satellites} satellites" if fix is not None else "no GPS_RAW_INT from the boat")

    def _battery(self) -> None:
        for vehicle, adapter in self.adapters.items():
            s = adapter.state()
            if s.battery_remaining_pct is None:
                self._add("battery", vehicle, False, "battery level unknown (no SYS_STATUS)", blocking=False)
                continue
            ok = s.battery_remaining_pct >= self.options.min_battery_pct
            volts = f", {s.battery_voltage_v:.1f} V" if s.battery_voltage_v else ""
            self._add("battery", vehicle, ok, f"{s.battery_remaining_pct:.0f} %{volts} (need {self.options.min_battery_pct:g} %)")

    def _params(self) -> None:
        o = self.options
        found: dict[str, list] = {}

        def check(vehicle: str) -> None:
            rules = self.profiles[vehicle].param_rules(gcs_system_id=o.gcs_system_id, plan_speed_m_s=self.track.max_speed_m_s(vehicle))
            found[vehicle] = check_params(self.adapters[vehicle].params, rules, apply=o.apply_param_suggestions)

        threads = [self._timebase.Thread(check, f"params-{v}", args=(v,)) for v in self.adapters]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=30.0)
        for vehicle, findings in found.items():
            self.parameters[vehicle] = {f.name: f.value for f in findings if f.value is not None}
            for finding in findings:
                self._add(f"param {finding.name}", vehicle, finding.level == "ok", str(finding), blocking=finding.blocking)

    def _plan(self) -> None:
        report = check_plan(self.plan)
        if report.ok:
            self._add("plan_check", None, True, f"{self.plan.source}: clean ({len(self.plan.t_s)} samples, {self.track.duration_s:.1f} s)")
        else:
            first = "; ".join(str(v) for v in report.violations[:3])
            self._add("plan_check", None, False, f"{self.plan.source}: {len(report.violations)} violations ({first}); run coralguide check")

    def _starts(self) -> None:
        o = self.options
        for vehicle, adapter in self.adapters.items():
            here = adapter.state().position_plan_ned
            if here is None:
                why = " (not registered: see its registration item)" if vehicle == "auv" and self.registration is None else ""
                self._add("start_position", vehicle, False, "no position to compare with the plan start" + why)
                continue
            delta = self.profiles[vehicle].role.flattened(np.asarray(here, dtype=float) - self.track.start(vehicle))
            distance = float(np.linalg.norm(delta))
            if distance <= o.start_tolerance_m:
                self._add("start_position", vehicle, True, f"{distance:.2f} m from its plan start")
            elif distance <= o.approach_range_m:
                self._add("start_position", vehicle, True, f"{distance:.2f} m from its plan start: CoralGuide flies it there first")
            else:
                self._add("start_position", vehicle, False, f"{distance:.1f} m from its plan start, beyond the {o.approach_range_m:g} m "
                          "CoralGuide will approach on its own: bring it closer")
