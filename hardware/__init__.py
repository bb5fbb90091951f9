"""Links to vehicles and sensors: MAVLink, ArduSub/ArduRover adapters, DVL, EKFs (not built yet)."""
