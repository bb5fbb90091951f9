"""Options that several commands share, defined and parsed once: ``--current`` (``sitl``, ``demo``)
and ``--current-variation`` (``sitl``, ``demo``, ``evaluate --fly``), ``--uncertainty``
(``plan``), and ``--asv-vehicle`` (``add_asv_vehicle_option``: every command that takes it).

Each returns None when the option was not given and raises ``ValueError`` naming the option
and the fix otherwise. Pure: no imports beyond the standard library, so that building the
command line stays light.
"""

from __future__ import annotations

import argparse

from coralguide.platforms import ASV_PLATFORMS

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


_UNCERTAINTY_KEYS = {"asv": "asv_sigma_m", "auv": "auv_sigma_m", "auv_down": "auv_sigma_down_m", "k": "k"}
_UNCERTAINTY_HELP = "e.g. asv=0.7,auv=0.3 or asv=0.7,auv=0.3,auv_down=0.1,k=2 or realistic or rtk,k=1.5 (metres, 1-sigma per axis)"


def parse_uncertainty(text: str | None) -> dict[str, float | str] | None:
    """``--uncertainty`` -> the fields of a scenario's ``[uncertainty]`` table (docs/formats.md):
    ``asv=S``, ``auv=S`` (horizontal 1-sigma per axis, m), ``auv_down=S`` (the ROV's depth, m),
    ``k=K`` and/or an estimation preset name first (off, realistic, poor, rtk); None when the
    option was not given; ValueError naming the option and the fix otherwise."""
    if text is None:
        return None
    out: dict[str, float | str] = {}
    for i, part in enumerate(p.strip() for p in text.split(",")):
        if "=" not in part:
            if i == 0 and part.isidentifier():
                out["preset"] = part
                continue
            raise ValueError(f"--uncertainty {text!r}: {part!r} is not KEY=VALUE; {_UNCERTAINTY_HELP}")
        key, _, value = part.partition("=")
        key = key.strip().lower()
        if key not in _UNCERTAINTY_KEYS:
            raise ValueError(f"--uncertainty {text!r}: unknown key {key!r}; keys: {', '.join(_UNCERTAINTY_KEYS)}")
        try:
            number = float(value)
        except ValueError:
            raise ValueError(f"--uncertainty {text!r}: {key}={value!r} is not a number; {_UNCERTAINTY_HELP}") from None
        top = 10.0 if key == "k" else 50.0
        if not 0.0 <= number <= top:
            what = "k must be 0-10 (2: 97.7 % one-sided per axis)" if key == "k" else f"{key} must be 0-50 m (a 1-sigma per axis)"
            raise ValueError(f"--uncertainty {text!r}: {what}")
        out[_UNCERTAINTY_KEYS[key]] = number
    return out


def add_asv_vehicle_option(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--asv-vehicle``: the surface role's platform (one definition for every command that takes it)."""
    p.add_argument("--asv-vehicle", choices=ASV_PLATFORMS, default=None,
                   help="the surface vehicle: blueboat (ArduRover, GPS) or bluerov2 (ArduSub held at the surface, as in the paper's "
                        "tank trials); default: the scenario's (plan, demo) or the plan file's (run, tui)")
