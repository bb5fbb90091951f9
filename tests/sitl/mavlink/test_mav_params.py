"""Parameter table and parameter protocol (ParamStore, ParamService) without sockets."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.param_defaults import ardurover_params, ardusub_params
from sitl.mavlink.param_service import ParamService
from sitl.mavlink.params import ParamSpec, ParamStore, ParamType, coerce, decode_param_id


def test_integer_parameters_are_cast_like_ap_param() -> None:
    assert coerce(2.7, ParamType.INT8) == 2.0
    assert coerce(-2.7, ParamType.INT8) == -2.0
    assert coerce(0.999, ParamType.INT16) == 1.0  # the +0.01 rounding bias of AP_Param::set_float
    assert coerce(1000.0, ParamType.INT8) == 127.0
    assert coerce(-1e12, ParamType.INT32) == float(-(2**31))
    assert coerce(1.25, ParamType.REAL32) == 1.25
    assert coerce(math.nan, ParamType.REAL32) is None
    assert coerce(math.inf, ParamType.INT16) is None


def test_store_rejects_bad_tables() -> None:
    with pytest.raises(ValueError, match="longer than 16"):
        ParamStore([ParamSpec("X" * 17, ParamType.INT8, 0)])
    with pytest.raises(ValueError, match="twice"):
        ParamStore([ParamSpec("A", ParamType.INT8, 0), ParamSpec("A", ParamType.INT8, 1)])


@pytest.mark.parametrize("specs", [ardusub_params(3), ardurover_params(7)])
def test_default_tables_are_valid_and_carry_the_system_id(specs: list[ParamSpec]) -> None:
    store = ParamStore(specs)
    assert store.get_int("SYSID_THISMAV") in (3, 7)
    assert store.get_int("SYSID_MYGCS") == 255
    assert "SR0_EXTRA1" in store and "SR3_PARAMS" in store
    assert [store.entry(i)[0] for i in range(len(store))] == list(store)


def test_sub_and_rover_defaults_match_the_reference() -> None:
    sub = ParamStore(ardusub_params())
    rover = ParamStore(ardurover_params())
    assert (sub.get("FS_GCS_ENABLE"), sub.get("FS_PILOT_INPUT"), sub.get("FS_PILOT_TIMEOUT")) == (2, 2, 3.0)
    assert (sub.get("SR0_EXTRA1"), sub.get("SR0_POSITION"), sub.get("SR0_EXT_STAT")) == (10, 3, 2)
    assert (rover.get("FRAME_CLASS"), rover.get("FS_GCS_ENABLE"), rover.get("FS_ACTION")) == (2, 0, 2)
    assert rover.get("SR0_EXTRA1") == 1 and rover.get("SR0_PARAMS") == 10


def _service() -> ParamService:
    return ParamService(ParamStore(ardusub_params()))


def test_read_by_name_replies_with_index_minus_one() -> None:
    reply = _service().handle_request_read(mavlink2.MAVLink_param_request_read_message(1, 1, b"SYSID_MYGCS", -1))
    assert reply is not None
    assert (reply.param_id, reply.param_value, reply.param_index) == ("SYSID_MYGCS", 255.0, 65535)
    assert reply.param_type == ParamType.INT16


def test_read_by_index_and_unknowns() -> None:
    service = _service()
    reply = service.handle_request_read(mavlink2.MAVLink_param_request_read_message(1, 1, b"", 0))
    assert reply is not None and reply.param_index == 0 and reply.param_id == "SYSID_THISMAV"
    assert reply.param_count == len(service.store)
    assert service.handle_request_read(mavlink2.MAVLink_param_request_read_message(1, 1, b"", 30000)) is None
    assert service.handle_request_read(mavlink2.MAVLink_param_request_read_message(1, 1, b"NO_SUCH", -1)) is None


def test_set_casts_notifies_and_ignores_unknown_or_nan() -> None:
    changed: list[str] = []
    service = ParamService(ParamStore(ardusub_params()), changed.append)
    reply = service.handle_set(mavlink2.MAVLink_param_set_message(1, 1, b"FS_GCS_ENABLE", 3.9, 9))
    assert reply is not None and reply.param_value == 3.0 and reply.param_index == 65535
    assert changed == ["FS_GCS_ENABLE"]
    assert service.handle_set(mavlink2.MAVLink_param_set_message(1, 1, b"NO_SUCH", 1.0, 9)) is None
    assert service.handle_set(mavlink2.MAVLink_param_set_message(1, 1, b"FS_GCS_TIMEOUT", math.nan, 9)) is None
    assert service.store.get("FS_GCS_TIMEOUT") == 5.0


def test_decode_param_id_handles_padding_and_bytes() -> None:
    assert decode_param_id(b"SR0_EXTRA1\x00\x00junk") == "SR0_EXTRA1"
    assert decode_param_id("A" * 16) == "A" * 16
