"""Flying a CoralGuide plan on both vehicles over MAVLink.

``mission.executor`` is the executor and its phases (preflight, arming, the approach, setpoints
on the plan's clock, sync, tether, failsafes, replanning, the mission's end, resuming); beside
it, what the executor, the console and the sweep share or are wired by: ``events`` (the
state/event bus), ``session`` (the vehicles' links), ``recording`` (the run log), ``flight``
(one run: session, executor, recording), ``progress`` (the headless run's progress line),
``upload`` (the AUTO fallback) and ``cli`` (``run``, ``demo``, ``tui``, ``upload``). On top: the
operator's console (``mission.tui``) and the flown evaluation (``mission.sweep``). See
docs/user-guide.md."""
