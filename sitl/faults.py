"""Faults injected into the simulated vehicles on demand, from the command line or from tests.

A fault is written ``[VEHICLE:]KIND[:ARG][@T][+D]``: ``VEHICLE`` is ``auv`` (the ROV) or
``asv`` (the boat), ``@T`` the simulated time it starts (seconds since the simulator
started, which is when both vehicles boot; without it: at once), ``+D`` how long it
lasts in simulated seconds (without it: until cleared). Kinds (the default vehicle first):

====================  ==========  ============================================================
kind                  vehicles    what happens, and how the firmware reports and handles it
====================  ==========  ============================================================
``leak``              auv         the leak detector reads wet: "Leak Detected" every 20 s,
                                  FS_LEAK_ENABLE 2 surfaces an armed ROV
``battery:drain=Nx``  auv, asv    the pack loses charge N times faster than the current
                                  says (a failing cell): voltage falls, BATT_* failsafes
``battery:charge=P%`` auv, asv    the state of charge jumps to P % at T (once)
``dvl-dropout``       auv         the DVL sends nothing (and its A50 TCP API goes silent):
                                  the EKF dead-reckons, "EKF3 IMU0 stopped aiding" after
                                  ``dead_reckon_s``, FS_EKF_ACTION if enabled
``dvl-no-lock``       auv         the DVL reports no bottom lock (velocity_valid false)
``gps-loss``          asv         no GPS fix: GPS_RAW_INT fix 1, the EKF coasts then stops
                                  aiding, ArduRover's EKF failsafe holds (FS_EKF_ACTION 1)
``thruster:N[=E]``    auv, asv    motor N (ROV 1-6, boat 1 left / 2 right) gives E of its
                                  thrust (default 0: dead); no report, as neither firmware
                                  sees a motor without ESC telemetry
``ekf-variance``      auv, asv    compass and velocity test ratios 1.5 (a magnetic anomaly):
                                  FS_EKF_ACTION (Sub "EKF bad", 2 disarms; Rover "EKF
                                  variance", "EKF failsafe", HOLD)
``link-drop``         auv, asv    the vehicle's MAVLink endpoints go silent both ways; the
                                  sockets stay open, TCP clients stay connected
``link-close``        auv, asv    the endpoints are closed (TCP clients disconnected) and
                                  reopened on the same ports when the fault ends
====================  ==========  ============================================================

Where the table gives two vehicles the fault applies to the ROV unless one is named
(``asv:battery:drain=3x``). ``FaultInjector`` is the runner's control interface: its
``inject`` / ``clear`` are thread-safe and take effect at the next simulator tick; every
start and end is kept in ``events`` (simulated time, the fault, a line of text).
"""

from __future__ import annotations

import re
import threading
from dataclasses import dataclass, replace
from typing import Callable, Mapping, Sequence

from coralguide.vehicles import ROV_FIRST
from sitl.physics.sensors import DVL_DROPOUT, DVL_NO_LOCK, DVL_OK

MOTORS = {"auv": 6, "asv": 2}


@dataclass(frozen=True)
class _Kind:
    vehicles: tuple[str, ...]
    arg: str | None = None  # what ARG looks like, None: no argument
    part: str = ""  # what the other vehicle lacks


KINDS: dict[str, _Kind] = {
    "leak": _Kind(("auv",), part="leak detector"),
    "battery": _Kind(ROV_FIRST, "drain=Nx or charge=P%"),
    "dvl-dropout": _Kind(("auv",), part="DVL"),
    "dvl-no-lock": _Kind(("auv",), part="DVL"),
    "gps-loss": _Kind(("asv",), part="GPS"),
    "thruster": _Kind(ROV_FIRST, "N or N=EFFICIENCY"),
    "ekf-variance": _Kind(ROV_FIRST),
    "link-drop": _Kind(ROV_FIRST),
    "link-close": _Kind(ROV_FIRST),
}

_SPEC = re.compile(
    r"^(?:(?P<vehicle>[a-z]+):)?(?P<kind>[a-z-]+)(?::(?P<arg>[^@+]+))?"
    r"(?:@(?P<start>[0-9]+(?:\.[0-9]*)?))?(?:\+(?P<duration>[0-9]+(?:\.[0-9]*)?))?$"
)


@dataclass(frozen=True)
class Fault:
    """One fault: where, what, when (simulated s; None: at injection / until cleared)."""

    vehicle: str
    kind: str
    arg: str | None = None
    start_s: float | None = None
    duration_s: float | None = None
    drain_factor: float | None = None
    charge_fraction: float | None = None
    motor: int | None = None
    efficiency: float | None = None

    @property
    def label(self) -> str:
        """``vehicle:kind[:arg]`` as written."""
        return f"{self.vehicle}:{self.kind}" + (f":{self.arg}" if self.arg else "")

    def end_s(self) -> float | None:
        if self.duration_s is None or self.start_s is None:
            return None
        return self.start_s + self.duration_s


def parse_fault(text: str, *, source: str = "--fault") -> Fault:
    """``[VEHICLE:]KIND[:ARG][@T][+D]`` -> a ``Fault``; ValueError naming ``source``, the spec and the fix."""
    where = f"{source} {text!r}"
    spec = text.strip().lower()
    found = _SPEC.match(spec)
    if not found:
        raise ValueError(f"{where}: expected [VEHICLE:]KIND[:ARG][@T][+D], e.g. auv:leak@120 or gps-loss@90+30")
    vehicle, kind, arg = found["vehicle"], found["kind"], found["arg"]
    if vehicle is not None and vehicle not in ROV_FIRST:
        # "battery:drain=3x" parses as vehicle "battery": re-read it without a vehicle
        if vehicle in KINDS and found["kind"]:
            kind, arg, vehicle = vehicle, found["kind"] + (f":{arg}" if arg else ""), None
        else:
            raise ValueError(f"{where}: vehicle {vehicle!r} is not auv (the ROV) or asv (the boat)")
    if kind not in KINDS:
        raise ValueError(f"{where}: unknown fault {kind!r}; choose one of {', '.join(KINDS)}")
    info = KINDS[kind]
    vehicle = vehicle or info.vehicles[0]
    if vehicle not in info.vehicles:
        which = "the ROV" if vehicle == "auv" else "the boat"
        raise ValueError(f"{where}: {which} has no {info.part}; {kind} is for {' or '.join(info.vehicles)}")
    if (arg is None) != (info.arg is None):
        need = f"takes {info.arg}" if info.arg else "takes no argument"
        raise ValueError(f"{where}: {kind} {need}")
    start = float(found["start"]) if found["start"] else None
    duration = float(found["duration"]) if found["duration"] else None
    if duration is not None and duration <= 0:
        raise ValueError(f"{where}: the duration after '+' must be positive")
    fault = Fault(vehicle, kind, arg, start, duration)
    if kind == "battery":
        return _battery(where, fault)
    if kind == "thruster":
        return _thruster(where, fault)
    return fault


def _battery(where: str, fault: Fault) -> Fault:
    name, _, value = (fault.arg or "").partition("=")
    try:
        if name == "drain" and value.endswith("x"):
            factor = float(value[:-1])
            if factor >= 1.0:
                return replace(fault, drain_factor=factor)
        if name == "charge" and value.endswith("%"):
            pct = float(value[:-1])
            if 0.0 <= pct <= 100.0:
                return replace(fault, charge_fraction=pct / 100.0)
    except ValueError:
        pass
    raise ValueError(f"{where}: battery takes drain=Nx (N >= 1, e.g. drain=3x) or charge=P% (0-100, e.g. charge=20%)")


def _thruster(where: str, fault: Fault) -> Fault:
    number, _, eff = (fault.arg or "").partition("=")
    count = MOTORS[fault.vehicle]
    try:
        motor = int(number)
        efficiency = float(eff) if eff else 0.0
    except ValueError:
        motor, efficiency = -1, -1.0
    if not 1 <= motor <= count or not 0.0 <= efficiency < 1.0:
        raise ValueError(f"{where}: thruster takes a motor 1-{count} of the {fault.vehicle} "
                         f"and optionally its remaining efficiency 0-1, e.g. thruster:3 or thruster:3=0.5")
    return replace(fault, motor=motor, efficiency=efficiency)


@dataclass(frozen=True)
class FaultEvent:
    """A fault starting or ending at ``time_s`` (simulated)."""

    time_s: float
    fault: Fault
    what: str  # "start" | "end"
    text: str


@dataclass
class FaultTargets:
    """What the injector acts on, per vehicle: the physics vehicle, its autopilot and its
    MAVLink endpoints (``GatedEndpoint``)."""

    vehicles: Mapping[str, object]
    autopilots: Mapping[str, object]
    endpoints: Mapping[str, Sequence[object]]


@dataclass
class _Scheduled:
    fault: Fault
    started: bool = False


class FaultInjector:
    """The runner's fault control interface (see the module docstring).

    ``inject("auv:leak@120")`` / ``inject(Fault(...))`` and ``clear()`` may be called from
    any thread; ``apply(now_s)`` is the runner's, once per tick.
    """

    def __init__(self, targets: FaultTargets, *, on_event: Callable[[FaultEvent], None] | None = None) -> None:
        self._targets = targets
        self._on_event = on_event
        self._lock = threading.Lock()
        self._incoming: list[Fault] = []
        self._clear_requests: list[tuple[str | None, str | None]] = []
        self._scheduled: list[_Scheduled] = []
        self._active_snapshot: list[Fault] = []
        self._events: list[FaultEvent] = []
        self._reopen_failed: set[str] = set()
        self._next_change_s = float("inf")  # simulated time of the next scheduled start or end

    # ------------------------------------------------------------------ any thread

    def inject(self, fault: str | Fault) -> Fault:
        """Schedule ``fault`` (a spec string or a ``Fault``); without a start it starts at the next tick."""
        parsed = parse_fault(fault, source="fault") if isinstance(fault, str) else fault
        if parsed.kind not in KINDS or parsed.vehicle not in KINDS[parsed.kind].vehicles:
            raise ValueError(f"fault {parsed.label}: not a fault this simulator knows for {parsed.vehicle}")
        with self._lock:
            self._incoming.append(parsed)
        return parsed

    def clear(self, kind: str | None = None, vehicle: str | None = None) -> None:
        """End every fault (of ``kind``, on ``vehicle``, if given) at the next tick."""
        with self._lock:
            self._clear_requests.append((kind, vehicle))

    def active(self) -> list[Fault]:
        """The faults in force after the last tick."""
        with self._lock:
            return list(self._active_snapshot)

    @property
    def events(self) -> list[FaultEvent]:
        """Every start and end so far, oldest first."""
        with self._lock:
            return list(self._events)

    # ------------------------------------------------------------------ the runner's thread

    def apply(self, now_s: float) -> None:
        """Start and end what is due at simulated time ``now_s`` and set the vehicles' state."""
        if not (self._incoming or self._clear_requests or self._reopen_failed) and now_s + 1e-9 < self._next_change_s:
            return  # nothing to start or end yet (the lists are only swapped whole: this peek is safe)
        with self._lock:
            incoming, self._incoming = self._incoming, []
            clears, self._clear_requests = self._clear_requests, []
        touched: set[tuple[str, str]] = set()
        for fault in incoming:
            start = fault.start_s if fault.start_s is not None else now_s
            self._scheduled.append(_Scheduled(replace(fault, start_s=start)))
        for kind, vehicle in clears:
            for item in list(self._scheduled):
                f = item.fault
                if (kind is None or f.kind == kind) and (vehicle is None or f.vehicle == vehicle):
                    self._scheduled.remove(item)
                    if item.started:
                        self._log(now_s, f, "end", "cleared")
                        touched.add((f.vehicle, f.kind))
        for item in list(self._scheduled):
            f = item.fault
            if not item.started and now_s + 1e-9 >= (f.start_s or 0.0):
                item.started = True
                self._log(now_s, f, "start", "")
                touched.add((f.vehicle, f.kind))
                if f.charge_fraction is not None:
                    self._targets.vehicles[f.vehicle].battery.set_charge(f.charge_fraction)  # type: ignore[attr-defined]
            end = f.end_s()
            if item.started and end is not None and now_s + 1e-9 >= end:
                self._scheduled.remove(item)
                self._log(now_s, f, "end", "")
                touched.add((f.vehicle, f.kind))
        for vehicle in ROV_FIRST:
            if vehicle in self._reopen_failed:
                touched.add((vehicle, "link-close"))
        for vehicle, kind in touched:
            self._refresh(vehicle, kind, now_s)
        if touched or incoming or clears:
            with self._lock:
                self._active_snapshot = [i.fault for i in self._scheduled if i.started]
        pending = [i.fault.start_s or 0.0 for i in self._scheduled if not i.started]
        pending += [end for i in self._scheduled if i.started and (end := i.fault.end_s()) is not None]
        self._next_change_s = min(pending, default=float("inf"))

    def _active(self, vehicle: str, *kinds: str) -> list[Fault]:
        return [i.fault for i in self._scheduled if i.started and i.fault.vehicle == vehicle and i.fault.kind in kinds]

    def _refresh(self, vehicle: str, kind: str, now_s: float) -> None:
        t = self._targets
        physics, autopilot = t.vehicles[vehicle], t.autopilots[vehicle]
        if kind == "leak":
            autopilot.set_leak(bool(self._active(vehicle, "leak")))  # type: ignore[attr-defined]
        elif kind == "battery":
            factor = 1.0
            for f in self._active(vehicle, "battery"):
                factor *= f.drain_factor or 1.0
            physics.battery.drain_factor = factor  # type: ignore[attr-defined]
        elif kind == "thruster":
            efficiency: dict[int, float] = {}
            for f in self._active(vehicle, "thruster"):
                assert f.motor is not None and f.efficiency is not None
                efficiency[f.motor] = min(efficiency.get(f.motor, 1.0), f.efficiency)
            physics.set_thruster_efficiency(efficiency)  # type: ignore[attr-defined]
        elif kind in ("dvl-dropout", "dvl-no-lock"):
            state = DVL_DROPOUT if self._active(vehicle, "dvl-dropout") else DVL_NO_LOCK if self._active(vehicle, "dvl-no-lock") else DVL_OK
            physics.set_dvl_state(state)  # type: ignore[attr-defined]
        elif kind == "gps-loss":
            physics.set_gps_lost(bool(self._active(vehicle, "gps-loss")))  # type: ignore[attr-defined]
        elif kind == "ekf-variance":
            autopilot.set_ekf_variance_fault(bool(self._active(vehicle, "ekf-variance")))  # type: ignore[attr-defined]
        elif kind in ("link-drop", "link-close"):
            self._refresh_link(vehicle, now_s)

    def _refresh_link(self, vehicle: str, now_s: float) -> None:
        drop, close = bool(self._active(vehicle, "link-drop")), bool(self._active(vehicle, "link-close"))
        for gate in self._targets.endpoints[vehicle]:
            gate.silence(drop)  # type: ignore[attr-defined]
            if close:
                gate.shut()  # type: ignore[attr-defined]
                continue
            try:
                gate.reopen()  # type: ignore[attr-defined]
            except OSError as exc:
                if vehicle not in self._reopen_failed:
                    self._reopen_failed.add(vehicle)
                    fault = Fault(vehicle, "link-close")
                    self._log(now_s, fault, "error", f"cannot reopen port {gate.port} ({exc.strerror or exc}); retrying")  # type: ignore[attr-defined]
                return
        self._reopen_failed.discard(vehicle)

    def _log(self, now_s: float, fault: Fault, what: str, note: str) -> None:
        verb = {"start": "started", "end": "ended", "error": "failed"}.get(what, what)
        text = f"fault {fault.label} {verb} at {now_s:.1f} s" + (f" ({note})" if note else "")
        event = FaultEvent(now_s, fault, what, text)
        with self._lock:
            self._events.append(event)
        if self._on_event is not None:
            self._on_event(event)


def parse_faults(texts: Sequence[str] | None) -> list[Fault]:
    """Every ``--fault`` given (ValueError on the first bad one)."""
    return [parse_fault(t) for t in texts or ()]


__all__ = ["Fault", "FaultEvent", "FaultInjector", "FaultTargets", "KINDS", "parse_fault", "parse_faults"]
