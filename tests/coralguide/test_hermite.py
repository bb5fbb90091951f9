"""Quintic Hermite interpolation: values and first two derivatives at the nodes, C2 between."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coralguide.hermite import QuinticHermite

PROPERTY = settings(max_examples=100, deadline=None, derandomize=True, database=None)

_nodes = st.lists(st.floats(0.05, 3.0), min_size=1, max_size=8).map(lambda gaps: np.concatenate([[0.0], np.cumsum(gaps)]))
_data = st.floats(-5.0, 5.0)


@PROPERTY
@given(_nodes, st.data())
def test_it_passes_its_data_and_is_c2_at_every_node(x: np.ndarray, data) -> None:
    n = len(x)
    y, dy, ddy = (np.array(data.draw(st.lists(_data, min_size=2 * n, max_size=2 * n))).reshape(n, 2) for _ in range(3))
    f = QuinticHermite(x, y, dy, ddy)
    for nu, want in ((0, y), (1, dy), (2, ddy)):
        np.testing.assert_allclose(f(x, nu), want, atol=1e-9)
        # Continuous across every inner node: the left and right pieces agree (up to the
        # next derivative times the distance between the two evaluations).
        inner = x[1:-1]
        eps = 1e-9
        slope = np.maximum(np.abs(f(inner - eps, nu + 1)), np.abs(f(inner + eps, nu + 1)))
        assert np.all(np.abs(f(inner - eps, nu) - f(inner + eps, nu)) <= 2.5 * eps * slope + 1e-9)


@PROPERTY
@given(st.lists(st.floats(-2.0, 2.0), min_size=6, max_size=6), _nodes)
def test_a_quintic_is_reproduced_exactly(coef: list, x: np.ndarray) -> None:
    poly = np.polynomial.Polynomial(coef)
    f = QuinticHermite(x, poly(x), poly.deriv(1)(x), poly.deriv(2)(x))
    q = np.linspace(x[0], x[-1], 97)
    for nu in range(4):
        np.testing.assert_allclose(f(q, nu)[:, 0], poly.deriv(nu)(q), atol=1e-7 * (1 + np.abs(coef).sum()) * max(1.0, x[-1]) ** 5)


def test_queries_outside_are_clamped_and_bad_nodes_refused() -> None:
    f = QuinticHermite(np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.array([1.0, 1.0]), np.zeros(2))
    np.testing.assert_allclose(f(np.array([-1.0, 0.5, 2.0]))[:, 0], [0.0, 0.5, 1.0])
    with pytest.raises(ValueError):
        QuinticHermite(np.array([0.0, 0.0]), np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError):
        f(np.array([0.5]), 4)
