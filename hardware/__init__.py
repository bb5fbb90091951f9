"""Talking to the vehicles and sensors: MAVLink links, the ArduSub / ArduRover adapters, frames
between each vehicle and the plan, telemetry, the DVL A50 driver, the EKFs.
Imports nothing else of CoralGuide's. See docs/hardware.md."""
