"""Solve an ollie NLP with IPOPT (MUMPS): the stages in turn, from a cold or
a warm start.

:class:`StagedSolve` runs :data:`~trajopt.solver.stages.DEFAULT_STAGES` (or any
sequence of :class:`~trajopt.solver.stages.Stage`) on one compiled NLP
(:mod:`trajopt.solver.nlp`): each stage gives a :class:`StageOutcome`, and one
rule (:meth:`StagedSolve.advance`) says where the next stage starts from.
:func:`solve` is one staged solve, :func:`solve_cold` adds the retry ladder.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from ollie_env.model import SkaterParams
from trajopt.formulation.problem import transcribe
from trajopt.formulation.schedule import SOLUTION_LOADS, ContactSchedule, schedule_from_guess
from trajopt.formulation.settings import ProblemSettings
from trajopt.solver.friction_modes import rescue_exact_friction
from trajopt.solver.grid import snap, start_grid_bits
from trajopt.solver.guess import initial_guess
from trajopt.solver.interrupt import STOP
from trajopt.solver.nlp import (
    Bounds,
    Harvest,
    Progress,
    StageOutcome,
    compile_problem,
    resplit,
    scheduled_bounds,
)
from trajopt.solver.result import SolveResult, result_of, sequence_label
from trajopt.solver.stages import (
    COMPLEMENTARITY_TOL,
    CONSTRAINT_TOL,
    COULOMB_STAGE,
    DEFAULT_STAGES,
    Stage,
    ipopt_options,
    stage_label,
    stage_mode,
    worth_retrying,
)

__all__ = [
    "DEFAULT_STAGES",
    "SolveResult",
    "Stage",
    "StagedSolve",
    "solve",
    "solve_cold",
    "solve_warm",
]


RESTART_MAX_ITER = 500  #: iteration limit of restart_from_harvest (docs/formulation.md)


class StagedSolve:
    """One solve's stages on one compiled NLP, and the state between them.

    ``x0``, ``lam_x``, ``lam_g`` and ``previous`` (the last stage's mode) are
    where the next stage starts; ``best`` is the last solved point (with its
    stats and whether an unscheduled stage solved it); ``scheduled_end`` is
    where the scheduled stages ended.
    """

    def __init__(
        self,
        params: SkaterParams,
        settings: ProblemSettings,
        guess: dict[str, np.ndarray],
        schedule_guess: dict[str, np.ndarray],
        printer: Callable[[str], None] | None,
        progress_every: int,
        schedule_reading: str = "gaps",
    ):
        self.params, self.settings = params, settings
        self.schedule_guess, self.schedule_reading = schedule_guess, schedule_reading
        self.printer, self.progress_every = printer, progress_every
        self.full = compile_problem(transcribe(params, settings))
        STOP.check("setup (building the NLP)")
        # the stages' variants by mode ("unscheduled", "smooth", "coulomb"): bounds only
        self.bounds = {"unscheduled": Bounds.of(self.full.prob)}
        self.schedule: ContactSchedule | None = None  # read off schedule_guess once
        self.x0 = self.full.prob.variables.pack(guess)
        self.lam_x = self.lam_g = None
        self.previous: str | None = None
        #: the best solved point, its stats and its origin (trajopt.solver.result.ORIGINS)
        self.best: tuple[np.ndarray, dict, str] | None = None
        self.scheduled_end: np.ndarray | None = None
        self.stage_log: list[dict] = []
        self.last_stats: dict = {}
        self.stages_run = 0  # how many stages, over every call of run
        self.iterations = 0
        self.timing: dict[str, float] = {}

    def bounds_for(self, stage: Stage) -> Bounds:
        """The bounds of the variant ``stage`` solves (built once per mode)."""
        mode = stage_mode(stage)
        if mode not in self.bounds:
            if self.schedule is None:
                self.schedule = schedule_from_guess(
                    self.params, self.settings, self.schedule_guess, self.schedule_reading
                )
            variant = dataclasses.replace(self.schedule, coulomb=mode == "coulomb")
            self.bounds[mode] = scheduled_bounds(self.full.prob, variant)
        return self.bounds[mode]

    def run_stage(
        self, index: int, stage: Stage, bounds: Bounds | None = None, label: str | None = None
    ) -> StageOutcome:
        """Run IPOPT for one stage from the current start point (``bounds``:
        the variant's, by default :meth:`bounds_for` the stage's)."""
        full, mode = self.full, stage_mode(stage)
        b = bounds if bounds is not None else self.bounds_for(stage)
        opts = ipopt_options(stage, warm=index > 0 or stage.warm_first)
        label = label or stage_label(index, stage)
        STOP.check(f"{label}, before it started")
        # every stage has the callback: it also ends IPOPT when a stop is asked for
        callback = Progress(
            "progress",
            self.x0.size,
            b.lbg.size,
            0,
            full.jp,
            b.lbg,
            b.ubg,
            self.printer,
            self.progress_every,
            stage.abort_jp,
            # iterates are harvested for a restart (exact friction) or a
            # polish (unscheduled, under settings.polish_harvest)
            harvest_jp=COMPLEMENTARITY_TOL if self._harvests(mode) else None,
            harvest_violation=CONSTRAINT_TOL,
            merit=full.merit,
        )
        callback.label = label
        opts["iteration_callback"] = callback
        solver = STOP.wait_for(lambda: full.solver(opts), f"{label}, building its solver")
        # on the start grid (off by default) every number IPOPT sees is the
        # same on every machine (trajopt.solver.grid)
        bits = start_grid_bits()
        lbx, ubx = snap(b.lbx, bits), snap(b.ubx, bits)
        kwargs = {
            "x0": np.clip(snap(self.x0, bits), lbx, ubx),
            "lbx": lbx,
            "ubx": ubx,
            "lbg": snap(b.lbg, bits),
            "ubg": snap(b.ubg, bits),
            "p": snap(full.parameters(mode, stage.penalty_scale, stage.friction_smoothing), bits),
        }
        # multipliers carry over between stages of one mode only
        if self.lam_x is not None and mode == self.previous:
            kwargs.update(lam_x0=snap(self.lam_x, bits), lam_g0=snap(self.lam_g, bits))
        t0 = time.perf_counter()
        sol = solver(**kwargs)
        STOP.check(f"{label}, at iteration {callback.iteration}")
        stats = solver.stats()
        x_new = np.asarray(sol["x"]).ravel()
        if stage.scheduled:
            x_new = resplit(full.prob, x_new)
        self.iterations += stats["iter_count"]
        for key, value in stats.items():
            if key.startswith("t_wall_"):
                self.timing[key] = self.timing.get(key, 0.0) + value
        jp = float(full.jp(x_new))
        status = stats["return_status"]
        if callback.aborted:
            status = f"Diverged (J_P above {stage.abort_jp:g}; stage abandoned)"
        log = {
            "stage": label,
            "scheduled": stage.scheduled,
            "status": status,
            "iterations": stats["iter_count"],
            "J_P": jp,
            # the largest J_P the callback saw: at every iteration of a stage
            # that can be abandoned, else at the printed ones (None: none seen)
            "peak_J_P": callback.peak_jp if callback.seen_jp else None,
            "tol": stage.tol,
            "max_iter": stage.max_iter,
            "wall_time": time.perf_counter() - t0,
            # CasADi's evaluations of the NLP's functions within the stage [s]
            "function_eval_time": sum(v for k, v in stats.items() if k.startswith("t_wall_nlp_")),
        }
        if self.printer:
            self.printer(
                f"  {label}: {status} after {stats['iter_count']} "
                f"iterations ({time.perf_counter() - t0:.1f} s), J_P = {jp:.2e}"
            )
        solved = (
            bool(stats["success"])
            and jp < COMPLEMENTARITY_TOL
            and (not stage.scheduled or mode == "coulomb")
        )
        return StageOutcome(x_new, sol["lam_x"], sol["lam_g"], stats, solved, log, callback.harvest)

    def _harvests(self, mode: str) -> bool:
        """Whether a stage of ``mode`` keeps its best complementary, feasible iterate."""
        return mode == "coulomb" or (mode == "unscheduled" and self.settings.polish_harvest)

    def restart_from_harvest(self, index: int, stage: Stage, harvest: Harvest) -> StageOutcome:
        """Run exact-friction stage ``index``, which ended unsolved, once more
        from the best complementary, feasible iterate it passed, warm, without
        multipliers. IPOPT can pass next to a solution and wander there until
        its iteration limit without meeting its dual tolerance
        (docs/formulation.md, "A failed exact-friction stage, restarted")."""
        self.start_from(harvest.x)
        label = f"{stage_label(index, stage)}, again from its best complementary iterate"
        label += f" (iteration {harvest.iteration})"
        again = dataclasses.replace(stage, warm_first=True, max_iter=RESTART_MAX_ITER)
        return self.run_and_advance(index, stage, run_as=again, label=label)

    def advance(self, stage: Stage, outcome: StageOutcome) -> None:
        """Record a stage's outcome and set where the next stage starts.

        After a failed unscheduled stage the next one restarts from the best
        solved point, or else from where the scheduled stages ended, not from
        the failed stage's (diverged) point; no multipliers: they belong to
        another problem.
        """
        self.stage_log.append(outcome.log)
        if outcome.solved:
            origin = "scheduled" if stage.scheduled else "unscheduled"
            self.best = (outcome.x, outcome.stats, origin)
        if stage.scheduled:
            self.scheduled_end = outcome.x
        restart = self.best[0] if self.best is not None else self.scheduled_end
        if stage.scheduled or outcome.solved or restart is None:
            self.x0, self.lam_x, self.lam_g = outcome.x, outcome.lam_x, outcome.lam_g
            self.previous = stage_mode(stage)
        else:
            self.start_from(restart)

    def polish(self, index: int, harvest: Harvest) -> None:
        """Solve the scheduled problem (exact friction) under the contacts of
        ``harvest``, the best complementary, feasible iterate that unscheduled
        stage ``index`` passed before it ended unsolved; keep the result if it
        solves and beats the best solved point (by the merit: the objective
        without the penalty).

        The contacts are read off the iterate's loads (a contact closed where
        it carries load). The next stage starts from the best point, as after
        any failed unscheduled stage.
        """
        if self.best is not None and harvest.objective >= self._merit(self.best[0]):
            return  # the iterate is no better than what is solved
        bounds = self._polish_bounds(harvest.x)
        self.start_from(harvest.x)
        label = (
            f"stage {index + 1} polish (scheduled, Coulomb friction; "
            f"contacts of its iteration {harvest.iteration})"
        )
        outcome = self.run_stage(index, COULOMB_STAGE, bounds, label)
        outcome.log.update(polish=True, harvest_iteration=harvest.iteration)
        self.stage_log.append(outcome.log)
        self.last_stats = outcome.stats
        better = self.best is None or self._merit(outcome.x) < self._merit(self.best[0])
        if outcome.solved and better:
            self.best = (outcome.x, outcome.stats, "polished")
        restart = self.best[0] if self.best is not None else self.scheduled_end
        self.start_from(restart)

    def _polish_bounds(self, x: np.ndarray) -> Bounds:
        """The Coulomb-scheduled variant under the contacts ``x`` loads."""
        prob = self.full.prob
        values = prob.variables.unpack(x)
        point = {
            "q": values["q"],
            SOLUTION_LOADS: np.vstack([values["wheel"], values["foot_normal"]]) * prob.bw,
        }
        schedule = schedule_from_guess(prob.designed_params(values), self.settings, point, "loads")
        return scheduled_bounds(prob, dataclasses.replace(schedule, coulomb=True))

    def _merit(self, x: np.ndarray) -> float:
        return float(self.full.merit(x))

    def start_from(self, x: np.ndarray) -> None:
        """Start the next stage at ``x`` without multipliers, as if after no stage."""
        self.x0, self.lam_x, self.lam_g, self.previous = x, None, None, None

    def run_and_advance(
        self,
        index: int,
        stage: Stage,
        run_as: Stage | None = None,
        label: str | None = None,
        bounds: Bounds | None = None,
    ) -> StageOutcome:
        """Run stage ``index`` (as ``run_as``, by default itself; under
        ``bounds``, by default its own) and record it (:meth:`advance`, as ``stage``)."""
        outcome = self.run_stage(index, run_as or stage, bounds, label)
        self.last_stats = outcome.stats
        self.advance(stage, outcome)
        return outcome

    def run(self, stages: tuple[Stage, ...]) -> tuple[np.ndarray, dict, str]:
        """Every stage in turn; the point to report, its stats, and its origin
        (trajopt.solver.result.ORIGINS).

        Stages of a later call continue the numbering (labels, warm starts).
        An exact-friction stage that ends unsolved runs once more from its
        best complementary, feasible iterate, and if that fails, in its
        friction modes (:func:`~trajopt.solver.friction_modes.rescue_exact_friction`).
        Under ``settings.polish_harvest``, should no unscheduled stage solve,
        the best iterate they passed is polished last (:meth:`polish`): a last
        resort, so that a solve an unscheduled stage finishes keeps its path.
        """
        stats: dict = self.last_stats
        first_index, self.stages_run = self.stages_run, self.stages_run + len(stages)
        harvests: list[tuple[int, Harvest]] = []
        for index, stage in enumerate(stages, start=first_index):
            if stage.skip_if_solved and self.best is not None and self.best[2] == "unscheduled":
                continue
            outcome = self.run_and_advance(index, stage)
            last = index == first_index + len(stages) - 1
            if worth_retrying(stage, outcome.stats.get("return_status", ""), last):
                label = f"{stage_label(index, stage)}, again from where its step failed"
                again = dataclasses.replace(stage, warm_first=True)
                outcome = self.run_and_advance(index, stage, run_as=again, label=label)
            if (
                stage_mode(stage) == "coulomb"
                and not outcome.solved
                and outcome.harvest is not None
            ):
                outcome = rescue_exact_friction(self, index, stage, outcome.harvest)
            stats = outcome.stats
            if not stage.scheduled and not outcome.solved and outcome.harvest is not None:
                harvests.append((index, outcome.harvest))
        unsolved = self.best is None or self.best[2] == "scheduled"
        if harvests and unsolved and self.settings.polish_harvest:
            self.polish(*min(harvests, key=lambda pair: pair[1].objective))
            stats = self.last_stats
        if self.best is not None:
            return self.best
        return self.x0, stats, "unscheduled"


def solve(
    params: SkaterParams,
    settings: ProblemSettings,
    guess: dict[str, np.ndarray] | None = None,
    stages: tuple[Stage, ...] = DEFAULT_STAGES,
    printer: Callable[[str], None] | None = print,
    progress_every: int = 50,
    schedule_guess: dict[str, np.ndarray] | None = None,
    schedule_reading: str = "gaps",
) -> SolveResult:
    """Transcribe and solve. ``guess`` defaults to the deterministic sketch.

    The scheduled stages read their contact schedule off ``schedule_guess``
    (default: ``guess``), as ``schedule_reading`` says
    (:func:`trajopt.formulation.schedule.schedule_from_guess`). A perturbed
    guess should pass the unperturbed sketch here: noise of a few
    centimetres would otherwise open and close the wheels' contacts at
    random nodes of the schedule.

    With the default stages, a cold start first solves the mode-scheduled
    relaxation (contacts read off the guess), then the unscheduled problem
    from there. A warm start (a guess resampled from an earlier solution, see
    :mod:`trajopt.solver.warm_start`) takes the same stages, its schedule read off
    that solution (the unscheduled problem alone did not converge in 2,500
    iterations even from SO's own 60-node reference).
    """
    start = time.perf_counter()
    STOP.check("setup")
    guess = guess if guess is not None else initial_guess(params, settings)
    schedule_guess = schedule_guess if schedule_guess is not None else guess
    run = StagedSolve(
        params, settings, guess, schedule_guess, printer, progress_every, schedule_reading
    )
    run.timing["build"] = time.perf_counter() - start
    if printer:
        printer(
            f"{settings.manoeuvre}: {run.full.prob.variables.size} variables, "
            f"{run.full.prob.constraints.size} constraints"
        )
    x, stats, origin = run.run(stages)
    result = _result(run, x, stats, origin, time.perf_counter() - start)
    result.staged = run
    return result


def resume(result: SolveResult, stages: tuple[Stage, ...]) -> SolveResult:
    """Run more ``stages`` on the solve that gave ``result``, from where it stopped.

    The stages continue the same compiled problem, its schedule and its best
    solved point (:meth:`StagedSolve.advance`), as if they had been part of the
    first call. The returned result's ``stage_log``, ``iterations`` and
    ``wall_time`` are ``result``'s and the new stages' together; a retry
    ladder's attempt and sketch shift carry over to the new entries.
    """
    run = result.staged
    if run is None:
        raise ValueError("resume needs the result of a staged solve (result.staged)")
    start = time.perf_counter()
    logged, iterations = len(run.stage_log), run.iterations
    x, stats, origin = run.run(stages)
    resumed = _result(run, x, stats, origin, 0.0)
    ladder = [e for e in result.stage_log if "attempt" in e]
    carried = {k: ladder[-1][k] for k in ("attempt", "sketch_shift")} if ladder else {}
    resumed.stage_log = [*result.stage_log, *({**carried, **e} for e in run.stage_log[logged:])]
    resumed.iterations = result.iterations + run.iterations - iterations
    resumed.wall_time = result.wall_time + time.perf_counter() - start
    resumed.staged = run
    return resumed


def _result(run: StagedSolve, x0: np.ndarray, stats: dict, origin: str, wall: float) -> SolveResult:
    """The :class:`SolveResult` of a staged solve's final point."""
    b = run.bounds["unscheduled"]
    sequence = sequence_label(origin, run.stage_log, SOLUTION_LOADS in run.schedule_guess)
    bounds = (b.lbg, b.ubg)
    return result_of(
        run.full, bounds, x0, stats, sequence, wall, run.iterations, run.timing, run.stage_log
    )


def solve_warm(
    params: SkaterParams,
    settings: ProblemSettings,
    reference,
    printer: Callable[[str], None] | None = print,
    schedule_reading: str = "gaps",
    stages: tuple[Stage, ...] = DEFAULT_STAGES,
) -> SolveResult:
    """The staged solve from an earlier solution (a ReferenceMotion): its
    trajectory resampled as the guess, its contact schedule read off it
    (``schedule_reading``, as :func:`solve` takes it)."""
    from trajopt.solver.warm_start import guess_from_reference

    return solve(
        params,
        settings,
        guess=guess_from_reference(reference, params, settings),
        stages=stages,
        printer=printer,
        schedule_reading=schedule_reading,
    )


#: Sketch variations tried in turn when a cold start does not solve: shifts of
#: the sketch's flight peak in nodes, later before earlier (docs/formulation.md,
#: "The retry ladder's order"). Deterministic: the same inputs always take the
#: same path.
RETRY_SHIFTS = (0, 3, -3)


def solve_cold(
    params: SkaterParams,
    settings: ProblemSettings,
    seed: int | None = None,
    shifts: tuple[int, ...] = RETRY_SHIFTS,
    printer: Callable[[str], None] | None = print,
    stages: tuple[Stage, ...] = DEFAULT_STAGES,
) -> SolveResult:
    """Cold start with the retry ladder: the first attempt that solves wins.

    Returns the solved result, or the attempt with the lowest J_P when none
    solves. ``result.stage_log`` records every attempt.
    """
    best: SolveResult | None = None
    log: list[dict] = []
    start = time.perf_counter()
    tried: list[np.ndarray] = []
    for attempt, shift in enumerate(shifts):
        guess = initial_guess(params, settings, seed=seed, shift=shift)
        if any(np.array_equal(guess["q"], q) for q in tried):
            # e.g. OD rolls off the step without a pop: its sketch has no peak to shift
            continue
        tried.append(guess["q"])
        if printer and attempt:
            printer(f"attempt {attempt + 1}: sketch peak shifted by {shift:+d} nodes")
        # the schedule comes from the unperturbed sketch (the plan of the
        # manoeuvre); a seed perturbs only the starting point
        nominal = guess if seed is None else initial_guess(params, settings, shift=shift)
        result = solve(
            params, settings, guess=guess, stages=stages, printer=printer, schedule_guess=nominal
        )
        for entry in result.stage_log:
            log.append({"attempt": attempt + 1, "sketch_shift": shift, **entry})
        if best is None or result.solved or result.objective["J_P"] < best.objective["J_P"]:
            best = result
        if result.solved:
            break
    assert best is not None
    best.stage_log = log
    best.iterations = sum(entry["iterations"] for entry in log)
    best.wall_time = time.perf_counter() - start
    return best
