"""The uncertainty budget: how far each vehicle may really be from where it believes it is.

At sea a vehicle flies its plan in its own belief: the boat where its GPS-aided EKF says it
is, the ROV where its DVL dead reckoning says. The truth differs by an error the vehicle
cannot see. A plan is safe in the truth when its margins cover that error: an
``UncertaintyBudget`` states it per vehicle as a 1-sigma per axis (metres; horizontal for north
and east alike, vertical for down) and a multiple ``k`` of it that the margins keep.

Why ``k = 2`` by default: the margin toward an obstacle is one-sided along one axis (the
direction to the obstacle), where a Gaussian error stays within 2 sigma with probability
Phi(2) = 97.7 % (95.4 % two-sided per axis); the tether's chord is covered in at least about
95 % of draws (``budgeted_chord_m``). ``k = 3`` is 99.87 % one-sided.

What the planner does with it (``coralguide.planner``; geometry in the functions below):

- each vehicle's clearance is widened by ``clearance_margin_m`` = k * its largest sigma (the
  direction to the nearest obstacle or the seabed is any, so the largest axis bounds the
  error along it); the boat's is its horizontal sigma (it rides the surface);
- the tether's attachment points are kept ``budgeted_chord_m`` apart at most, within the
  planner's usual share of its length (see that function);
- each lumped point of the cable keeps ``tether_point_margins_m`` more clearance: a point at
  fraction f of the cable from the boat moves with (1 - f) of the boat's error and f of the
  ROV's.

A zero budget (no sigma, or ``k = 0``) changes nothing: plans are byte-identical to the plans
made without one. The plan file records the budget (``to_dict``; docs/formats.md) and
``coralguide check`` verifies the plan against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from coralguide.errors import SourcedError
from coralguide.vehicles import VEHICLES

DEFAULT_K = 2.0
MAX_SIGMA_M = 50.0  # beyond any estimate worth planning with
BUDGET_VERSION = 1

# Reference ROV mission of the presets: dead-reckoning error grows with travel and time, so the
# preset's ROV sigma is the error at the end of a mission this long (the paper scenarios' plans
# take the ROV 6.5-10.3 m in 20-32 s; pass the mission's own figures to budget_for_preset for
# longer ones).
PRESET_ROV_TRAVEL_M = 12.0
PRESET_ROV_DURATION_S = 40.0


class UncertaintyError(SourcedError, ValueError):
    """An uncertainty budget that cannot be used, with where and why."""


@dataclass(frozen=True)
class UncertaintyBudget:
    """Each vehicle's expected position error (1-sigma per axis, metres) and the multiple
    ``k`` of it that a plan's margins keep.

    ``*_sigma_h_m``: north and east each; ``*_sigma_v_m``: down. The boat's vertical sigma
    plays no part (it sails on the surface). ``source`` says where the figures came from
    (a scenario file, ``--uncertainty``, an estimation preset), for reports only.
    """

    asv_sigma_h_m: float = 0.0
    auv_sigma_h_m: float = 0.0
    asv_sigma_v_m: float = 0.0
    auv_sigma_v_m: float = 0.0
    k: float = DEFAULT_K
    source: str = ""

    def sigma_h_m(self, vehicle: str) -> float:
        return self.asv_sigma_h_m if vehicle == "asv" else self.auv_sigma_h_m

    def sigma_v_m(self, vehicle: str) -> float:
        return self.asv_sigma_v_m if vehicle == "asv" else self.auv_sigma_v_m

    @property
    def is_zero(self) -> bool:
        """True when the budget widens nothing (plans are then as without a budget)."""
        return self.k == 0.0 or not any((self.asv_sigma_h_m, self.auv_sigma_h_m, self.auv_sigma_v_m))

    def with_k(self, k: float) -> UncertaintyBudget:
        return replace(self, k=float(k))

    def clearance_margin_m(self, vehicle: str) -> float:
        """Extra clearance [m] of ``vehicle``'s body: k times its largest sigma per axis (the
        boat: horizontal only)."""
        if vehicle == "asv":
            return self.k * self.asv_sigma_h_m
        return self.k * max(self.auv_sigma_h_m, self.auv_sigma_v_m)

    def relative_sigmas_m(self) -> tuple[float, float]:
        """1-sigma per axis of the ROV's error relative to the boat's (independent errors):
        (horizontal, vertical) = sqrt(sigma_asv^2 + sigma_auv^2) per axis."""
        return math.hypot(self.asv_sigma_h_m, self.auv_sigma_h_m), math.hypot(self.asv_sigma_v_m, self.auv_sigma_v_m)

    def budgeted_chord_m(self, chord_ned: np.ndarray, reserve_m: float = 0.0) -> np.ndarray:
        """(M,) the attachment points' distance in the truth that the budget covers, for (M, 3)
        planned chords (ROV attachment minus boat attachment, NED metres).

        With r the ROV's error relative to the boat's (per axis sigma_rel_h = sqrt(sigma_asv_h^2
        + sigma_auv_h^2) north and east, sigma_rel_v down), the true chord is, to second order
        in |r| / c (c = |d|, u = d / c the chord's direction),

            |d + r| = c + u.r + |r_perp|^2 / (2 c),

        where u.r has the sigma ``s_along`` = sqrt(sigma_rel_h^2 h^2 + sigma_rel_v^2 v^2)
        (h, v: the horizontal and vertical shares of u) and ``r_perp`` (the two axes across the
        chord) has the mean square ``s_across^2`` = sigma_rel_h^2 (1 + v^2) + sigma_rel_v^2 h^2.
        The budget covers both at k sigma:

            c + k s_along + (k s_across)^2 / (2 c).

        Sampled (tests/coralguide/test_uncertainty.py), k = 2 leaves the true chord beyond this
        in at most about 5 % of draws (2.3 % where the along term dominates, 4.6 % for a
        horizontal chord with only a vertical error, whose across term is one-dimensional).

        This is the "slack covers k sqrt(sigma_asv^2 + sigma_auv^2)" of the chord's own
        direction: a nearly vertical cable (the ROV under the boat) spends little of its slack
        on horizontal errors, a nearly horizontal one all of k sigma_rel_h.

        ``reserve_m``: the planner's own slack in reserve for the vehicles' tracking errors
        (``(1 - max_chord_ratio) * length``); tracking and estimation errors are independent,
        so the reserve and the along term add in quadrature: c + sqrt((k s_along)^2 +
        reserve^2) + (k s_across)^2 / (2 c). The planner keeps this within the tether's length;
        ``coralguide check`` the chord without reserve.
        """
        bare, margin = self.chord_terms_m(chord_ned)
        return bare + np.hypot(margin, reserve_m)

    def chord_terms_m(self, chord_ned: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(bare, margin), each (M,): ``budgeted_chord_m`` = bare + sqrt(margin^2 + reserve^2),
        bare = c + (k s_across)^2 / (2 c), margin = k s_along."""
        d = np.atleast_2d(np.asarray(chord_ned, float))
        c = np.linalg.norm(d, axis=-1)
        sh, sv = self.relative_sigmas_m()
        safe = np.maximum(c, 1e-9)
        h2 = (d[..., 0] ** 2 + d[..., 1] ** 2) / safe**2
        v2 = d[..., 2] ** 2 / safe**2
        along = np.sqrt(sh**2 * h2 + sv**2 * v2)
        across2 = sh**2 * (1.0 + v2) + sv**2 * h2
        # (Below half a metre the expansion no longer holds; such chords are far from taut.)
        return c + self.k**2 * across2 / (2.0 * np.maximum(c, 0.5)), self.k * along

    def tether_point_margins_m(self, n_points: int) -> np.ndarray:
        """(n_points,) extra clearance [m] of each lumped point of the cable, the boat's end
        first: a point at fraction f of the cable from the boat moves with (1 - f) of the boat's
        error and f of the ROV's (the cable hangs between its ends), so by k sqrt(((1 - f)
        s_asv)^2 + (f s_auv)^2), s each vehicle's largest sigma (the boat's horizontal)."""
        f = np.linspace(0.0, 1.0, n_points)
        s_asv = self.asv_sigma_h_m
        s_auv = max(self.auv_sigma_h_m, self.auv_sigma_v_m)
        return self.k * np.sqrt(((1.0 - f) * s_asv) ** 2 + (f * s_auv) ** 2)

    def describe(self) -> str:
        """One line for messages: ``asv 0.70 m, auv 0.30 m (horizontal 1-sigma), k=2``."""
        parts = []
        for v in VEHICLES:
            text = f"{v} {self.sigma_h_m(v):.2f} m"
            if v == "auv" and self.auv_sigma_v_m:
                text += f" / {self.auv_sigma_v_m:.2f} m down"
            parts.append(text)
        return f"{', '.join(parts)} (1-sigma), k={self.k:g}"

    def to_dict(self) -> dict[str, Any]:
        """The plan file's ``uncertainty`` field (docs/formats.md)."""
        return {
            "version": BUDGET_VERSION,
            "k": self.k,
            "asv": {"sigma_h_m": self.asv_sigma_h_m, "sigma_v_m": self.asv_sigma_v_m},
            "auv": {"sigma_h_m": self.auv_sigma_h_m, "sigma_v_m": self.auv_sigma_v_m},
            "source": self.source,
        }


def _sigma(value: Any, source: str, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise UncertaintyError(source, field, f"must be a number of metres, got {value!r}")
    if not 0.0 <= value <= MAX_SIGMA_M:
        raise UncertaintyError(source, field, f"must be 0-{MAX_SIGMA_M:g} m (a 1-sigma per axis), got {value!r}")
    return float(value)


def _k(value: Any, source: str, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not 0.0 <= value <= 10.0:
        raise UncertaintyError(source, field, f"must be a multiple of sigma from 0 to 10 (2: 97.7 % one-sided per axis), got {value!r}")
    return float(value)


# The scenario's [uncertainty] section: these fields, all optional (docs/formats.md).
SCENARIO_FIELDS = ("asv_sigma_m", "auv_sigma_m", "auv_sigma_down_m", "k", "preset")


def budget_from_table(data: Any, source: str, field: str = "uncertainty") -> UncertaintyBudget:
    """A budget from a scenario's ``[uncertainty]`` table: ``preset`` (an estimation preset,
    see ``budget_for_preset``) and/or ``asv_sigma_m``, ``auv_sigma_m`` (horizontal 1-sigma per
    axis, m), ``auv_sigma_down_m`` (the ROV's depth, m), ``k``; given figures override the
    preset's. Raises ``UncertaintyError`` naming the field."""
    if not isinstance(data, dict):
        raise UncertaintyError(source, field, f"must be a table ([{field}]), got {type(data).__name__}")
    unknown = sorted(set(data) - set(SCENARIO_FIELDS))
    if unknown:
        raise UncertaintyError(source, f"{field}.{unknown[0]}", f"unknown field; allowed here: {', '.join(SCENARIO_FIELDS)}")
    if "preset" in data:
        try:
            base = budget_for_preset(data["preset"]) if isinstance(data["preset"], str) else None
        except ValueError as exc:
            raise UncertaintyError(source, f"{field}.preset", str(exc)) from None
        if base is None:
            raise UncertaintyError(source, f"{field}.preset", f"must be one of {', '.join(PRESETS)}, got {data['preset']!r}")
    else:
        base = UncertaintyBudget()
    return UncertaintyBudget(
        asv_sigma_h_m=_sigma(data["asv_sigma_m"], source, f"{field}.asv_sigma_m") if "asv_sigma_m" in data else base.asv_sigma_h_m,
        auv_sigma_h_m=_sigma(data["auv_sigma_m"], source, f"{field}.auv_sigma_m") if "auv_sigma_m" in data else base.auv_sigma_h_m,
        auv_sigma_v_m=_sigma(data["auv_sigma_down_m"], source, f"{field}.auv_sigma_down_m") if "auv_sigma_down_m" in data else base.auv_sigma_v_m,
        k=_k(data["k"], source, f"{field}.k") if "k" in data else base.k,
        source=f"{source} [{field}]",
    )


def budget_from_dict(data: Any, source: str, field: str = "uncertainty") -> UncertaintyBudget:
    """A budget from a plan file's ``uncertainty`` field (``UncertaintyBudget.to_dict``)."""
    if not isinstance(data, dict):
        raise UncertaintyError(source, field, "must be an object")
    if data.get("version") != BUDGET_VERSION:
        raise UncertaintyError(source, f"{field}.version", f"unsupported version {data.get('version')!r}; this CoralGuide reads version {BUDGET_VERSION}")
    sig = {}
    for v in VEHICLES:
        entry = data.get(v)
        if not isinstance(entry, dict):
            raise UncertaintyError(source, f"{field}.{v}", "must be an object {\"sigma_h_m\", \"sigma_v_m\"}")
        for axis in ("sigma_h_m", "sigma_v_m"):
            sig[(v, axis)] = _sigma(entry.get(axis, 0.0), source, f"{field}.{v}.{axis}")
    return UncertaintyBudget(
        asv_sigma_h_m=sig[("asv", "sigma_h_m")], auv_sigma_h_m=sig[("auv", "sigma_h_m")],
        asv_sigma_v_m=sig[("asv", "sigma_v_m")], auv_sigma_v_m=sig[("auv", "sigma_v_m")],
        k=_k(data.get("k"), source, f"{field}.k"), source=str(data.get("source", "")),
    )


# 1-sigma per axis [m] of each vehicle's position estimate under the simulator's estimation
# presets (``--estimation-error``), derived from the error models' parameters in
# sitl/mavlink/estimator.py (PRESETS; coralguide imports no simulator, so the figures are
# copied here: keep them in step):
# - boat (GpsFollowing): the EKF follows its GPS, whose error is Gauss-Markov with spread
#   gps_sigma_m per axis (realistic 0.7, poor 2.0, rtk 0.01); the white noise (0.1 / 0.3 /
#   0.005 m) is averaged away by the EKF's 1 s lag; the heading bias does not move a
#   GPS-aided position. Sigma = gps_sigma_m.
# - ROV (DvlDeadReckoning): its registration and the error of its dead reckoning since. The
#   registration: the EKF origin is not exactly where the dead reckoning began, start_sigma_m
#   per axis (realistic 0.3, the topside GNSS's; poor 1.0; rtk 0.3), drawn once; registering by
#   UGPS fixes is no better (their global positions carry the same topside GNSS). The dead
#   reckoning over PRESET_ROV_TRAVEL_M of travel and PRESET_ROV_DURATION_S: a DVL scale error s
#   and a heading bias h (drawn once) give an error of D * sqrt(s^2 + h^2) / sqrt(2) per axis; the
#   velocity bias (Ornstein-Uhlenbeck, spread b, time tau) integrates to a variance
#   2 b^2 tau^2 (T / tau - 1 + exp(-T / tau)). realistic: s 0.005, h 1 deg, b 0.002 m/s,
#   tau 60 s -> 0.17 m; poor: s 0.02, h 4 deg, b 0.01 m/s -> 0.71 m; rtk: the realistic ROV
#   -> 0.17 m. Together (in quadrature): realistic 0.34 m, poor 1.23 m, rtk 0.34 m.
# - depth: measured by pressure, without model error (the module's docstring): 0.
_ROV_MODELS = {  # (scale_sigma, heading_sigma_deg, bias_sigma_m_s, bias_tau_s)
    "realistic": (0.005, 1.0, 0.002, 60.0),
    "poor": (0.02, 4.0, 0.01, 60.0),
    "rtk": (0.005, 1.0, 0.002, 60.0),
}
_ROV_REGISTRATION_SIGMA_M = {"realistic": 0.3, "poor": 1.0, "rtk": 0.3}  # DvlDeadReckoning.start_sigma_m
_BOAT_GPS_SIGMA_M = {"realistic": 0.7, "poor": 2.0, "rtk": 0.01}


def rov_dead_reckoning_sigma_m(scale_sigma: float, heading_sigma_deg: float, bias_sigma_m_s: float, bias_tau_s: float,
                               travel_m: float = PRESET_ROV_TRAVEL_M, duration_s: float = PRESET_ROV_DURATION_S) -> float:
    """1-sigma per horizontal axis [m] of DVL dead reckoning after ``travel_m`` in ``duration_s``
    (the error model of sitl/mavlink/estimator.py's DvlDeadReckoning; formula above)."""
    drift = travel_m * math.hypot(scale_sigma, math.radians(heading_sigma_deg)) / math.sqrt(2.0)
    x = duration_s / bias_tau_s
    bias_var = 2.0 * bias_sigma_m_s**2 * bias_tau_s**2 * (x - 1.0 + math.exp(-x))
    return math.sqrt(drift**2 + bias_var)


PRESETS = ("off", *_ROV_MODELS)


def preset_sigmas_m(name: str, rov_travel_m: float = PRESET_ROV_TRAVEL_M, rov_duration_s: float = PRESET_ROV_DURATION_S) -> tuple[float, float]:
    """(boat, ROV) horizontal 1-sigma per axis [m] of an estimation preset, the ROV's its
    registration and its dead reckoning after ``rov_travel_m`` in ``rov_duration_s`` together,
    rounded to the centimetre; ValueError naming the choices for an unknown preset."""
    key = str(name).strip().lower()
    if key not in PRESETS:
        raise ValueError(f"estimation preset {name!r}: choose one of {', '.join(PRESETS)}")
    if key == "off":
        return 0.0, 0.0
    drift = rov_dead_reckoning_sigma_m(*_ROV_MODELS[key], travel_m=rov_travel_m, duration_s=rov_duration_s)
    return _BOAT_GPS_SIGMA_M[key], round(math.hypot(_ROV_REGISTRATION_SIGMA_M[key], drift), 2)


def budget_for_preset(name: str, k: float = DEFAULT_K, *, rov_travel_m: float = PRESET_ROV_TRAVEL_M,
                      rov_duration_s: float = PRESET_ROV_DURATION_S) -> UncertaintyBudget:
    """The budget of an estimation preset (``off``, ``realistic``, ``poor``, ``rtk``: the
    simulator's ``--estimation-error``) at ``k``; ``off`` is the zero budget. The ROV's sigma
    is its dead reckoning's after ``rov_travel_m`` in ``rov_duration_s`` (defaults: the paper
    scenarios' missions). ValueError naming the choices otherwise."""
    boat, rov = preset_sigmas_m(name, rov_travel_m, rov_duration_s)
    return UncertaintyBudget(asv_sigma_h_m=boat, auv_sigma_h_m=rov, k=float(k), source=f"preset {str(name).strip().lower()}")


def budget_of_option(text: str | None, option: str = "--uncertainty") -> UncertaintyBudget | None:
    """The budget an ``--uncertainty`` option gives (``asv=0.7,auv=0.3[,k=2]``, or a preset name
    first: ``realistic,k=1.5``); None when not given; ValueError naming the option otherwise."""
    from coralguide.cli_parsers import parse_uncertainty

    fields = parse_uncertainty(text)
    if fields is None:
        return None
    try:
        budget = budget_from_table(fields, option)
    except UncertaintyError as exc:
        raise ValueError(f"{option} {text!r}: {exc.reason}") from None
    return replace(budget, source=f"{option} {text}")


def sweep_budget(option: str, estimation_error: str) -> UncertaintyBudget | None:
    """A sweep's budget: ``auto``, the one of the runs' estimation preset (none for ``off``);
    ``none``; or an ``--uncertainty`` spec (``budget_of_option``)."""
    if option == "none":
        return None
    if option == "auto":
        budget = budget_for_preset(estimation_error)
        return None if budget.is_zero else budget
    return budget_of_option(option)


__all__ = [
    "DEFAULT_K", "PRESETS", "UncertaintyBudget", "UncertaintyError", "budget_for_preset", "budget_from_dict",
    "budget_of_option", "sweep_budget",
    "budget_from_table", "preset_sigmas_m", "rov_dead_reckoning_sigma_m",
]
