"""The landing's slip limit (``landing_slip_max``, trajopt.formulation.problem).

A loaded foot's slip is bounded by ``loaded_slip_max`` at every node; the
landing's limit tightens that bound from ``peak_node`` on, so that the feet
land where they stay instead of landing wide and sliding in under load. The
rows are ``N (slip_pos + slip_neg - limit) <= 0``; the tests evaluate them at
a point with a known load and slip, node by node.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import ROLL_OFF, constraint_group, evaluate_rows
from trajopt.formulation.problem import transcribe
from trajopt.formulation.settings import build_settings

LOAD = 0.5  # on each foot at every node, in the problem's force unit (body weights)
SLIP = 1.5  # m/s forwards at every node


def _rows(manoeuvre: str, overrides: dict):
    """The loaded-slip rows (2, N) at LOAD and SLIP, with their settings."""
    p, s = build_settings(manoeuvre, overrides)
    prob = transcribe(p, s)
    group = constraint_group(prob, "loaded_slip")
    if group is None:
        return None, s
    expr, lo, hi = group
    assert np.all(np.isinf(lo)) and np.all(hi == 0.0)
    shape = (2, s.nodes)
    x = prob.variables.pack(
        {
            "foot_normal": np.full(shape, LOAD),
            "slip_pos": np.full(shape, SLIP),
            "slip_neg": np.zeros(shape),
        }
    )
    return evaluate_rows(prob, expr, x).reshape(shape), s


def test_without_the_landing_limit_every_node_has_the_loaded_one():
    rows, s = _rows("SO", {"landing_slip_max": "none"})
    np.testing.assert_allclose(rows, LOAD * (SLIP - s.loaded_slip_max))
    assert np.all(rows < 0)  # 1.5 m/s is within the 2 m/s limit


def test_the_landing_limit_holds_from_the_peak_node_on():
    rows, s = _rows("SO", {"landing_slip_max": "1"})
    k = s.peak_node
    np.testing.assert_allclose(rows[:, :k], LOAD * (SLIP - 2.0))
    np.testing.assert_allclose(rows[:, k:], LOAD * (SLIP - 1.0))
    assert np.all(rows[:, :k] < 0) and np.all(rows[:, k:] > 0)  # violated after the peak only


def test_a_landing_limit_looser_than_the_loaded_one_changes_nothing():
    rows, s = _rows("SO", {"landing_slip_max": "3"})
    np.testing.assert_allclose(rows, LOAD * (SLIP - s.loaded_slip_max))


def test_without_a_peak_node_the_landing_limit_holds_at_every_node():
    rows, s = _rows("OD", {"landing_slip_max": "1", **ROLL_OFF})
    assert s.peak_node is None
    np.testing.assert_allclose(rows, LOAD * (SLIP - 1.0))


def test_the_landing_limit_alone_leaves_the_flight_free():
    rows, s = _rows("SO", {"loaded_slip_max": "none", "landing_slip_max": "1"})
    k = s.peak_node
    np.testing.assert_allclose(rows[:, :k], LOAD * (SLIP - 2 * s.speed_max))
    np.testing.assert_allclose(rows[:, k:], LOAD * (SLIP - 1.0))


def test_no_limit_no_rows():
    rows, _ = _rows("SO", {"loaded_slip_max": "none", "landing_slip_max": "none"})
    assert rows is None


def test_a_landing_limit_that_is_not_a_speed_is_refused():
    with pytest.raises(ValueError, match=r"landing_slip_max must be positive \[m/s\]"):
        build_settings("SO", {"landing_slip_max": "0"})
