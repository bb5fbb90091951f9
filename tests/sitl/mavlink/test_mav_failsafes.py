"""Failsafe state machines (ArduSub GCS and pilot input, ArduRover GCS) on simulated time."""

from __future__ import annotations

from sitl.mavlink.failsafes import PilotInputFailsafe, RoverGcsFailsafe, SubGcsFailsafe

HOLD, RTL, AUTO, MANUAL = 4, 11, 10, 0


def test_sub_gcs_failsafe_needs_a_seen_gcs_and_acts_once_while_armed() -> None:
    fs = SubGcsFailsafe(boot_time_s=0.0)
    kw = dict(action=2, timeout_s=5.0, gcs_sysid=255)
    assert not fs.update(100.0, None, armed=True, **kw).disarm  # never saw a GCS
    assert not fs.update(104.0, 100.0, armed=True, **kw).disarm
    out = fs.update(105.5, 100.0, armed=True, **kw)
    assert out.disarm and fs.active and any("MYGCS: 255, heartbeat lost" in t for _, t in out.texts)
    assert not fs.update(106.0, 100.0, armed=True, **kw).disarm  # only once
    cleared = fs.update(107.0, 106.9, armed=False, **kw)
    assert not fs.active and ("GCS Failsafe Cleared" in [t for _, t in cleared.texts])


def test_sub_gcs_failsafe_actions_and_disarmed_vehicle() -> None:
    fs = SubGcsFailsafe(0.0)
    assert not fs.update(50.0, 0.0, action=2, timeout_s=5.0, armed=False, gcs_sysid=255).disarm
    for action, mode in ((3, 2), (4, 9)):
        fs = SubGcsFailsafe(0.0)
        out = fs.update(50.0, 0.0, action=action, timeout_s=5.0, armed=True, gcs_sysid=255)
        assert out.modes == (mode,) and out.disarm_if_modes_fail and not out.disarm
    fs = SubGcsFailsafe(0.0)
    assert fs.update(50.0, 0.0, action=1, timeout_s=5.0, armed=True, gcs_sysid=255).disarm is False


def test_pilot_input_failsafe() -> None:
    fs = PilotInputFailsafe()
    assert not fs.update(2.9, 0.0, action=2, timeout_s=3.0).disarm
    out = fs.update(3.0, 0.0, action=2, timeout_s=3.0)
    assert out.disarm and out.neutral_controls and (2, "Lost manual control") in out.texts
    assert not fs.update(4.0, 0.0, action=2, timeout_s=3.0).texts  # once per loss
    assert not fs.update(4.5, 4.4, action=2, timeout_s=3.0).texts and not fs.active
    warn = fs.update(9.0, 4.4, action=1, timeout_s=3.0)
    assert warn.texts and not warn.disarm
    assert not PilotInputFailsafe().update(100.0, 0.0, action=0, timeout_s=3.0).texts


def test_rover_gcs_failsafe_waits_fs_timeout_then_holds() -> None:
    fs = RoverGcsFailsafe()
    kw = dict(enable=1, gcs_timeout_s=5.0, fs_timeout_s=1.5, fs_action=2, fs_options=0)
    assert fs.update(10.0, 0.0, mode=MANUAL, **kw).modes == ()  # lost, FS_TIMEOUT running
    assert fs.update(11.0, 0.0, mode=MANUAL, **kw).modes == ()
    out = fs.update(11.6, 0.0, mode=MANUAL, **kw)
    assert out.modes == (HOLD,) and (4, "GCS Failsafe") in out.texts
    cleared = fs.update(12.0, 11.9, mode=HOLD, **kw)
    assert (6, "GCS Failsafe Cleared") in cleared.texts


def test_rover_gcs_loss_is_announced_by_the_radio_check_when_it_is_enabled() -> None:
    """boat.fs.gcs_lost_hold: real ArduRover 4.7 says "Radio Failsafe" for a GCS loss while
    FS_THR_ENABLE is on (one failsafe_trigger, the radio check runs first); cleared as GCS."""
    kw = dict(enable=1, gcs_timeout_s=5.0, fs_timeout_s=1.5, fs_action=2, fs_options=0)
    for radio_check, name in ((True, "Radio Failsafe"), (False, "GCS Failsafe")):
        fs = RoverGcsFailsafe()
        fs.update(10.0, 0.0, mode=MANUAL, radio_check=radio_check, **kw)
        out = fs.update(11.6, 0.0, mode=MANUAL, radio_check=radio_check, **kw)
        assert out.modes == (HOLD,) and [t for _, t in out.texts] == [name]
        cleared = fs.update(12.0, 11.9, mode=HOLD, radio_check=radio_check, **kw)
        assert [t for _, t in cleared.texts] == ["GCS Failsafe Cleared"]


def test_rover_gcs_failsafe_variants() -> None:
    rtl = RoverGcsFailsafe()
    rtl.update(10.0, 0.0, enable=1, gcs_timeout_s=5.0, fs_timeout_s=1.0, fs_action=1, fs_options=0, mode=MANUAL)
    out = rtl.update(11.5, 0.0, enable=1, gcs_timeout_s=5.0, fs_timeout_s=1.0, fs_action=1, fs_options=0, mode=MANUAL)
    assert out.modes == (RTL, HOLD)
    auto = RoverGcsFailsafe()
    auto.update(10.0, 0.0, enable=2, gcs_timeout_s=5.0, fs_timeout_s=1.0, fs_action=2, fs_options=0, mode=AUTO)
    out = auto.update(11.5, 0.0, enable=2, gcs_timeout_s=5.0, fs_timeout_s=1.0, fs_action=2, fs_options=0, mode=AUTO)
    assert out.modes == () and any("Continuing Auto" in t for _, t in out.texts)
    off = RoverGcsFailsafe()
    assert not off.update(100.0, 0.0, enable=0, gcs_timeout_s=5.0, fs_timeout_s=1.0, fs_action=2, fs_options=0, mode=MANUAL).texts
    in_hold = RoverGcsFailsafe()
    in_hold.update(10.0, 0.0, enable=1, gcs_timeout_s=5.0, fs_timeout_s=1.0, fs_action=2, fs_options=0, mode=HOLD)
    assert not in_hold.update(12.0, 0.0, enable=1, gcs_timeout_s=5.0, fs_timeout_s=1.0, fs_action=2, fs_options=0, mode=HOLD).texts
