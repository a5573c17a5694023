"""Resting contacts: the ringing metric, its cost ``J_S`` (``contact_rest_weight``)
and feet that press or keep clear (``foot_clearance``).

Under the trapezoid position rule a closed contact can ring: its gap stays
zero at every node while its normal velocity flips sign from node to node.
``ollie_env.metrics.resting_contact_speed`` measures it from a file's arrays;
``J_S`` charges each loaded wheel and foot for the normal velocity it ends its
step with. ``foot_clearance`` keeps a foot from grazing the deck unloaded.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ollie_env.metrics import resting_contact_speed
from ollie_env.reference import ReferenceMotion, shipped_reference_path
from trajopt.formulation.problem import transcribe
from trajopt.formulation.settings import ProblemSettings, build_settings
from trajopt.solver.guess import initial_guess


def test_the_metric_sees_a_foot_that_rings_on_the_deck():
    ref = ReferenceMotion.load(shipped_reference_path("OD"))
    before = resting_contact_speed(ref)
    # OD's feet rest on the deck, loaded, over its first nodes
    nodes = np.arange(2, 10)
    assert np.all(before[nodes - 1, 2:] < 0.05)
    arrays = dict(ref.arrays)
    dq = arrays["dq"].copy()
    # both legs extend and retract in turn at 0.5 m/s: the feet move off and
    # into the deck while the file's gaps stay zero
    dq[nodes, 8] += 0.5 * (-1.0) ** nodes
    dq[nodes, 10] += 0.5 * (-1.0) ** nodes
    arrays["dq"] = dq
    after = resting_contact_speed(ReferenceMotion(arrays, ref.meta))
    assert np.all(after[nodes - 1, 2:] > 0.3)
    untouched = np.setdiff1d(np.arange(after.shape[0]), nodes - 1)
    np.testing.assert_array_equal(after[untouched], before[untouched])


def _j_s(prob, values: dict) -> float:
    f = ca.Function("j_s", [prob.variables.vector()], [prob.objective_parts["J_S"]])
    return float(f(prob.variables.pack(values)))


def test_j_s_is_load_times_normal_speed_squared_over_the_step():
    weight, k, speed = 3.0, 5, 0.4
    p, s = build_settings("SO", {"contact_rest_weight": weight})
    prob = transcribe(p, s)
    values = prob.variables.unpack(prob.variables.pack(initial_guess(p, s)))
    values["wheel"] = np.zeros_like(values["wheel"])
    values["foot_normal"] = np.zeros_like(values["foot_normal"])
    q = np.array(values["q"], dtype=float)
    q[2, :] = 0.0  # a level board
    values["q"] = q
    values["dq"] = np.zeros_like(values["dq"])
    assert _j_s(prob, values) == 0.0
    # the board rises at node k+1 with the rider still: its wheel points rise
    # with it and the deck moves into the feet, each at ``speed``
    dq = np.zeros_like(values["dq"])
    dq[1, k + 1] = speed
    values["dq"] = dq
    assert _j_s(prob, values) == 0.0  # nothing is loaded
    wheel = np.zeros_like(values["wheel"])
    wheel[0, k] = 1.5  # BW, the back wheel over step k
    feet = np.zeros_like(values["foot_normal"])
    feet[1, k] = 0.5  # BW, the front foot over step k
    values["wheel"], values["foot_normal"] = wheel, feet
    dt = s.master_step * float(np.asarray(values["h"]).ravel()[k])
    np.testing.assert_allclose(_j_s(prob, values), weight * 2.0 * speed**2 * dt, rtol=1e-9)
    # a load over another step does not pair with node k+1's speed
    wheel[0, k], wheel[0, k + 3] = 0.0, 1.5
    feet[1, k] = 0.0
    values["wheel"], values["foot_normal"] = wheel, feet
    assert _j_s(prob, values) == 0.0


def test_without_the_weight_j_s_is_zero():
    p, s = build_settings("SO", {"contact_rest_weight": 0.0})
    prob = transcribe(p, s)
    values = prob.variables.unpack(prob.variables.pack(initial_guess(p, s)))
    values["dq"] = np.ones_like(values["dq"])
    assert _j_s(prob, values) == 0.0


def test_a_negative_weight_is_a_clear_error():
    with pytest.raises(ValueError, match="contact_rest_weight must be non-negative"):
        ProblemSettings(contact_rest_weight=-1.0)


def test_a_foot_either_presses_or_keeps_clear():
    from trajopt.formulation.contacts import touch_or_clear

    clearance, load = 0.005, 0.04
    assert touch_or_clear(0.0, load, clearance, load) >= 0  # pressing with the load
    assert touch_or_clear(clearance, 0.0, clearance, load) >= 0  # clear by the clearance
    assert touch_or_clear(0.0, 0.0, clearance, load) < 0  # grazing the deck unloaded
    assert touch_or_clear(0.0, 0.5 * load, clearance, load) < 0  # half the load
    assert touch_or_clear(0.5 * clearance, 0.0, clearance, load) < 0  # half the clearance


def test_the_clearance_rows_exist_only_with_the_setting():
    def groups(overrides):
        p, s = build_settings("SO", overrides)
        return {name for name, *_ in transcribe(p, s).constraints.groups}

    assert "foot_touch_or_clear" not in groups({})
    assert "foot_touch_or_clear" in groups({"foot_clearance": 0.005})
    with pytest.raises(ValueError, match="foot_clearance must be positive"):
        ProblemSettings(foot_clearance=0.0)
    with pytest.raises(ValueError, match="foot_touch_load must be positive"):
        ProblemSettings(foot_touch_load=-1.0)
