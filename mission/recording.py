"""Every run on record: the executor's bus, written to an MCAP run log (``logs.recorder``).

``record_run`` subscribes a recorder to the bus: every MAVLink frame in and out of both
links (with the decoded message), every snapshot (``/mission/state``) and event
(``/mission/events``), the plan and every replanned plan, and the parameters preflight read.
The subscriber has its own bounded queue and thread (``mission.events``): recording never
slows the setpoint stream, and a recorder that falls behind drops its oldest items (the
count is in the subscriber's ``dropped``; the final event says it). The recorder is closed
when the bus closes; a run killed mid-way still leaves a readable file (the recorder
flushes at least twice a second).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any, Callable

from coralguide.planfile import PlanData
from logs.recorder import RunRecorder
from mission.events import EventBus, MavlinkFrame, MissionEvent, MissionSnapshot, Subscriber


def run_metadata(plan: PlanData, *, command_line: list[str] | None = None, **extra: Any) -> dict[str, Any]:
    """The "coralguide" metadata record: versions, command line, scenario, plan source."""
    from importlib import metadata as importlib_metadata

    def version(package: str) -> str:
        try:
            return importlib_metadata.version(package)
        except importlib_metadata.PackageNotFoundError:
            return "unknown"

    return {
        "coralguide": version("coralguide"), "python": sys.version.split()[0], "pymavlink": version("pymavlink"),
        "mcap": version("mcap"), "command_line": " ".join(command_line if command_line is not None else sys.argv),
        "scenario": plan.scenario, "plan_source": plan.source, "started_unix_s": time.time(),
        "asv_vehicle": plan.asv_vehicle, **extra,
    }


def record_run(bus: EventBus, path: str | Path, plan: PlanData, *, metadata: dict[str, Any],
               parameters: Callable[[], dict[str, dict[str, float]]] | None = None, live: Any = None,
               maxlen: int = 200_000) -> tuple[RunRecorder, Subscriber]:
    """Open the run log at ``path`` and feed it from ``bus`` until the bus closes."""
    recorder = RunRecorder.open(path, metadata=metadata, live=live)
    recorder.write_plan(plan.raw, bus.timebase.time_ns(), plan_id=0)
    wrote_parameters = False

    def on_frame(frame: MavlinkFrame) -> None:
        recorder.write_mavlink(frame.vehicle, frame.direction, frame.raw, frame.log_time_ns, msg=frame.msg)

    def on_snapshot(snapshot: MissionSnapshot) -> None:
        recorder.write_state(snapshot.to_dict(), int(snapshot.log_time_s * 1e9))

    def on_event(event: MissionEvent) -> None:
        nonlocal wrote_parameters
        if event.kind == "replan" and "plan" in event.data:
            recorder.write_plan(event.data["plan"], int(event.log_time_s * 1e9), plan_id=int(event.data["plan_id"]))
            event = MissionEvent(event.log_time_s, event.kind, event.text, event.level, event.vehicle, event.vehicle_time_s,
                                 {k: v for k, v in event.data.items() if k != "plan"})
        recorder.write_event(event.to_dict(), int(event.log_time_s * 1e9))
        if not wrote_parameters and parameters is not None and event.kind == "state":
            found = parameters()
            if found:
                for vehicle, values in found.items():
                    recorder.write_parameters(vehicle, values)
                wrote_parameters = True

    subscriber = bus.subscribe("recorder", on_frame=on_frame, on_snapshot=on_snapshot, on_event=on_event,
                               on_close=recorder.close, maxlen=maxlen)
    return recorder, subscriber
