"""The polish of an unscheduled stage that diverged: the best complementary,
feasible iterate it passed (trajopt.solver.nlp.Progress) is solved again under
its own contacts (trajopt.solver.solve.StagedSolve.polish), and the result
names where its contact sequence came from (trajopt.solver.result)."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from tests.helpers import bare_staged_solve_state, feed_iterate
from trajopt.formulation.settings import build_settings
from trajopt.solver import solve as solve_module
from trajopt.solver.nlp import Harvest, Progress
from trajopt.solver.result import POLISHED, is_optimised, sequence_label
from trajopt.solver.solve import StagedSolve, StageOutcome
from trajopt.solver.stages import COULOMB_STAGE, UNSCHEDULED_STAGES


def _progress(merit: ca.Function | None = None) -> Progress:
    """A callback on a 2-variable, 1-constraint problem; J_P = x0 * x1, g = x0 + x1 in [1, 2]."""
    x = ca.MX.sym("x", 2)
    jp = ca.Function("J_P", [x], [x[0] * x[1]])
    return Progress(
        "p", 2, 1, 0, jp, np.array([1.0]), np.array([2.0]), None, 50,
        abort_jp=1.0, harvest_jp=1e-6, harvest_violation=1e-6, merit=merit,
    )  # fmt: skip


def test_the_harvest_is_the_best_complementary_feasible_iterate():
    cb = _progress()
    feed_iterate(cb, [1.5, 0.0], 3.0)  # complementary, feasible
    feed_iterate(cb, [0.5, 0.4], 1.0)  # lower objective, but J_P = 0.2
    feed_iterate(cb, [0.5, 0.0], 0.5)  # complementary, but g = 0.5 < 1: infeasible
    feed_iterate(cb, [0.0, 1.2], 2.0)  # complementary, feasible, the best
    feed_iterate(cb, [0.0, 1.9], 2.5)  # admissible but worse
    assert cb.harvest is not None
    np.testing.assert_array_equal(cb.harvest.x, [0.0, 1.2])
    assert cb.harvest.objective == 2.0 and cb.harvest.iteration == 3
    assert cb.harvest.jp == 0.0 and cb.harvest.violation == 0.0


def test_the_harvest_is_ranked_by_the_merit_and_empty_when_nothing_qualifies():
    x = ca.MX.sym("x", 2)
    cb = _progress(merit=ca.Function("merit", [x], [-x[1]]))  # the larger x1, the better
    feed_iterate(cb, [0.0, 1.2], 0.0)
    feed_iterate(cb, [0.0, 1.9], 9.0)  # worse objective, better merit
    np.testing.assert_array_equal(cb.harvest.x, [0.0, 1.9])
    nothing = _progress()
    feed_iterate(nothing, [0.6, 0.6], 0.0)
    assert nothing.harvest is None


def test_the_sequence_names_its_origin():
    assert sequence_label("unscheduled", [], False) == "optimised"
    assert sequence_label("polished", [], False) == POLISHED
    assert is_optimised(POLISHED) and is_optimised("optimised")
    log = [{"scheduled": True}, {"scheduled": False}]
    assert sequence_label("scheduled", log, True).startswith("from the warm start (unscheduled")
    assert sequence_label("scheduled", log[:1], False) == "from the sketch (scheduled stages only)"
    assert not is_optimised(sequence_label("scheduled", log, False))
    with pytest.raises(ValueError, match="origin"):
        sequence_label("sketch", [], False)


class _FakeRun(StagedSolve):
    """A staged solve whose IPOPT runs are scripted: no NLP, the merit is x[0].

    Its ``polish`` is the real one; only the schedule's bounds and the runs are faked.
    """

    def __init__(
        self, outcomes: list[StageOutcome], polish_outcome: StageOutcome, harvest: bool = True
    ):
        self.outcomes, self.polish_outcome = list(outcomes), polish_outcome
        bare_staged_solve_state(self, build_settings("SO", {"polish_harvest": harvest})[1])
        self.polished_from: list[np.ndarray] = []

    def run_stage(self, index, stage, bounds=None, label=None):
        if bounds == "polish bounds":
            assert stage is COULOMB_STAGE and "polish" in label
            self.polished_from.append(self.x0)
            return dataclasses.replace(self.polish_outcome, log={"stage": label})
        return self.outcomes.pop(0)

    def _polish_bounds(self, x):
        return "polish bounds"

    def _merit(self, x):
        return float(x[0])


def _outcome(
    x0: float, solved: bool, harvest: Harvest | None = None, scheduled: bool = False
) -> StageOutcome:
    x, log = np.array([x0]), {"scheduled": scheduled}
    return StageOutcome(x, None, None, {"success": solved}, solved, log, harvest)


def _harvest(objective: float, iteration: int = 3) -> Harvest:
    return Harvest(np.array([objective]), objective, 0.0, 0.0, iteration)


def _one_unscheduled(
    unscheduled: StageOutcome, polish: StageOutcome
) -> tuple[_FakeRun, float, str]:
    """A solved scheduled stage at merit 1, then one unscheduled stage."""
    run = _FakeRun([_outcome(1.0, True, scheduled=True), unscheduled], polish_outcome=polish)
    x, _, origin = run.run((COULOMB_STAGE, UNSCHEDULED_STAGES[0]))
    return run, float(x[0]), origin


def test_a_failed_unscheduled_stage_with_a_better_harvest_is_polished():
    run, x, origin = _one_unscheduled(_outcome(9.0, False, _harvest(0.5, 7)), _outcome(0.4, True))
    assert origin == "polished" and x == 0.4
    assert [x[0] for x in run.polished_from] == [0.5]  # started from the harvest
    assert run.stage_log[-1]["polish"] and run.stage_log[-1]["harvest_iteration"] == 7


@pytest.mark.parametrize(
    ("harvest_objective", "polish_solves", "polish_x", "origin", "x_best"),
    [
        (1.5, True, 0.4, "scheduled", 1.0),  # the harvest is worse than the solved point
        (0.5, False, 0.4, "scheduled", 1.0),  # the polish does not solve
        (0.5, True, 1.2, "scheduled", 1.0),  # it solves, but no better
    ],
)
def test_a_polish_stands_only_when_it_solves_and_beats_the_best(
    harvest_objective, polish_solves, polish_x, origin, x_best
):
    _, x, got = _one_unscheduled(
        _outcome(9.0, False, _harvest(harvest_objective)), _outcome(polish_x, polish_solves)
    )
    assert got == origin and x == x_best


def test_a_converged_unscheduled_stage_is_not_polished():
    run, x, origin = _one_unscheduled(_outcome(0.8, True, _harvest(0.1)), _outcome(0.05, True))
    assert origin == "unscheduled" and x == 0.8 and run.polished_from == []


def test_the_polish_is_a_coulomb_stage_of_the_solve():
    assert COULOMB_STAGE.scheduled and COULOMB_STAGE.friction_smoothing == 0
    assert COULOMB_STAGE in solve_module.DEFAULT_STAGES


def test_the_polish_is_a_last_resort_of_the_best_harvest():
    # two unscheduled stages fail: the better of their harvests is polished, once
    run = _FakeRun(
        [_outcome(1.0, True, scheduled=True), _outcome(9, False, _harvest(0.7, 11)),
         _outcome(9, False, _harvest(0.6, 22))],
        polish_outcome=_outcome(0.5, True),
    )  # fmt: skip
    x, _, origin = run.run((COULOMB_STAGE, *UNSCHEDULED_STAGES))
    assert origin == "polished" and x[0] == 0.5
    assert [x[0] for x in run.polished_from] == [0.6]
    assert run.stage_log[-1]["harvest_iteration"] == 22
    # a later unscheduled stage that solves keeps its point: no polish
    run = _FakeRun(
        [_outcome(1.0, True, scheduled=True), _outcome(9, False, _harvest(0.2)),
         _outcome(0.9, True)],
        polish_outcome=_outcome(0.1, True),
    )  # fmt: skip
    x, _, origin = run.run((COULOMB_STAGE, *UNSCHEDULED_STAGES))
    assert origin == "unscheduled" and x[0] == 0.9 and run.polished_from == []


def test_without_the_setting_nothing_is_polished():
    run = _FakeRun(
        [_outcome(1.0, True, scheduled=True), _outcome(9, False, _harvest(0.2))],
        polish_outcome=_outcome(0.1, True),
        harvest=False,
    )
    x, _, origin = run.run((COULOMB_STAGE, UNSCHEDULED_STAGES[0]))
    assert origin == "scheduled" and x[0] == 1.0 and run.polished_from == []
    assert build_settings("SO", {})[1].polish_harvest is False
