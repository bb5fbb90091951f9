"""Option values that several commands share, parsed once: ``--current`` (``sitl``, ``demo``)
and ``--current-variation`` (``sitl``, ``demo``, ``evaluate --fly``).

Each returns None when the option was not given and raises ``ValueError`` naming the option
and the fix otherwise. Pure: no imports beyond the standard library, so that building the
command line stays light.
"""

from __future__ import annotations

MAX_CURRENT_M_S = 5.0  # per axis: beyond any site the vehicles can work
MAX_VARIATION_STD_M_S = 2.0


def parse_current(text: str | None) -> tuple[float, float, float] | None:
    """"N,E,D" in m/s (NED) -> a tuple; ValueError naming the option and the fix otherwise."""
    if text is None:
        return None
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise ValueError(f"--current {text!r}: expected three numbers N,E,D in m/s, e.g. 0.2,0,0") from None
    if len(values) != 3:
        raise ValueError(f"--current {text!r}: expected three numbers N,E,D in m/s, got {len(values)}")
    if any(abs(v) > MAX_CURRENT_M_S for v in values):
        raise ValueError(f"--current {text!r}: more than 5 m/s is beyond any site the vehicles can work")
    return values  # type: ignore[return-value]


def parse_variation(text: str | None) -> tuple[float, float] | None:
    """"STD,TIME" (m/s, s) -> how the current wanders (its standard deviation and correlation
    time); None for a steady current; ValueError naming the option otherwise."""
    if text is None:
        return None
    try:
        std, tau = (float(p) for p in text.split(","))
    except ValueError:
        raise ValueError(f"--current-variation {text!r}: expected STD,TIME, e.g. 0.05,60 (m/s, seconds)") from None
    if not (0.0 <= std <= MAX_VARIATION_STD_M_S and tau > 0.0):
        raise ValueError(f"--current-variation {text!r}: STD must be 0-2 m/s and TIME positive")
    return std, tau
