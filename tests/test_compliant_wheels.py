"""Compliant wheels (``wheel_stiffness`` > 0): one spring law in the simulator
and the optimiser, no impulse through a spring, and a solve that obeys it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ollie_env import kinematics as kin
from ollie_env.model import SkaterParams, wheel_spring_force
from ollie_env.sim import Ground, OllieSim, SimConfig
from trajopt.formulation.impact import model_impact

SOFT = SkaterParams(wheel_stiffness=30_000.0, wheel_damping=0.5)


def _board_at(sim: OllieSim, height: float, theta: float, vy: float, omega: float) -> None:
    """The board at ``height`` [m] (its centre), the rider parked far away."""
    q = np.array([0.225, height, theta, 20.0, 5.0, 0.0, np.pi / 2, 0.0, 0.3, 0.0, 0.3])
    dq = np.zeros(11)
    dq[1], dq[2] = vy, omega
    k = kin.evaluate(sim.params, q[None], dq[None])
    sim.set_body_state(k["pos"][0], k["ang"][0], k["vel"][0], k["omega"][0])


def test_law_is_zero_at_first_touch_and_grows_with_depth_and_rate():
    assert wheel_spring_force(SOFT, 0.0, 3.0) == 0.0  # no force jump at touchdown
    assert wheel_spring_force(SOFT, 0.01, 0.0) == pytest.approx(300.0)
    assert wheel_spring_force(SOFT, 0.01, 1.0) == pytest.approx(450.0)
    assert wheel_spring_force(SOFT, 0.01, -1.0) == pytest.approx(150.0)
    assert SkaterParams().compliant_wheels and SOFT.compliant_wheels  # the default board's are
    assert not SkaterParams(wheel_stiffness=0.0).compliant_wheels
    with pytest.raises(ValueError, match="wheel_stiffness"):
        SkaterParams(wheel_stiffness=-1.0)


def test_simulator_pushes_each_wheel_with_the_law():
    sim = OllieSim(SOFT)
    # pitched, sinking and spinning: the two wheels have different depths and rates
    _board_at(sim, SOFT.ground_clearance - 0.01, -0.06, -0.5, 1.0)
    board = sim.bodies["board"]
    expected = []
    for local in sim.wheel_points:
        point = board.local_to_world(local)
        depth = -point.y
        rate = -board.velocity_at_world_point(point).y
        expected.append(max(0.0, wheel_spring_force(SOFT, depth, rate)) if depth > 0 else 0.0)
    assert expected[0] == 0.0 < expected[1]  # nose down: the back wheel is clear
    sim._push_wheels()
    assert board.force.y == pytest.approx(sum(expected), rel=1e-12)
    assert board.force.x == 0.0  # rolling wheels carry no ground friction
    assert sim.touching()["front_wheel"] and not sim.touching()["back_wheel"]


def test_dropped_board_settles_at_the_static_depth():
    # well damped: the Hunt-Crossley damping of a 2 kg board at millimetre
    # depths is otherwise too weak to settle it within the test's 3 s
    damped = dataclasses.replace(SOFT, wheel_damping=20.0)
    sim = OllieSim(damped, Ground(), SimConfig(control_dt=0.002, substeps=10))
    _board_at(sim, SOFT.ground_clearance + 0.05, 0.0, 0.0, 0.0)
    for _ in range(1500):  # 3 s
        sim.step(np.zeros(5))
    depth = -sim.wheel_heights()
    static = damped.board_mass * damped.gravity / (2 * damped.wheel_stiffness)
    assert depth == pytest.approx([static, static], rel=0.02)
    assert abs(sim.bodies["board"].velocity.y) < 1e-3


def test_a_spring_takes_no_impulse_at_the_tail_strike():
    q = np.array([0.0, 0.05, 0.35, 0.2, 1.0, 0.0, np.pi / 2, 0.0, 0.3, 0.0, 0.3])
    q[1] = SOFT.ground_clearance * np.cos(q[2]) - 0.01  # back wheel 1 cm into the ground
    heights = kin.evaluate(SOFT, q[None])["ground"][0, :3, 1]
    q[1] -= heights[2]  # tail exactly on the ground
    dq = np.zeros(11)
    dq[1], dq[2] = -1.0, -2.0
    rigid = model_impact(dataclasses.replace(SOFT, wheel_stiffness=0.0), q, dq, closed_tol=0.05)
    soft = model_impact(SOFT, q, dq, closed_tol=0.05)
    assert rigid.normal[0] > 0  # a rigid back wheel shares the strike
    assert soft.normal[0] == 0.0 and soft.normal[1] == 0.0
    assert soft.normal[2] > 0


@pytest.fixture(scope="module")
def soft_so():
    from trajopt.formulation.settings import ProblemSettings
    from trajopt.outputs.export import solution_reference
    from trajopt.solver.solve import solve_cold

    settings = ProblemSettings(manoeuvre="SO")
    result = solve_cold(SOFT, settings, printer=None)
    return result, solution_reference(SOFT, settings, result)


def test_soft_wheels_solve_obeys_the_law_and_starts_on_its_springs(soft_so):
    from trajopt.outputs.audit import audit

    result, ref = soft_so
    assert result.solved
    errors = audit(ref).errors
    assert errors["wheel_law"] < 1e-5 and errors["penetration"] < 1e-5, errors
    gaps = ref["contact_gap"][:, :2]
    assert (gaps.min(axis=0) < -1e-3).all()  # the wheels sink: the springs carry load
    # at rest on its springs: they carry the whole weight at the first node
    spring = wheel_spring_force(SOFT, -gaps[0], 0.0).sum()
    assert spring == pytest.approx(SOFT.total_mass * SOFT.gravity, rel=1e-6)
    # no impulse through a spring at the tail strike
    impulse = ref["impact_impulse"][0]
    assert np.abs(impulse[:2]).max() == 0.0 and impulse[2, 1] > 0
