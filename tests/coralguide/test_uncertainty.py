"""The uncertainty budget: its geometry against sampled errors, its parsers, its presets, and the
tether constraint with a budget against a brute-force reading."""

from __future__ import annotations

import math

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coralguide.cli_parsers import parse_uncertainty
from coralguide.scenario import load_scenario
from coralguide.uncertainty import (
    PRESETS,
    UncertaintyBudget,
    UncertaintyError,
    budget_for_preset,
    budget_from_dict,
    budget_from_table,
    preset_sigmas_m,
    rov_dead_reckoning_sigma_m,
)

sigma = st.floats(0.0, 1.0)
chords = st.tuples(st.floats(-6.0, 6.0), st.floats(-6.0, 6.0), st.floats(-8.0, 8.0)).filter(lambda d: np.linalg.norm(d) >= 3.0)


@settings(max_examples=40, deadline=None)
@given(chords, sigma, sigma, sigma, st.integers(0, 2**31 - 1))
def test_budgeted_chord_covers_sampled_errors_at_k2(chord, s_asv, s_auv, s_down, seed) -> None:
    """The chord the budget covers is exceeded by the true chord no more often than the
    5 % (the one-sided 2-sigma tail along it, the 2-sigma one across it; sampled)."""
    budget = UncertaintyBudget(asv_sigma_h_m=s_asv, auv_sigma_h_m=s_auv, auv_sigma_v_m=s_down, k=2.0)
    d = np.array(chord, float)
    rng = np.random.default_rng(seed)
    n = 20000
    e_asv = rng.standard_normal((n, 3)) * [s_asv, s_asv, 0.0]
    e_auv = rng.standard_normal((n, 3)) * [s_auv, s_auv, s_down]
    true = np.linalg.norm(d + e_auv - e_asv, axis=1)
    covered = float(budget.budgeted_chord_m(d)[0])
    assert covered >= np.linalg.norm(d) - 1e-12
    assert float(np.mean(true > covered)) <= 0.052


@settings(max_examples=50, deadline=None)
@given(chords, sigma, sigma, st.floats(0.0, 4.0), st.floats(0.0, 4.0))
def test_budgeted_chord_grows_with_k_and_vanishes_without_sigma(chord, s_asv, s_auv, k1, k2) -> None:
    d = np.array([chord], float)
    b = UncertaintyBudget(asv_sigma_h_m=s_asv, auv_sigma_h_m=s_auv)
    lo, hi = sorted((k1, k2))
    assert b.with_k(lo).budgeted_chord_m(d)[0] <= b.with_k(hi).budgeted_chord_m(d)[0] + 1e-12
    assert UncertaintyBudget(k=hi).budgeted_chord_m(d)[0] == pytest.approx(np.linalg.norm(d))
    # the reserve and the margin add in quadrature: never more than their sum, never less than either
    r = 0.45
    with_r = b.with_k(hi).budgeted_chord_m(d, reserve_m=r)[0]
    bare = b.with_k(0.0).budgeted_chord_m(d)[0]
    margin = b.with_k(hi).budgeted_chord_m(d)[0] - bare
    assert max(margin, r) - 1e-9 <= with_r - bare <= margin + r + 1e-9


@given(sigma, sigma, sigma, st.floats(0.0, 4.0))
def test_margins(s_asv, s_auv, s_down, k) -> None:
    b = UncertaintyBudget(asv_sigma_h_m=s_asv, auv_sigma_h_m=s_auv, auv_sigma_v_m=s_down, k=k)
    assert b.clearance_margin_m("asv") == pytest.approx(k * s_asv)
    assert b.clearance_margin_m("auv") == pytest.approx(k * max(s_auv, s_down))
    m = b.tether_point_margins_m(32)
    assert m[0] == pytest.approx(k * s_asv) and m[-1] == pytest.approx(k * max(s_auv, s_down))
    assert np.all(m <= k * max(s_asv, s_auv, s_down) + 1e-12)
    assert b.is_zero == (k == 0.0 or not (s_asv or s_auv or s_down))


def test_presets_follow_the_simulator_models() -> None:
    assert preset_sigmas_m("off") == (0.0, 0.0) and budget_for_preset("off").is_zero
    boat, rov = preset_sigmas_m("realistic")
    assert boat == 0.7 and 0.3 < rov < 0.4  # GPS 0.7 m; registration 0.3 m and DVL dead reckoning over 12 m, 40 s
    from sitl.mavlink.estimator import PRESETS as SIMULATED  # the figures copied from the simulator's models

    for name in ("realistic", "poor", "rtk"):
        m = SIMULATED[name].rov
        drift = rov_dead_reckoning_sigma_m(m.scale_sigma, m.heading_sigma_deg, m.bias_sigma_m_s, m.bias_tau_s)
        assert preset_sigmas_m(name) == (SIMULATED[name].boat.gps_sigma_m, round(math.hypot(m.start_sigma_m, drift), 2)), name
    assert preset_sigmas_m("poor")[0] > boat and preset_sigmas_m("poor")[1] > rov
    assert preset_sigmas_m("rtk") == (0.01, rov)
    assert budget_for_preset("realistic", rov_travel_m=40.0).auv_sigma_h_m > rov
    assert rov_dead_reckoning_sigma_m(0.005, 1.0, 0.002, 60.0, travel_m=0.0, duration_s=0.0) == 0.0
    assert set(PRESETS) == {"off", "realistic", "poor", "rtk"}
    with pytest.raises(ValueError, match="choose one of off, realistic, poor, rtk"):
        budget_for_preset("sunny")


def test_scenario_table_and_plan_field_round_trip() -> None:
    b = budget_from_table({"preset": "realistic", "auv_sigma_m": 0.3, "k": 2.5}, "s.toml")
    assert (b.asv_sigma_h_m, b.auv_sigma_h_m, b.k) == (0.7, 0.3, 2.5)
    back = budget_from_dict(b.to_dict(), "plan.json")
    assert replace(back, source="") == replace(b, source="")
    with pytest.raises(UncertaintyError, match="uncertainty.asv_sigma"):
        budget_from_table({"asv_sigma": 0.5}, "s.toml")
    with pytest.raises(UncertaintyError, match="uncertainty.auv_sigma_m.*0-50 m"):
        budget_from_table({"auv_sigma_m": -1.0}, "s.toml")
    with pytest.raises(UncertaintyError, match="uncertainty.preset"):
        budget_from_table({"preset": "sunny"}, "s.toml")
    with pytest.raises(UncertaintyError, match="uncertainty.version"):
        budget_from_dict({**b.to_dict(), "version": 9}, "plan.json")


def test_parse_uncertainty_option() -> None:
    assert parse_uncertainty(None) is None
    assert parse_uncertainty("asv=0.7,auv=0.3") == {"asv_sigma_m": 0.7, "auv_sigma_m": 0.3}
    assert parse_uncertainty("rtk,k=1.5") == {"preset": "rtk", "k": 1.5}
    assert parse_uncertainty("asv=0.7,auv=0.3,auv_down=0.1,k=3") == {"asv_sigma_m": 0.7, "auv_sigma_m": 0.3, "auv_sigma_down_m": 0.1, "k": 3.0}
    for bad, why in (("asv=x", "not a number"), ("boat=1", "unknown key"), ("asv=-1", "0-50 m"), ("k=11", "k must be 0-10"), ("asv=1,rtk", "not KEY=VALUE")):
        with pytest.raises(ValueError, match=f"--uncertainty.*{why}"):
            parse_uncertainty(bad)


_BOP = load_scenario("bop")
_pairs = st.tuples(st.floats(-8, 8), st.floats(-8, 8), st.floats(-3, 3), st.floats(-3, 3), st.floats(2.0, 9.5))


@settings(max_examples=60, deadline=None)
@given(_pairs, sigma, sigma)
def test_tether_constraint_with_a_budget_reads_every_point(pair, s_asv, s_auv) -> None:
    """The two-step reading of the cable with the budget's margins gives the brute-force answer;
    a zero budget gives the answer without one."""
    n, e, dn, de, down = pair
    asv = np.array([[n, e, 0.0]])
    auv = np.array([[n + dn, e + de, down]])
    budget = UncertaintyBudget(asv_sigma_h_m=s_asv, auv_sigma_h_m=s_auv)
    tc = replace(_BOP.tether_constraint(), budget=budget)
    brute = bool(budget.budgeted_chord_m((auv + tc.auv_attach_ned) - (asv + tc.asv_attach_ned), reserve_m=(1 - tc.max_chord_ratio) * tc.length_m)[0] <= tc.length_m)
    if brute:
        inner = tc.shapes(asv, auv).points[:, 1:-1]
        brute = bool((tc.world.clearance(inner) - budget.tether_point_margins_m(tc.n_points)[1:-1]).min() >= tc.clearance_m)
    assert bool(tc.ok(asv, auv)[0]) == brute
    plain, zero = _BOP.tether_constraint(), replace(_BOP.tether_constraint(), budget=UncertaintyBudget())
    assert bool(plain.ok(asv, auv)[0]) == bool(zero.ok(asv, auv)[0])
    assert bool(plain.chord_ok(asv, auv)[0]) == bool(zero.chord_ok(asv, auv)[0])
