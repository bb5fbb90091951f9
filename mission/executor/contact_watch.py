"""Contacts the vehicles report once the mission has begun: the outcome must say so.

The vehicles report a contact as a STATUSTEXT (``logs.contacts.is_contact_report``: an
obstacle hit, the seabed touched, a tether snag). From the first arming on, each is the
mission's own: an ``contact`` event (level error) as it comes, and the mission's outcome a
failure however the plan itself ended. The tether's reports come over both vehicles' links
(the cable is both's): the same text heard again within ``same_s`` counts once, as the run
log's analysis counts it.
"""

from __future__ import annotations

from dataclasses import dataclass

from logs.contacts import is_contact_report


@dataclass(frozen=True)
class Contact:
    vehicle: str
    text: str
    wall_s: float


class ContactWatch:
    """Counts contact reports from ``start()`` (arming) on."""

    def __init__(self, *, same_s: float = 2.0) -> None:
        self.same_s = same_s
        self.contacts: list[Contact] = []
        self._started = False
        self._last_seen: dict[str, float] = {}

    def start(self) -> None:
        """The mission has begun (arming): from now on a contact is the mission's."""
        self._started = True

    def note(self, vehicle: str, text: str, wall_s: float) -> Contact | None:
        """The contact this text reports, if it is a new one of the mission's; else None."""
        if not self._started or not is_contact_report(text):
            return None
        last = self._last_seen.get(text)
        self._last_seen[text] = wall_s
        if text.startswith("Tether") and last is not None and wall_s - last <= self.same_s:
            return None  # the same report over the other vehicle's link
        contact = Contact(vehicle, text, wall_s)
        self.contacts.append(contact)
        return contact

    def failure_reason(self, what: str) -> str | None:
        """``what`` (how the plan ended) with the contacts, or None when there were none."""
        if not self.contacts:
            return None
        listed = "; ".join(f"{c.vehicle}: {c.text}" for c in self.contacts[:4]) + ("; ..." if len(self.contacts) > 4 else "")
        n = len(self.contacts)
        return f"{what}, but {n} contact{'s' if n != 1 else ''} after arming: {listed}"
