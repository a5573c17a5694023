"""The legs' hard stops along a step's path, not only at its ends.

Under the trapezoid position rule each coordinate follows a parabola over a
step. ``ollie_env.metrics.stop_overshoot`` measures how far a file's legs pass
a stop between nodes; ``stop_path`` (``trajopt.formulation.limits``) keeps
the parabola's middle Bernstein control point inside the stops, which keeps
the whole path inside them.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ollie_env.metrics import stop_overshoot
from ollie_env.reference import ReferenceMotion, shipped_reference_path
from trajopt.formulation.limits import stop_path_points
from trajopt.formulation.problem import transcribe
from trajopt.formulation.settings import build_settings
from trajopt.solver.guess import initial_guess


def _parabola(r0: float, v0: float, v1: float, dt: float, samples: int = 2001) -> np.ndarray:
    """The trapezoid rule's path of one coordinate over a step: constant acceleration."""
    t = np.linspace(0.0, dt, samples)
    return r0 + v0 * t + (v1 - v0) / dt * t**2 / 2


def test_the_control_point_bounds_the_steps_parabola():
    rng = np.random.default_rng(0)
    q = ca.DM.zeros(11, 2)
    dq = ca.DM.zeros(11, 2)
    for _ in range(200):
        r0, v0, v1, dt = rng.uniform(0, 0.45), *rng.uniform(-8, 8, 2), rng.uniform(0.005, 0.015)
        r1 = r0 + dt * (v0 + v1) / 2
        q[8, 0], q[8, 1], dq[8, 0], dq[8, 1] = r0, r1, v0, v1
        middle = float(stop_path_points(q, dq, ca.DM([[dt]]))[0, 0])
        path = _parabola(r0, v0, v1, dt)
        hull = (min(r0, r1, middle), max(r0, r1, middle))
        assert hull[0] - 1e-12 <= path.min() and path.max() <= hull[1] + 1e-12


def test_a_leg_that_passes_its_stop_between_nodes_is_seen():
    # 1 cm under the upper stop, extending at 5 m/s and reversing to -5 m/s:
    # both nodes inside the stop, the path 2.5 mm past it
    rmax, dt = 0.45, 0.01
    r0, v0, v1 = rmax - 0.01, 5.0, -5.0
    assert _parabola(r0, v0, v1, dt).max() == pytest.approx(rmax + 0.0025, abs=1e-6)
    q, dq = ca.DM.zeros(11, 2), ca.DM.zeros(11, 2)
    q[8, 0], q[8, 1], dq[8, 0], dq[8, 1] = r0, r0, v0, v1
    assert float(stop_path_points(q, dq, ca.DM([[dt]]))[0, 0]) > rmax

    ref = ReferenceMotion.load(shipped_reference_path("OD"))
    assert ref.meta["settings"]["position_rule"] == "trapezoid"
    assert stop_overshoot(ref).max() < 1e-3  # the shipped OD stays inside
    arrays = {name: np.array(value) for name, value in ref.arrays.items()}
    node = 30
    t = arrays["t"]
    arrays["q"][node, 10] = arrays["q"][node + 1, 10] = rmax - 0.01
    step = t[node + 1] - t[node]
    arrays["dq"][node, 10] = 0.05 / step  # 5 cm/step towards the stop...
    arrays["dq"][node + 1, 10] = -arrays["dq"][node, 10]  # ...and back: the ends agree
    over = stop_overshoot(ReferenceMotion(arrays, ref.meta))
    assert int(np.argmax(over)) == node
    expected = _parabola(rmax - 0.01, arrays["dq"][node, 10], arrays["dq"][node + 1, 10], step)
    assert over[node] == pytest.approx(expected.max() - rmax, rel=1e-6)


def _problem(overrides: dict):
    p, s = build_settings("SO", overrides)
    return transcribe(p, s)


def _names(overrides: dict) -> set[str]:
    return {name for name, *_ in _problem(overrides).constraints.groups}


def test_the_stop_path_rows_exist_only_with_the_setting_and_the_trapezoid_rule():
    assert "stop_path" not in _names({"stop_path": "false"})
    assert "stop_path" in _names({})  # on by default since 2026-12-24
    assert "stop_path" in _names({"stop_path": "true"})
    assert "stop_path" not in _names({"stop_path": "true", "position_rule": "euler"})


def test_the_stop_path_rows_are_each_steps_control_point_within_the_stops():
    prob = _problem({"stop_path": "true"})
    p, s, V = prob.params, prob.settings, prob.variables
    ((expr, lo, hi),) = [
        (e, lo, hi) for name, e, lo, hi in prob.constraints.groups if name == "stop_path"
    ]
    x = V.pack(initial_guess(p, s))
    values = V.unpack(x)
    rows = np.asarray(ca.Function("rows", [V.vector()], [expr])(x))
    assert rows.shape == (2, s.nodes - 1)
    dt = s.master_step * np.asarray(values["h"]).reshape(1, -1)
    q, dq = values["q"], values["dq"]
    expected = q[[8, 10], :-1] + dt * dq[[8, 10], :-1] / 2
    # the strike node's step starts from the velocity after the impact, a
    # variable of its own: the other steps start from their node's
    steps = np.arange(s.nodes - 1) != s.pop_node
    np.testing.assert_allclose(rows[:, steps], expected[:, steps], atol=1e-12)
    assert np.all(lo == 0.0) and np.all(hi == p.leg_extension_max)
