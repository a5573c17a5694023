"""The graze term of ``J_S`` (``graze_weight``, ``graze_reach``).

A wheel or foot at a closed gap that ends its step moving into its surface is
charged its approach speed squared, loaded or not; one that rests or leaves
costs (about) nothing, and so does one a few ``graze_reach`` off its surface.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ollie_env.metrics import grazing_contact_speed
from ollie_env.reference import ReferenceMotion
from tests.helpers import RIGID_REFERENCES, RIGID_WHEELS
from trajopt.formulation.objective import APPROACH_SMOOTHING, approach_speed, graze_term
from trajopt.formulation.problem import transcribe
from trajopt.formulation.settings import build_settings
from trajopt.solver.guess import initial_guess


def _value(expr) -> float:
    return float(ca.DM(expr))


def test_the_approach_speed_is_the_speed_into_the_surface():
    for rate in (-2.0, -0.5, -0.1):
        assert _value(approach_speed(rate)) == pytest.approx(rate, rel=3e-3)
    for rate in (0.1, 0.5, 2.0):
        assert abs(_value(approach_speed(rate))) < 3e-4
    assert _value(approach_speed(0.0)) == pytest.approx(-APPROACH_SMOOTHING / 2)


def test_the_graze_term_falls_off_with_the_gap():
    reach, rate = 0.001, -0.3
    closed = _value(graze_term(0.0, rate, reach))
    assert closed == pytest.approx(_value(approach_speed(rate)) ** 2)
    assert _value(graze_term(reach, rate, reach)) == pytest.approx(closed / np.e)
    assert _value(graze_term(10 * reach, rate, reach)) < 1e-4 * closed
    assert _value(graze_term(0.0, -rate, reach)) < 1e-6 * closed  # leaving costs nothing
    # below zero the weight keeps growing, smoothly and without overflow
    below = _value(graze_term(-reach, rate, reach))
    assert below == pytest.approx(2.5 * closed)
    assert np.isfinite(_value(graze_term(-10.0, rate, reach)))
    gap = ca.SX.sym("gap")
    weight = graze_term(gap, rate, reach) / closed
    slopes = ca.Function("d", [gap], [ca.jacobian(weight, gap), ca.hessian(weight, gap)[0]])
    for side in (-1e-12, 1e-12):
        d1, d2 = (float(v) for v in slopes(side))
        assert d1 == pytest.approx(-1 / reach, rel=1e-6)
        assert d2 == pytest.approx(1 / reach**2, rel=1e-6)


def _j_s(prob, values: dict) -> float:
    f = ca.Function("j_s", [prob.variables.vector()], [prob.objective_parts["J_S"]])
    return float(f(prob.variables.pack(values)))


def _resting_board(p, s):
    prob = transcribe(p, s)
    values = prob.variables.unpack(prob.variables.pack(initial_guess(p, s)))
    values["wheel"] = np.zeros_like(values["wheel"])
    values["foot_normal"] = np.zeros_like(values["foot_normal"])
    q = np.array(values["q"], dtype=float)
    q[2, :] = 0.0  # a level board on its wheels, the feet on the deck
    values["q"] = q
    values["dq"] = np.zeros_like(values["dq"])
    return prob, values


def test_an_unloaded_wheel_moving_into_the_ground_is_charged():
    weight, k, speed = 1e4, 5, 0.2
    # rigid wheels: compliant ones are charged for nothing (the next test but one)
    p, s = build_settings("SO", {"graze_weight": weight, **RIGID_WHEELS})
    prob, values = _resting_board(p, s)
    at_rest = _j_s(prob, values)
    # the board sinks at node k+1 with nothing loaded: both wheel points move
    # into the ground; the deck moves away from the still feet
    dq = np.zeros_like(values["dq"])
    dq[1, k + 1] = -speed
    values["dq"] = dq
    dt = s.master_step * float(np.asarray(values["h"]).ravel()[k])
    a = _value(approach_speed(-speed)) ** 2
    a0 = _value(approach_speed(0.0)) ** 2
    leave = _value(approach_speed(speed)) ** 2
    expected = weight * dt * (2 * (a - a0) + 2 * (leave - a0))
    assert _j_s(prob, values) - at_rest == pytest.approx(expected, rel=1e-9)
    assert expected > 0.5 * weight * dt * 2 * speed**2
    # rising instead, the wheels leave the ground and the deck moves into the
    # feet: the feet are charged, the wheels are not
    dq[1, k + 1] = speed
    values["dq"] = dq
    expected = weight * dt * (2 * (leave - a0) + 2 * (a - a0))
    assert _j_s(prob, values) - at_rest == pytest.approx(expected, rel=1e-9)


def test_without_the_weight_an_unloaded_contact_costs_nothing():
    p, s = build_settings("SO")
    assert s.graze_weight == 0.0
    prob, values = _resting_board(p, s)
    dq = np.zeros_like(values["dq"])
    dq[1, 6] = -0.2
    values["dq"] = dq
    assert _j_s(prob, values) == 0.0


BAD = [{"graze_reach": "0"}, {"graze_reach": "-1e-3"}, {"graze_weight": "-1"}]


@pytest.mark.parametrize("bad", BAD)
def test_bad_graze_settings_are_refused(bad):
    with pytest.raises(ValueError, match="graze_"):
        build_settings("SO", bad)


def test_with_compliant_wheels_only_the_feet_are_charged():
    weight, k, speed = 1e4, 5, 0.2
    p, s = build_settings(
        "SO", {"graze_weight": weight, "wheel_stiffness": 1e5, "wheel_damping": 0.5}
    )
    prob, values = _resting_board(p, s)
    at_rest = _j_s(prob, values)
    dt = s.master_step * float(np.asarray(values["h"]).ravel()[k])
    a = _value(approach_speed(-speed)) ** 2
    a0 = _value(approach_speed(0.0)) ** 2
    leave = _value(approach_speed(speed)) ** 2
    dq = np.zeros_like(values["dq"])
    for board_vy, feet in ((-speed, leave), (speed, a)):  # sinking on the springs, rising
        dq[1, k + 1] = board_vy
        values["dq"] = dq
        expected = weight * dt * 2 * (feet - a0)
        assert _j_s(prob, values) - at_rest == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_the_metric_sees_an_unloaded_wheel_moving_into_the_ground():
    ref = ReferenceMotion.load(RIGID_REFERENCES / "od.npz")  # rigid wheels, rolling off
    before = grazing_contact_speed(ref)
    assert before.max() < 0.02  # OD rolls on loaded wheels, its feet on the deck
    nodes = np.arange(3, 7)
    arrays = dict(ref.arrays)
    force = arrays["contact_force"].copy()
    wheels = [ref.contact("back_wheel"), ref.contact("front_wheel")]
    for c in wheels:
        force[nodes - 1, c] = 0.0  # the steps into nodes 3-6 carry no wheel load
    dq = arrays["dq"].copy()
    dq[nodes, 1] -= 0.3  # the board sinks at 0.3 m/s at those nodes
    arrays["contact_force"], arrays["dq"] = force, dq
    after = grazing_contact_speed(ReferenceMotion(arrays, ref.meta))
    np.testing.assert_allclose(after[nodes - 1, :2], 0.3, atol=0.01)
    # loaded (OD's back wheel is; its front wheel rests unloaded within 0.1
    # mm), the same motion is the resting metric's business, not this one's
    arrays["contact_force"] = ref["contact_force"]
    loaded = grazing_contact_speed(ReferenceMotion(arrays, ref.meta))
    assert loaded[nodes - 1, 0].max() == 0.0
    np.testing.assert_allclose(loaded[nodes - 1, 1], 0.3, atol=0.01)
    # rising instead, the wheels leave the ground: no approach
    dq[nodes, 1] += 0.6
    arrays["contact_force"], arrays["dq"] = force, dq
    rising = grazing_contact_speed(ReferenceMotion(arrays, ref.meta))
    assert rising[nodes - 1, :2].max() == 0.0
