"""Fuzzing the MAVLink input: random bytes and valid-but-weird messages never break the autopilot.

Both personalities get, through their real UDP and TCP endpoints, random byte strings,
corrupted packets and well-formed messages of the kinds they handle with random
field values (NaN, infinities, extreme integers, odd frames and masks, random command
ids, other system ids). Afterwards no handler may have raised and the vehicle must
still answer.
"""

from __future__ import annotations

import socket
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mavlink_fakes import ORIGIN, KinematicVehicle, connect_client, of_type
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink import ArduRoverAutopilot, ArduSubAutopilot, AutopilotOptions, open_endpoint

pytestmark = pytest.mark.timeout(60)

_MESSAGES = [
    "HEARTBEAT", "SET_MODE", "COMMAND_LONG", "COMMAND_INT", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET",
    "REQUEST_DATA_STREAM", "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE", "SET_POSITION_TARGET_LOCAL_NED",
    "SET_POSITION_TARGET_GLOBAL_INT", "SET_GPS_GLOBAL_ORIGIN", "TIMESYNC", "MISSION_COUNT", "MISSION_ITEM_INT",
    "MISSION_ITEM", "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT", "MISSION_ACK", "SET_ATTITUDE_TARGET", "SYSTEM_TIME", "STATUSTEXT", "ATTITUDE",
    "VISION_POSITION_DELTA", "SETUP_SIGNING", "GLOBAL_VISION_POSITION_ESTIMATE",
]  # fmt: skip
_CLASSES = [mavlink2.mavlink_map[getattr(mavlink2, f"MAVLINK_MSG_ID_{name}")] for name in _MESSAGES]
_COMMANDS = [16, 17, 20, 21, 115, 176, 178, 179, 185, 192, 246, 300, 400, 401, 410, 510, 511, 512, 520, 42007]

_INT_RANGES = {
    "uint8_t": (0, 2**8 - 1), "int8_t": (-(2**7), 2**7 - 1), "uint16_t": (0, 2**16 - 1), "int16_t": (-(2**15), 2**15 - 1),
    "uint32_t": (0, 2**32 - 1), "int32_t": (-(2**31), 2**31 - 1), "uint64_t": (0, 2**64 - 1), "int64_t": (-(2**63), 2**63 - 1),
}  # fmt: skip


def _scalar(name: str, ftype: str) -> st.SearchStrategy[Any]:
    if name in ("target_system", "target", "target_component"):
        return st.sampled_from([0, 1, 2]) | st.integers(0, 255)
    if name == "command":
        return st.sampled_from(_COMMANDS) | st.integers(0, 2**16 - 1)
    if name in ("param1", "param2"):
        return st.sampled_from([0.0, 1.0, 4.0, 19.0, 2989.0, 21196.0, -1.0]) | st.floats(width=32)
    if ftype == "float":
        return st.floats(width=32)
    if ftype == "double":
        return st.floats()
    low, high = _INT_RANGES[ftype]
    return st.integers(low, high)


def _message(cls: type) -> st.SearchStrategy[Any]:
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    fields = []
    for name, ftype in zip(cls.fieldnames, cls.fieldtypes):
        n = lengths.get(name, 0)
        if ftype == "char":
            fields.append(st.binary(max_size=max(n, 1)))
        elif n:
            fields.append(st.lists(_scalar(name, ftype), min_size=n, max_size=n))
        else:
            fields.append(_scalar(name, ftype))
    return st.tuples(*fields).map(lambda values: cls(*values))


# commands and targets are where most of the decoding happens: draw them more often
_WEIGHTED = _CLASSES + [mavlink2.MAVLink_command_long_message, mavlink2.MAVLink_command_int_message] * 6 + [
    mavlink2.MAVLink_set_position_target_local_ned_message, mavlink2.MAVLink_set_position_target_global_int_message
] * 3
_ANY_MESSAGE = st.sampled_from(_WEIGHTED).flatmap(_message)
_WELL_FORMED = st.tuples(st.just("msg"), _ANY_MESSAGE, st.booleans())
_INPUT = st.one_of(
    _WELL_FORMED,
    _WELL_FORMED,
    _WELL_FORMED,
    st.tuples(st.just("bytes"), st.binary(max_size=300), st.booleans()),
    st.tuples(st.just("corrupt"), _ANY_MESSAGE, st.integers(0, 2**16)),
)


class _Rig:
    def __init__(self, cls: type) -> None:
        self.udp = open_endpoint("udpin:127.0.0.1:0")
        self.tcp = open_endpoint("tcpin:127.0.0.1:0")
        gps = cls is ArduRoverAutopilot
        self.vehicle = KinematicVehicle(has_gps=gps, has_dvl=not gps)
        options = AutopilotOptions.fast(ekf_start_s=0.2, gps_origin_delay_s=0.5, initialising_s=0.2)
        self.autopilot = cls(self.vehicle, [self.udp, self.tcp], origin=ORIGIN, options=options)
        self.raw_udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.raw_tcp = socket.create_connection(("127.0.0.1", self.tcp.port))
        self.encoder = mavlink2.MAVLink(None, 255, 190)
        self.now_s = 0.0
        self.step()

    def step(self) -> None:
        self.now_s += 0.05
        self.vehicle.step(0.05)
        self.autopilot.update(self.now_s)

    def feed(self, item: tuple[str, Any, Any]) -> None:
        kind, payload, extra = item
        if kind == "bytes":
            data = payload
        else:
            try:
                data = payload.pack(self.encoder)
            except Exception:  # noqa: BLE001 - some random values cannot be packed: nothing to send
                return
            if kind == "corrupt":
                i = extra % len(data)
                data = data[:i] + bytes([(data[i] + 1 + extra // 256) % 256]) + data[i + 1 :]
        if kind == "msg" and extra:
            self.raw_tcp.sendall(data)
        else:
            self.raw_udp.sendto(data, ("127.0.0.1", self.udp.port))
        self.step()

    def close(self) -> None:
        self.raw_udp.close()
        self.raw_tcp.close()
        self.autopilot.close()


@pytest.mark.parametrize("cls", [ArduSubAutopilot, ArduRoverAutopilot])
def test_random_input_never_breaks_the_autopilot(cls: type) -> None:
    rig = _Rig(cls)

    @settings(max_examples=400, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])  # fmt: skip
    @given(st.lists(_INPUT, min_size=3, max_size=12))
    def feed_all(items: list[tuple[str, Any, Any]]) -> None:
        for item in items:
            rig.feed(item)
        assert rig.autopilot.handler_errors == 0

    try:
        feed_all()
        client = connect_client(rig.udp.client_url)
        try:
            client.mav.command_long_send(0, 0, 512, 0, 0, 0, 0, 0, 0, 0, 0)  # REQUEST_MESSAGE HEARTBEAT, broadcast
            heartbeat = None
            for _ in range(100):
                rig.step()
                for msg in iter(lambda: client.recv_match(blocking=False), None):
                    if of_type("HEARTBEAT")(msg):
                        heartbeat = msg
                if heartbeat is not None:
                    break
            assert heartbeat is not None and heartbeat.autopilot == 3
            assert heartbeat.type in (10, 11, 12)
        finally:
            client.close()
        assert rig.autopilot.handler_errors == 0
    finally:
        rig.close()
