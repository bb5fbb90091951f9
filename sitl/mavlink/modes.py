"""Flight-mode tables of ArduSub and ArduRover: numbers, names and what each mode needs.

Numbers and names come from pymavlink's own tables (``mavutil.mode_mapping_sub`` /
``mode_mapping_rover``) so that a client's ``mavutil`` prints the same names. What a
mode needs and how it shows in HEARTBEAT.base_mode follows ``ArduSub/mode.h`` and
``Rover/mode.h``. Modes the firmware has but this simulator does not fly are listed
with ``simulated=False``: the firmware accepts them, the simulator refuses them the
way the firmware refuses a mode whose init fails.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink import mavutil

from sitl.interface import ControlKind


@dataclass(frozen=True)
class ModeSpec:
    """One flight mode.

    ``requires_position``: refused without a position estimate (Sub ``requires_GPS``,
    Rover ``requires_position``). ``autopilot``: HEARTBEAT sets GUIDED_ENABLED.
    ``manual_input``: Rover's HEARTBEAT sets MANUAL_INPUT_ENABLED. ``kind``: what the
    controller does on entry (GUIDED replaces it once a target arrives).
    """

    number: int
    name: str
    kind: ControlKind
    requires_position: bool = False
    autopilot: bool = False
    manual_input: bool = False
    simulated: bool = True


def _sub(number: int, kind: ControlKind, **flags: bool) -> ModeSpec:
    return ModeSpec(number, mavutil.mode_mapping_sub[number], kind, **flags)


def _rover(number: int, kind: ControlKind, **flags: bool) -> ModeSpec:
    return ModeSpec(number, mavutil.mode_mapping_rover[number], kind, **flags)


K = ControlKind

SUB_MODES: dict[int, ModeSpec] = {
    m.number: m
    for m in (
        _sub(19, K.MANUAL),
        _sub(0, K.STABILIZE),
        _sub(1, K.STABILIZE),  # ACRO: body-rate sticks; the controller levels like STABILIZE
        _sub(2, K.DEPTH_HOLD),
        _sub(16, K.HOLD_POSITION, requires_position=True, autopilot=True),
        _sub(4, K.HOLD_POSITION, requires_position=True, autopilot=True),
        _sub(3, K.POSITION, requires_position=True, autopilot=True),
        _sub(9, K.SURFACE),
        _sub(7, K.HOLD_POSITION, requires_position=True, autopilot=True, simulated=False),  # CIRCLE
    )
}
# Modes the firmware knows but pymavlink's table lacks: MOTOR_DETECT 20, SURFTRAK 21.
SUB_MODES[20] = ModeSpec(20, "MOTORDETECT", K.IDLE, simulated=False)
SUB_MODES[21] = ModeSpec(21, "SURFTRAK", K.DEPTH_HOLD, simulated=False)

SUB_MANUAL, SUB_STABILIZE, SUB_ACRO, SUB_ALT_HOLD = 19, 0, 1, 2
SUB_POSHOLD, SUB_GUIDED, SUB_AUTO, SUB_SURFACE = 16, 4, 3, 9

ROVER_MODES: dict[int, ModeSpec] = {
    m.number: m
    for m in (
        _rover(0, K.MANUAL, manual_input=True),
        _rover(4, K.STOP),
        _rover(5, K.HOLD_POSITION, requires_position=True, autopilot=True),
        _rover(15, K.HOLD_POSITION, requires_position=True, autopilot=True),
        _rover(10, K.HOLD_POSITION, requires_position=True, autopilot=True),
        _rover(11, K.POSITION, requires_position=True, autopilot=True),
        _rover(16, K.IDLE),  # INITIALISING: only at boot
        _rover(1, K.MANUAL, manual_input=True, simulated=False),  # ACRO
        _rover(3, K.MANUAL, manual_input=True, simulated=False),  # STEERING
        _rover(6, K.HOLD_POSITION, requires_position=True, autopilot=True, simulated=False),  # FOLLOW
        _rover(7, K.MANUAL, manual_input=True, simulated=False),  # SIMPLE
        _rover(8, K.HOLD_POSITION, requires_position=True, autopilot=True, simulated=False),  # DOCK
        _rover(9, K.HOLD_POSITION, requires_position=True, autopilot=True, simulated=False),  # CIRCLE
        _rover(12, K.POSITION, requires_position=True, autopilot=True, simulated=False),  # SMART_RTL
    )
}

ROVER_MANUAL, ROVER_HOLD, ROVER_LOITER, ROVER_GUIDED = 0, 4, 5, 15
ROVER_AUTO, ROVER_RTL, ROVER_INITIALISING = 10, 11, 16

# HEARTBEAT.base_mode flags (MAV_MODE_FLAG)
CUSTOM_MODE_ENABLED = 1
GUIDED_ENABLED = 8
STABILIZE_ENABLED = 16
MANUAL_INPUT_ENABLED = 64
SAFETY_ARMED = 128
