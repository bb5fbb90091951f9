"""Simulated BlueROV2 (ArduSub) and BlueBoat (ArduRover) on MAVLink, and real ArduPilot SITL."""
