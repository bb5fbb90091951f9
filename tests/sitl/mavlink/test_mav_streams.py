"""Stream groups and per-channel message scheduling on simulated time."""

from __future__ import annotations

from sitl.mavlink.streams import MessageScheduler, StreamGroup, stream_param_name

ATTITUDE, GLOBAL_POSITION_INT, HEARTBEAT, POSITION_TARGET_LOCAL_NED = 30, 33, 0, 85


def _scheduler(rates: dict[StreamGroup, float]) -> MessageScheduler:
    return MessageScheduler(lambda g: rates.get(g, 0.0), {HEARTBEAT: 1.0, POSITION_TARGET_LOCAL_NED: 0.0})


def _count(s: MessageScheduler, msg_id: int, duration_s: float, dt_s: float = 0.01) -> int:
    n, t = 0, 0.0
    while t < duration_s - 1e-9:
        n += len(s.due(t, [msg_id]))
        t += dt_s
    return n


def test_stream_rate_comes_from_the_group_rate_live() -> None:
    rates = {StreamGroup.EXTRA1: 10.0}
    s = _scheduler(rates)
    assert _count(s, ATTITUDE, 2.0) == 20
    rates[StreamGroup.EXTRA1] = 0.0
    assert _count(s, ATTITUDE, 2.0) == 0
    assert s.interval_s(GLOBAL_POSITION_INT) is None


def test_message_interval_override_stop_and_default() -> None:
    s = _scheduler({StreamGroup.EXTRA1: 10.0})
    s.set_interval(ATTITUDE, 250_000)
    assert s.interval_s(ATTITUDE) == 0.25
    assert _count(s, ATTITUDE, 2.0) == 8
    s.set_interval(ATTITUDE, -1)
    assert s.interval_s(ATTITUDE) is None and _count(s, ATTITUDE, 1.0) == 0
    s.set_interval(ATTITUDE, 0)
    assert s.interval_s(ATTITUDE) == 0.1


def test_intervals_are_clamped_and_request_only_messages_wait_for_a_request() -> None:
    s = _scheduler({})
    s.set_interval(ATTITUDE, 10)
    assert s.interval_s(ATTITUDE) == 0.001
    s.set_interval(ATTITUDE, 3e8)
    assert s.interval_s(ATTITUDE) == 60.0
    assert s.interval_s(POSITION_TARGET_LOCAL_NED) is None
    assert s.known(POSITION_TARGET_LOCAL_NED) and not s.known(9999)
    assert _count(s, HEARTBEAT, 3.0) == 3


def test_a_late_step_does_not_burst() -> None:
    s = _scheduler({StreamGroup.EXTRA1: 10.0})
    assert s.due(0.0, [ATTITUDE]) == [ATTITUDE]
    assert s.due(5.0, [ATTITUDE]) == [ATTITUDE]  # one message, not fifty
    assert s.due(5.05, [ATTITUDE]) == []
    assert s.due(5.1, [ATTITUDE]) == [ATTITUDE]


def test_stream_parameter_names() -> None:
    assert stream_param_name(0, StreamGroup.EXT_STAT) == "SR0_EXT_STAT"
    assert stream_param_name(2, StreamGroup.EXTRA3) == "SR2_EXTRA3"
