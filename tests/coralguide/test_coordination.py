"""The coordination path (step 4a): the synchronization as one C2 curve of both progresses."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coralguide.coordination import CoordinationPath

PROPERTY = settings(max_examples=100, deadline=None, derandomize=True, database=None)

_steps = st.lists(
    st.tuples(st.one_of(st.just(0.0), st.floats(0.05, 2.0)), st.one_of(st.just(0.0), st.floats(0.05, 2.0))), min_size=1, max_size=15
).filter(lambda s: any(a + b > 0 for a, b in s))


def _values(steps: list) -> np.ndarray:
    return np.vstack([np.zeros((1, 2)), np.cumsum(np.array(steps, float), axis=0)]).T


@PROPERTY
@given(_steps, st.floats(0.05, 1.0))
def test_both_progresses_run_forward_smoothly_from_start_to_end(steps: list, blend: float) -> None:
    y = _values(steps)
    coord = CoordinationPath(y, max_blend_m=blend)
    sigma = np.linspace(0.0, coord.length_m, 3001)
    s, d1, d2 = coord.derivatives(sigma)
    np.testing.assert_allclose(s[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(s[:, -1], y[:, -1], atol=1e-9)
    # Never backwards, and always someone moving: unit speed in the plane of progress.
    assert np.all(d1 >= -1e-6)
    np.testing.assert_allclose(np.linalg.norm(d1, axis=0), 1.0, atol=1e-3)
    assert np.all(np.diff(s, axis=1) >= -1e-9)
    # The synchronized pairs are passed within half a blend.
    at = coord(coord.knot_sigma)
    assert np.all(np.linalg.norm(at - y, axis=0) <= 0.5 * blend + 1e-9)


def test_a_wait_is_a_smooth_stop_and_go() -> None:
    # The ASV moves 2 m while the AUV waits, then both move 2 m.
    coord = CoordinationPath(np.array([[0.0, 2.0, 4.0], [0.0, 0.0, 2.0]]), max_blend_m=0.3)
    sigma = np.linspace(0.0, coord.length_m, 2001)
    s, d1, d2 = coord.derivatives(sigma)
    waiting = sigma < 2.0 - 0.3
    np.testing.assert_allclose(s[1, waiting], 0.0, atol=1e-12)
    # The AUV starts without a jump in its speed ratio: continuous and zero at first.
    start = coord.path.from_source(np.array([2.0 - 0.3]))
    assert coord(start, 1)[1, 0] == pytest.approx(0.0, abs=1e-9)
    assert np.max(np.abs(np.diff(d1[1]))) < 0.02
    # Past the blend both move at the same rate (the last segment is diagonal).
    np.testing.assert_allclose(d1[:, sigma > 2.5], np.sqrt(0.5), atol=1e-6)


def test_a_pair_that_never_moves() -> None:
    coord = CoordinationPath(np.zeros((2, 3)))
    assert coord.length_m == 0.0
    np.testing.assert_allclose(coord(np.array([0.0])), 0.0)
    with pytest.raises(ValueError):
        CoordinationPath(np.array([[0.0, 1.0, 0.5], [0.0, 1.0, 2.0]]))
