"""Mission executor: flies a CoralGuide plan on the vehicles over MAVLink (not built yet)."""
