"""MAVLink telemetry logs (.tlog, as QGroundControl and MAVProxy write them): each frame
preceded by its receipt time, 8 bytes big-endian UNIX microseconds. Read with
pymavlink's ``mavutil``, together with the plan that was flown.

Each vehicle is recognised by its MAVLink system id (ROV 1 and boat 2 by default, as
``coralguide sitl`` and ArduPilot SITL instances 0 and 1 use). Ground truth comes from
``SIM_STATE`` when a simulator sent it; the autopilots' own position
(``GLOBAL_POSITION_INT``) stands in for the executor's estimate.
"""

from __future__ import annotations

import struct
from pathlib import Path

from coralguide.planfile import PlanData
from logs.reader import LogFileError
from logs.rundata import Columns, RunData, geodetic_track, global_position_row, sim_state_row

DEFAULT_SYSIDS = {"auv": 1, "asv": 2}
_PLAUSIBLE_US = (946_684_800 * 10**6, 4_102_444_800 * 10**6)  # years 2000 to 2100
_TYPES = ["SIM_STATE", "GLOBAL_POSITION_INT"]


def looks_like_tlog(path: str | Path) -> bool:
    """A plausible UNIX-microsecond timestamp followed by a MAVLink 1 or 2 start byte."""
    with open(path, "rb") as f:
        head = f.read(9)
    if len(head) < 9:
        return False
    (usec,) = struct.unpack(">Q", head[:8])
    return _PLAUSIBLE_US[0] <= usec <= _PLAUSIBLE_US[1] and head[8] in (0xFE, 0xFD)


def load_tlog(path: str | Path, plan: PlanData, sysids: dict[str, int] | None = None) -> RunData:
    """SIM_STATE and GLOBAL_POSITION_INT of both vehicles from a .tlog; raises ``LogFileError``."""
    from pymavlink import mavutil

    source = str(path)
    ids = dict(DEFAULT_SYSIDS if sysids is None else sysids)
    by_sysid = {sysid: v for v, sysid in ids.items()}
    if len(by_sysid) != len(ids):
        raise LogFileError(source, "--asv-sysid/--auv-sysid", f"both vehicles have system id {ids['asv']}; give each its own")
    p = Path(path)
    if not looks_like_tlog(p):
        raise LogFileError(source, "(file)", "not a MAVLink telemetry log (.tlog: 8-byte big-endian UNIX microseconds before "
                           "each frame) nor an MCAP run log; give a .mcap from `coralguide run` or a .tlog from QGC/MAVProxy")  # fmt: skip
    rows = {t: {v: Columns(7) for v in ids} for t in _TYPES}
    others: dict[int, int] = {}
    frames = bad = 0
    conn = mavutil.mavlink_connection(str(p), dialect="ardupilotmega", robust_parsing=True)
    try:
        while True:
            msg = conn.recv_match(blocking=False)
            if msg is None:
                break
            kind = msg.get_type()
            if kind == "BAD_DATA":
                bad += 1
                continue
            frames += 1
            sysid = msg.get_srcSystem()
            vehicle = by_sysid.get(sysid)
            if vehicle is None:
                others[sysid] = others.get(sysid, 0) + 1
                continue
            if kind in rows:
                make_row = sim_state_row if kind == "SIM_STATE" else global_position_row
                rows[kind][vehicle].append(make_row(int(round(msg._timestamp * 1e9)), msg.to_dict()))
        leftover = conn.mav.buf_len()
    finally:
        conn.close()
    warnings = []
    if frames == 0:
        raise LogFileError(source, "(file)", "holds no MAVLink frames that pymavlink can decode; is it a telemetry log?")
    if bad:
        warnings.append(f"{source}: {bad} stretches of bytes are not MAVLink frames (a damaged log?); skipped")
    if leftover:
        warnings.append(f"{source}: the last {leftover} bytes are an incomplete frame (the log is cut short); analysed what is before")
    missing = [v for v in ids if not len(rows["SIM_STATE"][v]) and not len(rows["GLOBAL_POSITION_INT"][v])]
    if missing:
        seen = ", ".join(f"{s} ({n} frames)" for s, n in sorted(others.items())) or "none"
        hint = f"system ids of other senders: {seen}; map them with --asv-sysid / --auv-sysid"
        warnings.append(f"{source}: no position of the {' and '.join(m.upper() for m in missing)} "
                        f"(system id {', '.join(str(ids[m]) for m in missing)}); {hint}")  # fmt: skip
    origin = plan.origin
    truth = {v: geodetic_track(r, origin) for v, r in rows["SIM_STATE"].items() if len(r)}
    autopilot = {v: geodetic_track(r, origin) for v, r in rows["GLOBAL_POSITION_INT"].items() if len(r)}
    return RunData(source=source, kind="tlog", plans={0: plan}, plan_log_ns={0: 0}, states=None, truth=truth,
                   autopilot=autopilot, warnings=warnings)  # fmt: skip
