"""The simulator's contact reports in a run log, split where the executor began arming.

The built-in simulator reports each contact once, as a STATUSTEXT from the vehicle
(``CONTACT_TEXTS``: an obstacle hit, the seabed touched, a tether snag, the tether on the
seabed). The tether's reports come from both vehicles (the cable is both's): one heard from
each within ``_SAME_S`` is one contact. A disarmed vehicle drifts in a current while it boots
and the preflight runs, and may touch something before the mission has moved anything: those
reports come before the executor's ``arming`` state event and are kept apart from the
mission's own.
"""

from __future__ import annotations

from typing import Any

from logs.rundata import RunData

# What sitl.physics (contact.py, tether.py) says; a test holds the two to each other.
CONTACT_TEXTS = ("hit obstacle", "touched seabed", "Tether snag", "Tether touching seabed")
_SAME_S = 2.0


def is_contact_report(text: str) -> bool:
    return any(word in text for word in CONTACT_TEXTS)


def contact_reports(run: RunData) -> dict[str, list[dict[str, Any]]]:
    """``before_arming`` and ``in_flight`` (from the first ``arming`` state event on, or all of
    them when the log has no state stream): each report's log time, vehicle and text."""
    arming_ns = next((e["_log_ns"] for e in run.events if e.get("kind") == "state" and str(e.get("text", "")).startswith("arming")), None)
    if arming_ns is None and not any(e.get("kind") == "state" for e in run.events):
        arming_ns = -1  # no executor states in the log: nothing is known to precede the mission
    out: dict[str, list[dict[str, Any]]] = {"before_arming": [], "in_flight": []}
    tether_seen: dict[str, int] = {}  # text -> log ns it was last kept at
    for e in run.events:
        text = str(e.get("text", ""))
        if e.get("kind") != "statustext" or not is_contact_report(text):
            continue
        if text.startswith("Tether"):
            last = tether_seen.get(text)
            if last is not None and e["_log_ns"] - last <= _SAME_S * 1e9:
                continue  # the same report over the other vehicle's link
            tether_seen[text] = e["_log_ns"]
        phase = "before_arming" if arming_ns is None or e["_log_ns"] < arming_ns else "in_flight"
        out[phase].append({"log_time_s": round(e["_log_ns"] / 1e9, 3), "vehicle": e.get("vehicle"), "text": text})
    return out
