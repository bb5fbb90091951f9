"""Carrying out what the failsafes decide, and the battery monitor both firmwares share.

``FailsafeMixin`` applies a ``FailsafeOutcome`` (texts, neutral sticks, disarm, the first
mode that can be entered, disarm if none can) and runs AP_BattMonitor's failsafes from
the BATT_* parameters; each firmware says what its BATT_FS_*_ACT values do
(``_battery_action``) and how urgent they are (``BATTERY_FS_PRIORITIES``).
"""

from __future__ import annotations

from sitl.mavlink.failsafes import BatteryThresholds, FailsafeOutcome

# The pack's internal resistance the sag-compensated voltage (BATT_FS_VOLTSRC 1) assumes.
RESTING_RESISTANCE_OHM = 0.02


# The EKF, leak and battery checks run at this rate, as the firmwares schedule them.
SLOW_CHECK_RATE_HZ = 10.0


class FailsafeMixin:
    """Failsafe actions of ``SimAutopilot`` (see the module docstring)."""

    _next_slow_check_s = -1.0

    def _slow_checks_due(self) -> bool:
        """True once every 1 / SLOW_CHECK_RATE_HZ of simulated time (the EKF, leak, battery checks)."""
        now = self._now or 0.0
        if now + 1e-9 < self._next_slow_check_s:
            return False
        self._next_slow_check_s = now + 1.0 / SLOW_CHECK_RATE_HZ
        return True

    def _apply(self, out: FailsafeOutcome) -> None:
        """Carry out a failsafe's outcome: texts, neutral sticks, disarm, the first mode that takes."""
        self._send_texts(out.texts)
        if out.neutral_controls:
            self._manual = (0.0, 0.0, 0.0, 0.0)
        if out.disarm:
            self._disarm()
        if out.modes and self._armed:
            if not any(self._set_mode(m) for m in out.modes) and out.disarm_if_modes_fail:
                self._disarm()

    def _check_battery(self) -> None:
        """AP_BattMonitor's failsafes (BATT_*), while armed; the firmware acts (``_battery_action``)."""
        p = self.params
        voltage = float(self._sensors.battery_voltage_v)
        if p.get_int("BATT_FS_VOLTSRC") == 1:  # sag-compensated: the resting voltage estimate
            voltage += RESTING_RESISTANCE_OHM * max(0.0, float(self._sensors.battery_current_a))
        thresholds = BatteryThresholds(
            low_volt=p.get("BATT_LOW_VOLT"), low_mah=p.get("BATT_LOW_MAH"), crit_volt=p.get("BATT_CRT_VOLT"),
            crit_mah=p.get("BATT_CRT_MAH"), low_timer_s=p.get("BATT_LOW_TIMER"), low_action=p.get_int("BATT_FS_LOW_ACT"),
            crit_action=p.get_int("BATT_FS_CRT_ACT"), capacity_mah=p.get("BATT_CAPACITY"),
        )  # fmt: skip
        texts, action = self._battery_fs.update(self._now or 0.0, armed=self._armed, voltage_v=voltage,
                                                consumed_mah=self._consumed_mah, t=thresholds)  # fmt: skip
        self._send_texts(texts)
        if action is not None:
            self._battery_action(action)

    def _battery_action(self, action: int) -> None:
        """The firmware's handle_battery_failsafe for BATT_FS_*_ACT ``action``."""
