"""An exact-friction stage that ends unsolved runs once more from the best
complementary, feasible iterate it passed (StagedSolve.restart_from_harvest):
the callback keeps that iterate for every exact-friction stage, and the
restart starts there, warm, without multipliers, once; should the restart
fail too, the stage is finished in the friction modes of the better of the
two runs' harvests (trajopt.solver.friction_modes)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from tests.helpers import bare_staged_solve_state, feed_iterate
from trajopt.formulation.settings import build_settings
from trajopt.solver import friction_modes
from trajopt.solver.nlp import Harvest, Progress
from trajopt.solver.solve import RESTART_MAX_ITER, StagedSolve, StageOutcome
from trajopt.solver.stages import COULOMB_STAGE, DEFAULT_STAGES, SCHEDULED_STAGES


class _ScriptedRun(StagedSolve):
    """A staged solve whose IPOPT runs are scripted; it records where each run starts."""

    def __init__(self, outcomes: list[StageOutcome], polish_harvest: bool = False):
        self.outcomes = list(outcomes)
        bare_staged_solve_state(self, build_settings("SO", {"polish_harvest": polish_harvest})[1])
        self.starts: list[tuple[float | None, bool, str | None]] = []
        self.multipliers: list[bool] = []  # whether each run starts with multipliers
        self.limits: list[int] = []  # each run's iteration limit

    def run_stage(self, index, stage, bounds=None, label=None):
        start = None if self.x0 is None else float(self.x0[0])
        self.starts.append((start, stage.warm_first, label))
        self.multipliers.append(self.lam_x is not None)
        self.limits.append(stage.max_iter)
        outcome = self.outcomes.pop(0)
        outcome.log["stage"] = label or f"stage {index + 1}"
        return outcome


def _outcome(x0: float, solved: bool, harvest: Harvest | None = None) -> StageOutcome:
    stats = {"success": solved, "return_status": "Maximum_Iterations_Exceeded"}
    return StageOutcome(np.array([x0]), None, None, stats, solved, {"scheduled": True}, harvest)


def _harvest(x0: float, iteration: int = 40) -> Harvest:
    return Harvest(np.array([x0]), x0, 0.0, 0.0, iteration)


def test_a_failed_exact_friction_stage_restarts_from_its_harvest():
    run = _ScriptedRun([_outcome(9.0, False, _harvest(1.5, 1855)), _outcome(1.4, True)])
    x, _, origin = run.run((COULOMB_STAGE,))
    assert origin == "scheduled" and x[0] == 1.4
    start, warm, label = run.starts[1]
    assert start == 1.5 and warm  # from the harvest, IPOPT's warm start
    assert run.limits == [COULOMB_STAGE.max_iter, RESTART_MAX_ITER] and RESTART_MAX_ITER < 2000
    assert "best complementary iterate (iteration 1855)" in label
    assert [entry["stage"] for entry in run.stage_log] == ["stage 1", label]


def test_the_restart_starts_without_the_failed_runs_multipliers():
    failed = _outcome(9.0, False, _harvest(1.5))
    failed.lam_x, failed.lam_g = np.array([3.0]), np.array([4.0])
    run = _ScriptedRun([failed, _outcome(1.4, True)])
    run.run((COULOMB_STAGE,))
    assert run.multipliers == [False, False]  # none at the first run; none at the restart
    solved = _outcome(1.0, True)
    solved.lam_x, solved.lam_g = np.array([1.0]), np.array([2.0])
    run = _ScriptedRun([solved, failed, _outcome(1.4, True)])
    run.run((COULOMB_STAGE, COULOMB_STAGE))
    # the second stage starts from the first's multipliers, its restart without them
    assert run.multipliers == [False, True, False]


@pytest.mark.parametrize(
    ("outcomes", "runs", "solved"),
    [
        ([_outcome(1.0, True, _harvest(0.5))], 1, True),  # solved: no restart
        ([_outcome(9.0, False)], 1, False),  # nothing complementary and feasible passed
        # the restart fails too, and so does the finish in its friction modes
        (
            [
                _outcome(9.0, False, _harvest(1.5)),
                _outcome(8.0, False, _harvest(1.2)),
                _outcome(7.0, False),
            ],
            3,
            False,
        ),
    ],
)
def test_a_stage_restarts_at_most_once_and_only_when_unsolved_with_a_harvest(
    outcomes, runs, solved, monkeypatch
):
    run = _ScriptedRun(outcomes)
    finishes = _script_the_finish(monkeypatch)
    run.run((COULOMB_STAGE,))
    assert len(run.starts) == runs
    assert (run.best is not None) == solved
    assert len(finishes) == max(runs - 2, 0)  # a finish only after a failed restart


def _script_the_finish(monkeypatch) -> list[float]:
    """Replace the finish in the friction modes (it needs a real NLP) by a
    scripted run from its harvest; returns the harvests' points it started from."""
    started: list[float] = []

    def finish(run, index, stage, harvest, source="its"):
        started.append(float(harvest.x[0]))
        run.x0, run.lam_x, run.lam_g = harvest.x, None, None
        outcome = run.run_stage(index, stage, label="finish in the friction modes")
        run.advance(stage, outcome)
        return outcome

    monkeypatch.setattr(friction_modes, "finish_in_friction_modes", finish)
    return started


@pytest.mark.parametrize(("restart_harvest", "start"), [(1.2, 1.2), (1.8, 1.5), (None, 1.5)])
def test_a_failed_restart_is_finished_in_the_modes_of_the_better_harvest(
    restart_harvest, start, monkeypatch
):
    """The finish starts from the better (lower objective) of the stage's and
    its restart's best complementary iterates; what it solves is the stage's result."""
    again = None if restart_harvest is None else _harvest(restart_harvest)
    run = _ScriptedRun(
        [_outcome(9.0, False, _harvest(1.5)), _outcome(8.0, False, again), _outcome(1.1, True)]
    )
    finishes = _script_the_finish(monkeypatch)
    x, _, origin = run.run((COULOMB_STAGE,))
    assert finishes == [start]
    assert origin == "scheduled" and x[0] == 1.1
    assert run.stage_log[-1]["stage"] == "finish in the friction modes"


def test_smooth_and_unscheduled_stages_are_not_restarted():
    smooth, unscheduled = SCHEDULED_STAGES[0], DEFAULT_STAGES[-2]
    assert smooth.friction_smoothing > 0 and not unscheduled.scheduled
    for stage in (smooth, unscheduled):
        run = _ScriptedRun([_outcome(9.0, False, _harvest(1.5)), _outcome(1.0, True)])
        run.run((stage,))
        assert len(run.starts) == 1


def test_which_stages_keep_their_best_iterate():
    plain, polishing = _ScriptedRun([]), _ScriptedRun([], polish_harvest=True)
    assert plain._harvests("coulomb") and polishing._harvests("coulomb")
    assert not plain._harvests("unscheduled") and polishing._harvests("unscheduled")
    assert not plain._harvests("smooth") and not polishing._harvests("smooth")


def _progress(harvest_jp: float | None) -> Progress:
    """J_P = x0 * x1 and g = x0 + x1 in [1, 2]; no abort threshold (an exact-friction stage's)."""
    x = ca.MX.sym("x", 2)
    jp = ca.Function("J_P", [x], [x[0] * x[1]])
    return Progress(
        "p", 2, 1, 0, jp, np.array([1.0]), np.array([2.0]), None, 50,
        harvest_jp=harvest_jp, harvest_violation=1e-6,
    )  # fmt: skip


def test_the_callback_harvests_without_an_abort_threshold():
    cb = _progress(1e-6)
    assert not np.isfinite(cb.abort_jp)
    feed_iterate(cb, [0.5, 0.4], 1.0)  # J_P 0.2: not complementary
    feed_iterate(cb, [0.0, 1.3], 2.0)  # complementary, feasible
    assert cb.harvest is not None and cb.harvest.iteration == 1 and not cb.aborted
    off = _progress(None)
    feed_iterate(off, [0.0, 1.3], 2.0)
    assert off.harvest is None and not off.seen_jp
