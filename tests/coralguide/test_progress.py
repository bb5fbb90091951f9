"""Reference progress (step 4a): piecewise-linear knots smoothed by a triangular kernel."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coralguide.progress import Progress

PROPERTY = settings(max_examples=100, deadline=None, derandomize=True, database=None)

# Knot durations and steps (a step of 0 is a wait).
_knots = st.lists(st.tuples(st.floats(0.05, 5.0), st.one_of(st.just(0.0), st.floats(0.0, 3.0))), min_size=1, max_size=12)


def _progress(knots: list, h: float) -> Progress:
    t = np.concatenate([[0.0], np.cumsum([d for d, _ in knots])])
    y = np.concatenate([[0.0], np.cumsum([s for _, s in knots])])
    return Progress(t, y, h)


@PROPERTY
@given(_knots, st.floats(0.05, 1.0))
def test_progress_is_c2_monotone_and_at_rest_at_both_ends(knots: list, h: float) -> None:
    p = _progress(knots, h)
    tau = np.linspace(0.0, p.span_s, 4001)
    s, v = p(tau), p(tau, 1)
    assert np.all(v >= -1e-9) and np.all(np.diff(s) >= -1e-9)
    assert s[0] == 0.0 and s[-1] == pytest.approx(p.total_m, abs=1e-9)
    for nu in (1, 2):
        np.testing.assert_allclose(p(np.array([0.0, p.span_s]), nu), 0.0, atol=1e-9)
    # Continuous second derivative: no jumps between neighbouring samples beyond its
    # slope (s''' is bounded by the largest slope change over h^2).
    jerk = np.abs(p(tau, 3)).max()
    assert np.max(np.abs(np.diff(p(tau, 2)))) <= jerk * (tau[1] - tau[0]) * 1.001 + 1e-9
    # Never faster than the fastest segment.
    speeds = [step / d for d, step in knots]
    assert v.max() <= max(speeds) + 1e-9


@PROPERTY
@given(_knots, st.floats(0.05, 1.0))
def test_knots_are_reached_within_the_smoothing(knots: list, h: float) -> None:
    p = _progress(knots, h)
    speeds = np.array([0.0] + [step / d for d, step in knots] + [0.0])
    # Within h of a knot only its own slope change acts if the neighbours are further
    # than h; in general the error is at most the largest slope change times h / 6 per
    # knot within reach, bounded here by the largest speed times h.
    err = np.abs(p(p.knot_tau) - p.values)
    assert np.all(err <= np.abs(np.diff(speeds)).max() * h / 6.0 * (1 + 2 * int(np.ceil(2 * h / min(d for d, _ in knots)))) + 1e-9)


def test_a_single_segment_is_the_smoothed_ramp() -> None:
    p = Progress(np.array([0.0, 10.0]), np.array([0.0, 5.0]), 0.5)
    assert p.span_s == pytest.approx(11.0)
    # Cruise at 0.5 m/s between the two smoothed corners, half way there at the middle.
    np.testing.assert_allclose(p(np.array([3.0, 5.5, 8.0]), 1), 0.5, atol=1e-12)
    assert p(np.array([5.5]))[0] == pytest.approx(2.5)
    # The start: s = V tau^3 / (6 h^2) within h of it.
    assert p(np.array([0.25]))[0] == pytest.approx(0.5 * 0.25**3 / (6 * 0.25), rel=1e-9)


def test_a_wait_brings_the_vehicle_to_rest() -> None:
    p = Progress(np.array([0.0, 4.0, 8.0, 12.0]), np.array([0.0, 2.0, 2.0, 4.0]), 0.5)
    tau = np.linspace(p.knot_tau[1] + 0.5, p.knot_tau[2] - 0.5, 50)
    np.testing.assert_allclose(p(tau), 2.0, atol=1e-12)
    np.testing.assert_allclose(p(tau, 1), 0.0, atol=1e-12)
    np.testing.assert_allclose(p(tau, 2), 0.0, atol=1e-12)


@PROPERTY
@given(_knots, st.floats(0.05, 1.0))
def test_the_basis_is_the_progress_of_the_knot_values(knots: list, h: float) -> None:
    p = _progress(knots, h)
    tau = np.linspace(0.0, p.span_s, 301)
    for nu in range(3):
        np.testing.assert_allclose(p.basis(tau, nu) @ p.values, p(tau, nu), atol=1e-9 * (1 + p.total_m))
