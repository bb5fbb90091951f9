"""Arming and disarming as ``AP_Arming`` does it, plus the periodic pre-arm report.

``ArmingMixin`` answers MAV_CMD_COMPONENT_ARM_DISARM (idempotent ACCEPTED, the 2989 /
21196 force values, UNSUPPORTED for other actions), runs the firmware's pre-arm checks
(``_prearm_failures``: (ARMING_CHECK bit, reason), bit 0 = always checked) with their
"Arm:" / "PreArm:" texts cut to 50 characters, and shows failing checks every 30 s
while disarmed (AP_Arming::update).
"""

from __future__ import annotations

from sitl.mavlink.commands import ACCEPTED, FAILED, UNSUPPORTED
from sitl.mavlink.failsafes import SEVERITY_CRITICAL, SEVERITY_INFO, SEVERITY_WARNING

FORCE_ARM_MAGIC = 2989
FORCE_DISARM_MAGIC = 21196

# AP_Arming ARMING_CHECK bits (<= 4.6)
CHECK_ALL = 1 << 0
CHECK_BARO = 1 << 1
CHECK_GPS = 1 << 3
CHECK_INS = 1 << 4
CHECK_PARAMETERS = 1 << 5
CHECK_BATTERY = 1 << 8

PREARM_DISPLAY_PERIOD_S = 30.0
STATUSTEXT_CHUNK = 50


class ArmingMixin:
    """Arming state changes of ``SimAutopilot`` (see the module docstring)."""

    def _arm_disarm(self, action: float, magic: float) -> int:
        """GCS_MAVLINK::handle_command_component_arm_disarm."""
        if action == 1.0:
            if self._armed:
                return ACCEPTED
            return ACCEPTED if self._arm(force=magic == FORCE_ARM_MAGIC) else FAILED
        if action == 0.0:
            if not self._armed:
                return ACCEPTED
            self._disarm()
            return ACCEPTED
        return UNSUPPORTED

    def _check_enabled(self, bit: int) -> bool:
        checks = self.params.get_int("ARMING_CHECK")
        return bool(checks & CHECK_ALL) or bool(checks & bit)

    def _report_check(self, bit: int, text: str, *, prefix: str) -> None:
        severity = SEVERITY_CRITICAL if (bit == 0 or self._check_enabled(bit)) else 7  # DEBUG when disabled
        # AP_Arming::check_failed formats into a 50-character buffer: long reasons are cut, not chunked
        self.send_text(severity, f"{prefix}: {text}"[:STATUSTEXT_CHUNK])

    def _arm(self, *, force: bool) -> bool:
        """AP_Arming::arm plus the firmware's own steps."""
        if not force:
            failures = [(bit, text) for bit, text in self._prearm_failures() if bit == 0 or self._check_enabled(bit)]
            if failures:
                for bit, text in failures:
                    self._report_check(bit, text, prefix="Arm")
                return False
        self._armed = True
        self.send_text(SEVERITY_INFO, self._arm_text())
        if not force and self.params.get_int("ARMING_CHECK") == 0:
            self.send_text(SEVERITY_WARNING, "Warning: Arming Checks Disabled")
        where = self.nav.location(self._state.position_ned) if self.nav.position_ok() else None
        if self.nav.home is not None and where is not None:
            self._set_home(where)  # home is re-taken at arming (it is not locked)
        self._on_armed()
        return self._after_arm()

    def _disarm(self) -> None:
        if not self._armed:
            return
        self._armed = False
        self.send_text(SEVERITY_INFO, self._disarm_text())
        self._guided = None
        self._on_disarmed()

    def _prearm_display(self) -> None:
        """AP_Arming::update: show failing pre-arm checks every 30 s while disarmed."""
        now = self._now or 0.0
        if self._armed or now - self._last_prearm_display_s < PREARM_DISPLAY_PERIOD_S:
            return
        self._last_prearm_display_s = now
        for bit, text in self._prearm_failures():
            if bit == 0 or self._check_enabled(bit):
                self._report_check(bit, text, prefix="PreArm")

