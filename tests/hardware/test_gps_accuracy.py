"""GPS_RAW_INT's accuracy as the boat's filter reads it: ``h_acc`` (mm) when the receiver says,
else ``eph`` (which ArduPilot fills with HDOP x 100, the built-in simulator with centimetres)."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from coralguide.geodesy import GeoPoint
from tests.support.memory_link import memory_vehicles

ORIGIN = GeoPoint(56.55, 2.25, 0.0)


def _raw(voice, *, eph: int, h_acc: int) -> bytes:
    voice.boot_ms += 100
    return voice.pack(mavlink2.MAVLink_gps_raw_int_message(voice.boot_ms * 1000, 3, 565500000, 22500000, 0, eph, 120, 50, 9000, 14,
                                                           0, h_acc, 1500, 300, 0, 0))


@pytest.mark.parametrize("eph, h_acc, expected_h_acc, expected_accuracy", [
    (80, 1800, 1.8, 1.8),  # ArduPilot: HDOP 0.8, the receiver's 1.8 m
    (80, 0, None, 0.8),  # no h_acc: eph read as metres (the simulator's convention)
])
def test_the_receivers_accuracy_is_taken_from_h_acc_when_it_says(eph, h_acc, expected_h_acc, expected_accuracy):
    vehicles = memory_vehicles(ORIGIN)
    try:
        boat = vehicles.adapters["asv"]
        boat.link.feed(_raw(vehicles.voices["asv"], eph=eph, h_acc=h_acc))
        state = boat.state()
        assert state.gps_eph_m == pytest.approx(eph / 100.0)
        assert state.gps_h_acc_m == (pytest.approx(expected_h_acc) if expected_h_acc is not None else None)
        assert state.gps_accuracy_m == pytest.approx(expected_accuracy)
    finally:
        vehicles.close()
