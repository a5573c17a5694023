"""`wheel_step_law`: a compliant wheel's force over a step, from its two ends or
along its path (a touch inside the step counts from where it happens)."""

from __future__ import annotations

import numpy as np
import pytest

from ollie_env import kinematics as kin
from ollie_env.model import (
    SkaterParams,
    mean_wheel_spring_force,
    path_mean_wheel_spring_force,
    wheel_spring_force,
)
from ollie_env.sim import OllieSim
from trajopt.formulation.settings import ProblemSettings
from trajopt.outputs.audit import _wheel_law_error

P = SkaterParams()
DT = 0.01  # s


def _split(height):
    """A node's height over the ground [m] as (depth, above), one of them 0."""
    return max(0.0, -height), max(0.0, height)


def _brute_mean(h0: float, h1: float) -> float:
    """The spring's mean force [N] along a straight path from h0 to h1, integrated finely."""
    ts = np.linspace(0.0, DT, 400_001)
    depth = np.maximum(0.0, -(h0 + (h1 - h0) * ts / DT))
    force = np.where(depth > 0, wheel_spring_force(P, depth, (h0 - h1) / DT), 0.0)
    return float(np.trapezoid(force, ts) / DT)


@pytest.mark.parametrize(
    "h0, h1",
    [(0.009, -0.007), (0.11, -0.012), (-0.005, 0.003), (-0.004, -0.006), (-0.004, -0.004)],
)
def test_the_path_law_is_the_springs_mean_along_a_straight_path(h0, h1):
    d0, a0 = _split(h0)
    d1, a1 = _split(h1)
    law = path_mean_wheel_spring_force(P, d0, d1, a0, a1, DT)
    assert law == pytest.approx(_brute_mean(h0, h1), rel=2e-4)


def test_the_laws_agree_where_the_wheel_is_down_at_both_ends_and_not_at_a_touch():
    d0, d1 = 0.004, 0.006
    ends = mean_wheel_spring_force(P, d0, d1, (d1 - d0) / DT)
    assert path_mean_wheel_spring_force(P, d0, d1, 0.0, 0.0, DT) == pytest.approx(ends, rel=1e-3)
    # a touch from 9 mm up: the ends' mean counts the whole step from the touch
    touch_ends = mean_wheel_spring_force(P, 0.0, 0.007, 0.7)
    touch_path = path_mean_wheel_spring_force(P, 0.0, 0.007, 0.009, 0.0, DT)
    assert touch_ends > 1.5 * touch_path > 0
    assert path_mean_wheel_spring_force(P, 0.0, 0.0, 0.01, 0.02, DT) == 0.0  # in flight


@pytest.mark.parametrize("gap, speed", [(0.008, 1.5), (0.012, 2.0)])
def test_a_landing_steps_impulse_in_the_simulator_is_nearer_the_path_law(gap, speed):
    """A bare board (the rider parked far off) falls onto its wheels within one step."""
    sim = OllieSim(P)
    q = np.array([0.225, P.ground_clearance + gap, 0.0, 20.0, 5.0, 0.0, np.pi / 2, 0, 0.3, 0, 0.3])
    dq = np.zeros(11)
    dq[1] = -speed
    k = kin.evaluate(P, q[None], dq[None])
    sim.set_body_state(k["pos"][0], k["ang"][0], k["vel"][0], k["omega"][0])
    board = sim.bodies["board"]
    h0, v0 = sim.wheel_heights().copy(), board.velocity.y
    sim.step(np.zeros(5), DT)
    h1 = sim.wheel_heights().copy()
    assert (h0 > 0).all() and (h1 < 0).all()  # it touched inside the step
    spring = board.mass * ((board.velocity.y - v0) / DT + P.gravity)  # both wheels [N]
    d0, d1 = np.maximum(0, -h0), np.maximum(0, -h1)
    path = path_mean_wheel_spring_force(P, d0, d1, np.maximum(0, h0), 0.0, DT).sum()
    ends = mean_wheel_spring_force(P, d0, d1, (d1 - d0) / DT).sum()
    assert abs(spring - path) < 0.5 * abs(spring - ends)
    assert ends > spring  # the ends' mean overstates a landing step's impulse


def test_the_audit_checks_a_files_forces_against_its_own_law():
    heights = np.array([[0.02, 0.03], [0.009, 0.012], [-0.007, -0.004], [-0.006, -0.005]])
    t = np.arange(len(heights)) * DT
    depth, above = np.maximum(-heights, 0), np.maximum(heights, 0)
    nxt = np.vstack([depth[1:], depth[-1:]]), np.vstack([above[1:], above[-1:]])
    path = path_mean_wheel_spring_force(P, depth, nxt[0], above, nxt[1], DT)
    ends = mean_wheel_spring_force(P, depth, nxt[0], (nxt[0] - depth) / DT)
    assert _wheel_law_error(P, path, heights, t, "path") < 1e-12
    assert _wheel_law_error(P, ends, heights, t, "ends") < 1e-12
    assert _wheel_law_error(P, ends, heights, t, "path") > 0.1  # BW, at the touch


def test_an_unknown_law_is_refused():
    with pytest.raises(ValueError, match="wheel_step_law must be one of"):
        ProblemSettings(wheel_step_law="implicit")


def test_the_landing_step_benchmark_finds_the_touch_inside_the_step(tmp_path):
    import importlib.util
    import sys
    from pathlib import Path

    from ollie_env.metrics import wheel_gaps
    from ollie_env.reference import ReferenceMotion, shipped_reference_path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "landing_step.py"
    spec = importlib.util.spec_from_file_location("landing_step_bench", path)
    bench = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = bench  # its dataclass looks its module up
    spec.loader.exec_module(bench)
    ref = ReferenceMotion.load(shipped_reference_path("SO"))
    (k,) = bench.landing_nodes(ref)  # SO's wheels land within one step
    gaps = wheel_gaps(ref)
    assert (gaps[k] > 0).all() and (gaps[k + 1] < 0).all()
    step = bench.landing_step(ref, k)
    wheels = [step.touch_ms[w] for w in bench.WHEELS]
    assert all(0 < t < step.step_ms for t in wheels)  # they touch inside the step
    # the file's rule counts the whole step: more than the mean along the path
    assert all(f > g > 0 for f, g in zip(step.file_force, step.path_force))
    out = tmp_path / "landing.md"
    assert bench.main([str(shipped_reference_path("SO")), "--out", str(out)]) == 0
    assert f"| {k} (" in out.read_text()
    assert bench.main([str(tmp_path / "missing.npz")]) == 2
