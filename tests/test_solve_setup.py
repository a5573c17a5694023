"""How a solve is set up: one NLP for every stage; the schedule of a seeded cold start."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from tests.helpers import ROLL_OFF
from trajopt.formulation.problem import transcribe
from trajopt.formulation.schedule import schedule_from_guess
from trajopt.formulation.settings import build_settings
from trajopt.solver import nlp as nlp_module
from trajopt.solver import solve as solve_module
from trajopt.solver.guess import initial_guess


def _toy() -> nlp_module.CompiledNLP:
    """Rosenbrock's function under a disc constraint, as a compiled problem."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    nlp = {"x": x, "p": p, "f": p * (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2,
           "g": x[0] ** 2 + x[1] ** 2}  # fmt: skip
    jp = ca.Function("J_P", [x], [x[0] * 0])
    function = ca.Function("nlp", [x, p], [nlp["f"], nlp["g"]])
    return nlp_module.CompiledNLP(None, nlp, function, jp)


def test_solvers_after_the_first_reuse_its_derivatives_and_agree():
    compiled = _toy()
    opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False}
    first = compiled.solver(opts)
    assert set(compiled.derivatives) == {"grad_f", "jac_g", "hess_lag"}
    cached = compiled.derivatives["hess_lag"]
    second = compiled.solver(opts)
    third = compiled.solver({**opts, "ipopt.tol": 1e-10})
    assert compiled.derivatives["hess_lag"] is cached
    kwargs = {"x0": [-1.2, 1.0], "lbg": 0.0, "ubg": 1.5, "p": 1.0}
    a, b, c = first(**kwargs), second(**kwargs), third(**kwargs)
    assert all(s.stats()["success"] for s in (first, second, third))
    # the later solvers see the NLP as one call of its function: the same iterates, bit for bit
    assert first.stats()["iter_count"] == second.stats()["iter_count"]
    np.testing.assert_array_equal(np.asarray(a["x"]), np.asarray(b["x"]))
    np.testing.assert_allclose(np.asarray(a["x"]), np.asarray(c["x"]), atol=1e-7)
    # the disc binds: the optimum is not Rosenbrock's (1, 1)
    assert abs(float(ca.sumsqr(c["x"])) - 1.5) < 1e-7


@pytest.mark.parametrize("manoeuvre", ["SO", "OU"])
def test_a_schedule_changes_bounds_only(manoeuvre):
    """Every stage shares one NLP: the scheduled variants differ from the full problem in bounds."""
    params, settings = build_settings(manoeuvre, {})
    full = transcribe(params, settings)
    expressions = nlp_module.compile_problem(full).function
    rng = np.random.default_rng(0)
    x, p = rng.uniform(0.1, 1.0, full.variables.size), [1.0, 0.05, 1.0, 1.0]
    schedule = schedule_from_guess(params, settings, initial_guess(params, settings))
    for coulomb in (False, True):
        mode = dataclasses.replace(schedule, coulomb=coulomb)
        variant = transcribe(params, settings, mode)
        bounds = nlp_module.scheduled_bounds(full, mode)
        same = nlp_module.compile_problem(variant).function
        for a, b in zip(expressions(x, p), same(x, p)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        # the schedule closes gaps (equality rows) and fixes the forces it switches off
        free = nlp_module.Bounds.of(full)
        assert np.sum(bounds.lbg == bounds.ubg) > np.sum(free.lbg == free.ubg)
        assert np.sum(bounds.lbx == bounds.ubx) > np.sum(free.lbx == free.ubx)
        smooth = full.constraints.slice_of("smooth_friction")
        assert np.all(bounds.ubg[smooth] == (np.inf if coulomb else 0.0))
    assert np.all(np.isinf(free.ubg[smooth])) and np.all(np.isinf(free.lbg[smooth]))


class _Failed:
    """What the fake solve returns: an attempt that did not solve."""

    solved = False
    objective = {"J_P": 1.0}
    stage_log: list = []


@pytest.fixture
def solve_calls(monkeypatch):
    """Replace ``solve`` with a failing fake; the list collects each call's arguments."""
    calls = []

    def fake_solve(params, settings, guess, printer, schedule_guess, stages):
        calls.append((settings.manoeuvre, guess, schedule_guess))
        return _Failed()

    monkeypatch.setattr(solve_module, "solve", fake_solve)
    return calls


def test_a_seeded_cold_start_takes_its_schedule_from_the_unperturbed_sketch(solve_calls):
    params, settings = build_settings("SO")
    solve_module.solve_cold(params, settings, seed=3, shifts=(0, -3), printer=None)
    assert len(solve_calls) == 2
    for (_, guess, schedule), shift in zip(solve_calls, (0, -3)):
        nominal = initial_guess(params, settings, shift=shift)
        np.testing.assert_array_equal(schedule["q"], nominal["q"])
        assert np.abs(guess["q"] - nominal["q"]).max() > 0.01  # the start is perturbed


def test_the_retry_ladder_skips_a_shift_that_leaves_the_sketch_unchanged(solve_calls):
    """The roll-off OD has no pop: a shifted peak gives the same sketch."""
    for manoeuvre, attempts in (("OD", 1), ("SO", 3)):
        params, settings = build_settings(manoeuvre, ROLL_OFF if manoeuvre == "OD" else {})
        solve_module.solve_cold(params, settings, seed=8, shifts=(0, -3, 3), printer=None)
        assert [call[0] for call in solve_calls].count(manoeuvre) == attempts


def test_a_failed_unscheduled_stage_with_nothing_solved_restarts_from_the_scheduled_end():
    """Not from its own (possibly diverged) point: the next stage's first iterate is
    where the scheduled stage ended."""
    # a 12-node SO with the back wheel closed to the strike, as the toy was set up
    toy = {"nodes": 12, "pop_node": 4, "peak_node": 7, "back_wheel_open_before_pop": 0}
    params, settings = build_settings("SO", toy)
    stages = (
        solve_module.Stage(True, 15, 1e-4, friction_smoothing=0.5),  # smooth: never "solved"
        solve_module.Stage(False, 4, 1e-8),  # runs out of iterations
        solve_module.Stage(False, 1, 1e-8),
    )
    lines: list[str] = []
    result = solve_module.solve(params, settings, stages=stages, printer=lines.append)
    log = result.stage_log
    assert [entry["iterations"] for entry in log[1:]] == [4, 1]
    assert log[0]["J_P"] != pytest.approx(log[1]["J_P"], rel=1e-3)  # the points differ
    first_iterate = next(line for line in lines if "stage 3" in line and "iter     0" in line)
    jp_start = float(first_iterate.split("J_P")[1].split()[0])
    assert jp_start == pytest.approx(log[0]["J_P"], rel=1e-2)


def test_accelerations_are_the_velocity_steps_the_pop_node_from_the_impact():
    """No acceleration variables: the pop node's step starts from the impact's velocity."""
    p, s = build_settings("SO", {})
    prob = transcribe(p, s)
    assert "acc" not in prob.variables and "acc_pop" not in prob.variables
    rng = np.random.default_rng(3)
    values = prob.variables.unpack(prob.variables.pack(initial_guess(p, s)))
    values["dq"] = rng.normal(size=values["dq"].shape)
    values["h"] = rng.uniform(0.8, 1.2, size=values["h"].shape)
    values["impact_dq"] = rng.normal(size=values["impact_dq"].shape)
    values = prob.variables.unpack(prob.variables.pack(values))  # within the bounds
    derived = prob.with_derived(values)
    acc = derived["acc"]
    dt = s.master_step * values["h"][0]
    k = s.pop_node
    expected = np.diff(values["dq"], axis=1) / dt / p.gravity
    others = [n for n in range(s.nodes - 1) if n != k]
    assert acc.shape == (11, s.nodes)
    assert acc[:, others] == pytest.approx(expected[:, others], rel=1e-12)
    after = values["impact_dq"][:, 0]
    assert derived["impact_dq"][:, 0] == pytest.approx(after)
    assert acc[:, k] == pytest.approx((values["dq"][:, k + 1] - after) / dt[k] / p.gravity)
    assert not np.allclose(acc[:, k], expected[:, k])  # the impact owns part of that step
    assert np.all(acc[:, -1] == 0.0)  # the static last node


def test_a_warm_start_puts_the_references_pop_and_peak_on_this_problems_nodes():
    from ollie_env.reference import ReferenceMotion
    from trajopt.solver.warm_start import guess_from_reference

    ref = ReferenceMotion.load("ollie_env/references/so.npz")
    p, s = build_settings("SO", {"nodes": 80})
    guess = guess_from_reference(ref, p, s)
    k_ref, peak_ref = ref.meta["settings"]["pop_node"], ref.meta["settings"]["peak_node"]
    # the board's pose at this problem's pop and peak nodes is the reference's there
    for mine, theirs in ((s.pop_node, k_ref), (s.peak_node, peak_ref)):
        assert guess["q"][:3, mine] == pytest.approx(ref["q"][theirs, :3], abs=1e-9)
    assert guess["q"][:, -1] == pytest.approx(ref["q"][-1])
    h = guess["h"][0]
    assert np.all((h >= s.step_factor_min) & (h <= s.step_factor_max))
    # before the pop the node counts agree: the reference's own step factors
    assert h[: s.pop_node] == pytest.approx(np.diff(ref["t"][: k_ref + 1]) / s.master_step)
