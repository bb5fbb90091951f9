"""The operator's console: a textual TUI over the executor's state/event stream.

It holds no MAVLink connection of its own. What it knows comes from the ``EventBus``
(``mission.events``) as the run log's dicts (``/mission/state``, ``/mission/events``),
or from a recorded run log played back; what it does goes through the executor's
thread-safe commands and its confirmation hook.

Modules: ``model`` (what the console knows, fed from any thread), ``gate`` (the
executor's confirmation hook answered by key presses), ``feeds`` (the bus and the idle
vehicles into the model), ``control`` (the operator's commands), ``scene`` (geometry of
the top and side views), ``format`` (the panels' text), ``widgets``, ``screens``,
``app`` (``ConsoleApp``), ``remote`` (the console in a process of its own, joined to the
flying one by a socket pair), ``replay`` (a run log played back) and ``run`` (the commands'
entry points). ``textual`` is imported by ``widgets``, ``screens`` and ``app`` only.
"""
