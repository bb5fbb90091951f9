"""Real ArduPilot SITL: the launcher of the ``ardusub`` / ``ardurover`` binaries, the JSON
physics bridge that flies them in the built-in world, their parameters, and the session that
puts them together (``coralguide sitl --ardupilot``; docs/simulator.md)."""
