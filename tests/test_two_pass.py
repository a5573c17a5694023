"""The schedule readings of a warm start, and the two-pass solve
(trajopt.outputs.two_pass): the second pass is kept only when it solves, and
its feet press or keep clear."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ollie_env.metrics import contact_loads
from trajopt.formulation.schedule import SOLUTION_LOADS, schedule_from_guess
from trajopt.formulation.settings import build_settings
from trajopt.outputs import two_pass
from trajopt.outputs.export import solution_reference
from trajopt.solver.guess import initial_guess
from trajopt.solver.solve import resume, solve_cold
from trajopt.solver.stages import (
    DEFAULT_STAGES,
    SCHEDULED_STAGES,
    UNSCHEDULED_STAGES,
    stage_mode,
)


def _guess_with_loads(manoeuvre: str, **overrides):
    params, settings = build_settings(manoeuvre, overrides)
    guess = initial_guess(params, settings)
    loads = np.zeros((4, settings.nodes))
    return params, settings, guess, loads


def test_a_grazing_wheel_is_closed_by_its_gap_and_open_by_its_load():
    params, settings, guess, loads = _guess_with_loads("SO")
    by_gap = schedule_from_guess(params, settings, guess)
    assert by_gap.wheels[:, :5].all()  # the sketch stands on its wheels
    loads[:, :] = 500.0
    loads[1, 2] = 0.2  # the front wheel touches at node 3 with no load
    guess[SOLUTION_LOADS] = loads
    by_load = schedule_from_guess(params, settings, guess, "wheel loads")
    assert not by_load.wheels[1, 2] and by_load.wheels[1, 1] and by_load.wheels[0, 2]
    # the feet keep the sketch's pattern under "wheel loads"
    np.testing.assert_array_equal(by_load.feet, by_gap.feet)


def test_feet_read_off_their_loads_must_reach_the_touch_load_under_clearance():
    params, settings, guess, loads = _guess_with_loads(
        "SO", foot_clearance=0.005, foot_touch_load=30.0, front_foot_open_at_pop=2
    )
    loads[2:, :] = 10.0  # both feet rest with 10 N
    loads[3, 7] = 50.0
    guess[SOLUTION_LOADS] = loads
    schedule = schedule_from_guess(params, settings, guess, "loads")
    assert schedule.feet[1, 7] and schedule.feet.sum() == 1  # 10 N < the 30 N touch load
    plain = dataclasses.replace(settings, foot_clearance=None)
    closed = schedule_from_guess(params, plain, guess, "loads").feet  # 10 N >= 1 N
    opened = slice(settings.pop_node - 2, settings.pop_node + 2)  # front_foot_open_at_pop
    assert settings.front_foot_open_at_pop == 2 and not closed[1, opened].any()
    closed[1, opened] = True
    assert closed.all()


def test_under_clearance_one_light_node_between_loaded_ones_is_no_lift():
    params, settings, guess, loads = _guess_with_loads(
        "OD", foot_clearance=0.005, foot_touch_load=60.0, front_foot_open_at_pop=0
    )
    loads[2:, :] = 400.0
    loads[3, 45] = 55.0  # one node under the touch load: the foot stays on the deck
    loads[3, 50:52] = 0.0  # two open nodes: a lift, kept
    loads[2, 0] = loads[2, -1] = 0.0  # open at either end: nothing to close between
    guess[SOLUTION_LOADS] = loads
    feet = schedule_from_guess(params, settings, guess, "loads").feet
    assert feet[1, 44:47].all()
    assert not feet[1, 50:52].any() and feet[1, 49] and feet[1, 52]
    assert not feet[0, 0] and not feet[0, -1] and feet[0, 1:-1].all()
    # without the clearance an open foot may rest on the deck: the reading stands
    plain = dataclasses.replace(settings, foot_clearance=None)
    loads[3, 45] = 0.5  # under LOAD_MIN
    assert not schedule_from_guess(params, plain, guess, "loads").feet[1, 45]


def test_a_load_reading_needs_a_solution_and_a_known_name():
    params, settings, guess, _ = _guess_with_loads("OD")
    with pytest.raises(ValueError, match="from a solution"):
        schedule_from_guess(params, settings, guess, "loads")
    with pytest.raises(ValueError, match="schedule reading"):
        schedule_from_guess(params, settings, guess, "forces")


@pytest.fixture(scope="module")
def first_pass():
    # SO's first pass rests its back foot on the deck unloaded after the pop
    params, settings = build_settings("SO", {"polish_foot_clearance": 0.005})
    result = solve_cold(params, settings, printer=None)
    assert result.solved
    return params, settings, result


def test_the_second_pass_keeps_every_foot_pressing_or_clear(first_pass):
    params, settings, first = first_pass
    stages = len(first.stage_log)
    second = two_pass.second_pass(params, settings, first, printer=None)
    assert second is not first and second.solved
    polished = second.problem.settings
    assert polished.foot_clearance == 0.005 and settings.foot_clearance is None
    passes = [entry["pass"] for entry in second.stage_log]
    assert passes.count(1) == stages and 2 in passes
    assert second.wall_time > first.wall_time
    assert not _press_or_clear(solution_reference(params, settings, first), polished).all()
    assert _press_or_clear(solution_reference(params, polished, second), polished).all()


def _press_or_clear(ref, settings) -> np.ndarray:
    """(N-1, 2): each foot carries the touch load over a step or ends it clear."""
    feet = [ref.contact("back_foot"), ref.contact("front_foot")]
    load = contact_loads(ref)[:, feet]
    gap_next = ref["contact_gap"][1:, feet]
    return (load[:-1] >= settings.foot_touch_load - 0.5) | (
        gap_next >= settings.foot_clearance - 1e-5
    )


def test_a_second_pass_that_does_not_solve_leaves_the_first(first_pass, monkeypatch):
    params, settings, first = first_pass
    readings = []

    def unsolved(params, settings, reference, printer=None, schedule_reading="gaps", stages=None):
        readings.append(schedule_reading)
        return dataclasses.replace(first, success=False, stage_log=[{"stage": "x"}])

    monkeypatch.setattr(two_pass, "solve_warm", unsolved)
    kept = two_pass.second_pass(params, settings, dataclasses.replace(first), printer=None)
    # every reading tried in turn, but one that schedules the contacts of one
    # already tried (which readings coincide depends on the first pass's
    # solution, and so on the machine's round-off)
    first_ref = solution_reference(params, settings, first)
    distinct = list(two_pass.distinct_readings(params, settings, first_ref))
    assert readings == distinct and readings[0] == "loads" and len(readings) >= 2
    assert kept.solved and kept.problem.settings.foot_clearance is None
    assert kept.contact_sequence == first.contact_sequence
    assert [e.get("pass") for e in kept.stage_log].count(2) == len(distinct)


def test_the_first_reading_is_the_settings_and_a_solved_one_ends_the_search(
    first_pass, monkeypatch
):
    params, settings, first = first_pass
    loads_first = dataclasses.replace(settings, polish_first_reading="loads")
    assert two_pass.reading_order(loads_first) == ("loads", "gaps", "wheel loads")
    gaps_first = dataclasses.replace(settings, polish_first_reading="gaps")
    assert two_pass.reading_order(gaps_first) == ("gaps", "wheel loads", "loads")
    assert settings.polish_first_reading == "loads"  # the default since 2026-12-24
    readings = []

    def solved_under_gaps(
        params, settings, reference, printer=None, schedule_reading="gaps", stages=None
    ):
        readings.append(schedule_reading)
        solved = schedule_reading == "gaps"
        return dataclasses.replace(first, success=solved, stage_log=[{"stage": "x"}])

    monkeypatch.setattr(two_pass, "solve_warm", solved_under_gaps)
    second = two_pass.second_pass(params, loads_first, dataclasses.replace(first), printer=None)
    assert readings == ["loads", "gaps"] and second.solved
    assert [e.get("schedule_reading") for e in second.stage_log if e.get("pass") == 2] == [
        "loads",
        "gaps",
    ]
    with pytest.raises(ValueError, match="polish_first_reading must be one of"):
        build_settings("SO", {"polish_first_reading": "forces"})


def test_the_second_pass_skips_the_smooth_stages_only_when_asked(first_pass, monkeypatch):
    params, settings, first = first_pass
    given = []

    def record(params, settings, reference, printer=None, schedule_reading="gaps", stages=None):
        given.append(stages)
        return dataclasses.replace(first, stage_log=[{"stage": "x"}])

    monkeypatch.setattr(two_pass, "solve_warm", record)
    two_pass.second_pass(params, settings, dataclasses.replace(first), printer=None)
    straight = dataclasses.replace(settings, polish_smooth=False)
    two_pass.second_pass(params, straight, dataclasses.replace(first), printer=None)
    assert given[0] == DEFAULT_STAGES
    assert [stage_mode(stage) for stage in given[1]] == ["coulomb", "unscheduled", "unscheduled"]
    # the exact-friction stage starts from a solution: IPOPT warm-started there
    assert given[1][0].warm_first and not any(stage.warm_first for stage in DEFAULT_STAGES)
    assert given[1][1:] == UNSCHEDULED_STAGES


def test_a_reading_that_schedules_contacts_already_tried_is_skipped(first_pass, monkeypatch):
    params, settings, first = first_pass
    base = schedule_from_guess(params, settings, initial_guess(params, settings))
    other = dataclasses.replace(base, feet=~base.feet)
    by_reading = {"gaps": base, "wheel loads": dataclasses.replace(base), "loads": other}
    monkeypatch.setattr(two_pass, "schedule_from_guess", lambda p, s, g, r: by_reading[r])
    tried, printed = [], []

    def unsolved(params, settings, reference, printer=None, schedule_reading="gaps", stages=None):
        tried.append(schedule_reading)
        return dataclasses.replace(first, success=False, stage_log=[{"stage": "x"}])

    monkeypatch.setattr(two_pass, "solve_warm", unsolved)
    gaps_first = dataclasses.replace(settings, polish_first_reading="gaps")
    kept = two_pass.second_pass(params, gaps_first, dataclasses.replace(first), printed.append)
    assert tried == ["gaps", "loads"]  # "wheel loads" reads the contacts of "gaps"
    assert any("wheel loads give the contacts already tried" in line for line in printed)
    assert kept.solved and kept.problem.settings.foot_clearance is None


def test_schedules_are_the_same_only_node_for_node():
    params, settings = build_settings("OU", {})
    base = schedule_from_guess(params, settings, initial_guess(params, settings))
    assert base.same_as(dataclasses.replace(base, wheels=base.wheels.copy()))
    flipped = base.wheels.copy()
    flipped[0, 30] = not flipped[0, 30]
    assert not base.same_as(dataclasses.replace(base, wheels=flipped))
    assert not base.same_as(dataclasses.replace(base, coulomb=not base.coulomb))
    either = np.zeros_like(base.ahead) if base.either_side is None else None
    assert not base.same_as(dataclasses.replace(base, either_side=either))


def test_one_pass_when_the_setting_is_off(first_pass):
    params, settings, first = first_pass
    off = dataclasses.replace(settings, polish_foot_clearance=None)
    assert two_pass.second_pass(params, off, first, printer=None) is first


def test_a_first_pass_cut_short_and_resumed_is_the_full_first_pass(first_pass):
    params, settings, full = first_pass
    # its unscheduled stages ran (the second is skipped when the first solves,
    # which depends on the machine's round-off)
    ran = [entry["scheduled"] for entry in full.stage_log]
    assert ran[: len(SCHEDULED_STAGES)] == [True] * len(SCHEDULED_STAGES) and not all(ran)
    cut = solve_cold(params, settings, printer=None, stages=SCHEDULED_STAGES)
    assert [e["scheduled"] for e in cut.stage_log] == [True] * len(SCHEDULED_STAGES)
    assert cut.contact_sequence == "from the sketch (scheduled stages only)"
    resumed = resume(cut, UNSCHEDULED_STAGES)
    # the same stages, labels and iterations as one call with every stage
    keys = ("stage", "iterations", "status", "attempt")
    assert [[e[k] for k in keys] for e in resumed.stage_log] == [
        [e[k] for k in keys] for e in full.stage_log
    ]
    assert resumed.iterations == full.iterations
    assert resumed.contact_sequence == full.contact_sequence
    for name, value in full.values.items():
        np.testing.assert_array_equal(resumed.values[name], value, err_msg=name)
    assert resumed.wall_time > cut.wall_time


@pytest.mark.parametrize("outcome", ["not solved", "the schedule kept"])
@pytest.mark.parametrize("first_pass_after", ["optimised", "unchanged"])
def test_a_second_pass_that_fails_or_keeps_the_schedule_resumes_the_first(
    first_pass, monkeypatch, outcome, first_pass_after
):
    params, settings, solved_first = first_pass
    first = dataclasses.replace(solved_first, stage_log=[{"stage": "1", "attempt": 1}])
    kept = dataclasses.replace(
        first, contact_sequence="from the sketch; kept", stage_log=[{"pass": 2}], wall_time=1e3
    )
    optimised = dataclasses.replace(first, contact_sequence="optimised")
    sequence = "optimised" if first_pass_after == "optimised" else "from the sketch (...)"
    resumed = dataclasses.replace(first, contact_sequence=sequence, stage_log=[{"r": 1}])
    calls, resumes = [], []

    def second(params, settings, result, printer=None):
        calls.append(result)
        if len(calls) > 1:
            return optimised
        return first if outcome == "not solved" else kept

    def resume(result, stages):
        resumes.append((result, stages))
        return resumed

    monkeypatch.setattr(two_pass, "second_pass", second)
    monkeypatch.setattr(two_pass, "resume", resume)
    out = two_pass.both_passes(params, settings, first, printer=None)
    assert resumes == [(first, UNSCHEDULED_STAGES)] and out.staged is None
    if outcome == "the schedule kept":  # the abandoned second pass is not lost
        assert first.stage_log == [{"pass": 2}] and first.wall_time == 1e3
    if first_pass_after == "optimised":  # the second pass again, from there
        assert out is optimised and calls[1] is resumed
    elif outcome == "not solved":  # it would not solve again: the first pass stands
        assert out is resumed and len(calls) == 1
    else:  # it would start where it did: its result stands, with the whole log
        assert out is kept and len(calls) == 1
        assert out.contact_sequence == "from the sketch (...); kept by the second pass"
        assert out.stage_log == [{"r": 1}]


def test_an_optimised_second_pass_stands_and_one_pass_runs_every_stage(first_pass, monkeypatch):
    params, settings, first = first_pass
    optimised = dataclasses.replace(first, contact_sequence="optimised")
    resumes = []
    monkeypatch.setattr(two_pass, "resume", lambda result, stages: resumes.append(result))
    monkeypatch.setattr(two_pass, "second_pass", lambda p, s, r, printer=None: optimised)
    assert two_pass.both_passes(params, settings, first, printer=None) is optimised
    # without a second pass the first pass runs every stage, and nothing resumes
    off = dataclasses.replace(settings, polish_foot_clearance=None)
    assert two_pass.first_pass_stages(off) is DEFAULT_STAGES
    monkeypatch.setattr(two_pass, "second_pass", lambda p, s, result, printer=None: result)
    alone = dataclasses.replace(first)
    assert two_pass.both_passes(params, off, alone, printer=None) is alone
    assert not resumes


def test_a_warm_first_stage_starts_ipopt_warm_even_as_the_first(monkeypatch):
    from trajopt.solver import solve as solve_module
    from trajopt.solver.stages import COULOMB_FIRST_STAGES, COULOMB_STAGE

    params, settings = build_settings("SO", {})
    guess = initial_guess(params, settings)
    run = solve_module.StagedSolve(params, settings, guess, guess, None, 0)
    seen = []

    class Stop(Exception):
        pass

    def record(stage, warm):
        seen.append(warm)
        raise Stop  # the options are all this test needs, not the solve

    monkeypatch.setattr(solve_module, "ipopt_options", record)
    for stage in (COULOMB_FIRST_STAGES[0], COULOMB_STAGE):
        with pytest.raises(Stop):
            run.run_stage(0, stage)
    assert seen == [True, False]


def test_each_stage_logs_its_own_function_evaluation_time():
    # the benchmark sums these over both passes' stages (result.timing is the last pass's)
    from trajopt.solver import solve as solve_module
    from trajopt.solver.stages import Stage

    params, settings = build_settings("SO", {})
    guess = initial_guess(params, settings)
    stage = Stage(**{**DEFAULT_STAGES[0].__dict__, "max_iter": 5})
    log = solve_module.StagedSolve(params, settings, guess, guess, None, 0).run_stage(0, stage).log
    assert 0.0 < log["function_eval_time"] < log["wall_time"]
