"""What each vehicle will do once CoralGuide leaves it: said before it is left.

When the executor releases the vehicles (``--on-done release``, the end of the unattended
hold, the operator's release key), each is put in its hold mode and then its own failsafes
decide, from the parameters it reports: ArduSub's GCS and pilot-input failsafes
(``FS_GCS_ENABLE`` after ``FS_GCS_TIMEOUT``, ``FS_PILOT_INPUT`` after ``FS_PILOT_TIMEOUT``;
a disarmed BlueROV2 floats up and drifts), ArduRover's (``FS_GCS_ENABLE`` with ``FS_ACTION``),
and the boat's hold mode itself (LOITER keeps station within ``LOIT_RADIUS``; HOLD stops the
motors and the boat drifts). Values: ArduPilot 4.5-4.7 parameter tables.
"""

from __future__ import annotations

from typing import Callable

SUB_GCS = {0: None, 1: "only warns", 2: "disarms it (it floats up and drifts)", 3: "puts it in depth hold (ALT_HOLD: it drifts with the water)",
           4: "surfaces it (SURFACE), then it drifts"}
SUB_PILOT = {0: None, 1: "only warns", 2: "disarms it (it floats up and drifts)"}
ROVER_ACTION = {0: "does nothing (it keeps its hold mode)", 1: "drives it home (RTL)", 2: "puts it in HOLD (motors stop: it drifts)",
                3: "drives it home (SmartRTL, else RTL)", 4: "drives it home (SmartRTL), else HOLD", 5: "terminates it (motors off: it drifts)",
                6: "puts it in LOITER (keeps station), else HOLD"}
DEFAULT_GCS_TIMEOUT_S = 5.0


def _seconds(value: float | None, default: float) -> float:
    return float(value) if value is not None else default


def rov_after_release(params: dict[str, float], hold_mode: str) -> str:
    """The ROV's own failsafes once nobody sends heartbeats or pilot input."""
    fates = []
    gcs, pilot = params.get("FS_GCS_ENABLE"), params.get("FS_PILOT_INPUT")
    if gcs is not None and SUB_GCS.get(int(gcs)):
        fates.append((_seconds(params.get("FS_GCS_TIMEOUT"), DEFAULT_GCS_TIMEOUT_S), f"its GCS failsafe (FS_GCS_ENABLE {int(gcs)}) {SUB_GCS[int(gcs)]}"))
    if pilot is not None and SUB_PILOT.get(int(pilot)):
        fates.append((_seconds(params.get("FS_PILOT_TIMEOUT"), 3.0), f"its pilot-input failsafe (FS_PILOT_INPUT {int(pilot)}) {SUB_PILOT[int(pilot)]}"))
    if gcs is None and pilot is None:
        return f"ROV: {hold_mode}; its failsafe parameters were not read: it may disarm about {DEFAULT_GCS_TIMEOUT_S:g} s from now"
    if not fates:
        return f"ROV: {hold_mode}, with its GCS and pilot-input failsafes off: it holds until its battery or its estimator fails"
    fates.sort()
    return f"ROV: {hold_mode}; in {fates[0][0]:g} s " + "; ".join(text for _, text in fates[:1]) + \
        "".join(f" (and in {t:g} s {text})" for t, text in fates[1:])


def boat_after_release(params: dict[str, float], hold_mode: str) -> str:
    """The boat's hold mode and GCS failsafe once nobody sends heartbeats."""
    if hold_mode == "LOITER":
        radius = params.get("LOIT_RADIUS")
        held = f"LOITER keeps station by itself (drifting inside LOIT_RADIUS {radius:g} m)" if radius is not None else \
            "LOITER keeps station by itself (drifting inside LOIT_RADIUS)"
    else:
        held = f"{hold_mode} stops its motors: it drifts with the current"
    gcs = params.get("FS_GCS_ENABLE")
    if gcs is None:
        return f"boat: {held}; its GCS failsafe was not read"
    if int(gcs) == 0:
        return f"boat: {held}; its GCS failsafe is off (FS_GCS_ENABLE 0), so that lasts while its battery and GPS do"
    action = params.get("FS_ACTION")
    what = ROVER_ACTION.get(int(action), f"acts as FS_ACTION {int(action)} says") if action is not None else "acts (FS_ACTION not read)"
    return f"boat: {held}; in {_seconds(params.get('FS_GCS_TIMEOUT'), DEFAULT_GCS_TIMEOUT_S):g} s its GCS failsafe {what}"


def surface_rov_after_release(params: dict[str, float], hold_mode: str) -> str:
    """A BlueROV2 in the surface role: the ROV's own failsafes (``rov_after_release``), under its name."""
    return "surface BlueROV2" + rov_after_release(params, hold_mode)[len("ROV"):]


def release_statement(surface_fate: str, rov_fate: str) -> str:
    """Both vehicles' fates (each vehicle profile's ``after_release``) in one line."""
    return "released: " + surface_fate + ". " + rov_fate + "."


# What the statement needs beyond what preflight's parameter checks read.
_MORE = {"asv": ("FS_GCS_TIMEOUT", "LOIT_RADIUS"), "auv": ("FS_GCS_TIMEOUT",)}


def read_release_params(adapters: dict, known: dict[str, dict[str, float]], reachable: Callable[[str], bool]) -> dict[str, dict[str, float]]:
    """``known`` (preflight's parameters) completed with what the statement also needs, read from
    each reachable vehicle now (a second at most each)."""
    params = {v: dict(known.get(v, {})) for v in adapters}
    for v, names in _MORE.items():
        missing = [n for n in names if n not in params.get(v, {})]
        if v in adapters and missing and reachable(v):
            read = adapters[v].params.read_many(missing, timeout_s=1.0)
            params[v].update({n: p.value for n, p in read.items() if p is not None})
    return params
