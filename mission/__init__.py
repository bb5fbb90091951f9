"""Flying a CoralGuide plan on both vehicles over MAVLink: the executor (preflight, arming,
approach, setpoints on the plan's clock, sync, tether, failsafes, replanning), its state/event
stream, the command line (``run``, ``demo``, ``tui``, ``upload``), the operator's console
(``mission.tui``) and the flown evaluation (``mission.sweep``). See docs/user-guide.md."""
