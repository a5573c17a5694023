"""Two-pass solves: the solve, then feet that press or keep clear.

A foot that rests on the deck with no load is an event no simulator resolves
the same way, but a cold solve under ``foot_clearance`` (a foot carries at
least ``foot_touch_load`` or ends each step that far off the deck) settles in
optima the simulator tracks worse. Started from a solution instead, the
clearance removes the grazing and keeps the motion
(docs/physical_fidelity.md, "Two passes"). Under
``settings.polish_foot_clearance`` = C every solve here is two: the solve with
the settings as given, its scheduled stages only, then one warm-started from
its reference with ``foot_clearance`` = C. Should that not solve, the first
pass finishes its unscheduled stages and the second is tried again
(:func:`both_passes`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator

from ollie_env.model import SkaterParams
from ollie_env.reference import ReferenceMotion
from trajopt.formulation.schedule import ContactSchedule, schedule_from_guess
from trajopt.formulation.settings import SCHEDULE_READINGS, ProblemSettings
from trajopt.outputs.export import solution_reference
from trajopt.solver.result import is_optimised
from trajopt.solver.solve import SolveResult, resume, solve_cold, solve_warm
from trajopt.solver.stages import (
    COULOMB_FIRST_STAGES,
    DEFAULT_STAGES,
    SCHEDULED_STAGES,
    UNSCHEDULED_STAGES,
    Stage,
)
from trajopt.solver.warm_start import guess_from_reference

Printer = Callable[[str], None] | None


def second_pass(
    params: SkaterParams, settings: ProblemSettings, result: SolveResult, printer: Printer = print
) -> SolveResult:
    """Solve again from a solved ``result`` with ``foot_clearance`` set.

    With ``settings.polish_foot_clearance`` None, or ``result`` not solved,
    ``result`` itself. Otherwise the problem is solved once more from
    ``result``'s reference with ``foot_clearance`` = ``polish_foot_clearance``,
    its scheduled stages reading their contacts off that solution by the gaps,
    then, should that not solve, with the wheels read off their loads, then
    the feet too (:func:`reading_order`: ``settings.polish_first_reading``
    first, then the rest of :data:`trajopt.formulation.settings.SCHEDULE_READINGS`).
    A reading that schedules the same contacts as one already tried is
    skipped: it would pose the same problem from the same start.
    The first that solves is returned (its ``problem.settings`` carry the clearance);
    when none does, ``result`` is. The returned ``stage_log`` holds every
    stage of both passes (``"pass"`` 1 or 2; the second's with its
    ``"schedule_reading"``); ``wall_time`` and ``iterations`` count both.
    """
    clearance = settings.polish_foot_clearance
    if clearance is None or not result.solved:
        return result
    first = solution_reference(params, settings, result)
    polished = dataclasses.replace(settings, foot_clearance=clearance)
    # entries of an earlier, failed second pass keep their "pass": 2
    log = [{"pass": 1, **entry} for entry in result.stage_log]
    wall, iterations = result.wall_time, result.iterations
    second = result
    for reading in distinct_readings(params, settings, first, printer):
        if printer:
            printer(f"second pass: foot_clearance {clearance:g} m, contacts read off the {reading}")
        second = solve_warm(
            params,
            polished,
            first,
            printer=printer,
            schedule_reading=reading,
            stages=second_pass_stages(settings),
        )
        log += [dict(e, **{"pass": 2, "schedule_reading": reading}) for e in second.stage_log]
        wall, iterations = wall + second.wall_time, iterations + second.iterations
        if second.solved:
            break
    chosen = second if second.solved else result
    if chosen is second and not is_optimised(second.contact_sequence):
        # the second pass kept the schedule it read off the first solution
        chosen.contact_sequence = f"{result.contact_sequence}; kept by the second pass"
    if printer and not second.solved:
        printer("second pass: did not solve; the first pass's solution stands")
    chosen.stage_log, chosen.wall_time, chosen.iterations = log, wall, iterations
    return chosen


def second_pass_stages(settings: ProblemSettings) -> tuple[Stage, ...]:
    """The second pass's stages: every stage, or under ``settings.polish_smooth``
    false the exact-friction stage (warm-started) and the unscheduled ones."""
    return DEFAULT_STAGES if settings.polish_smooth else COULOMB_FIRST_STAGES


def distinct_readings(
    params: SkaterParams,
    settings: ProblemSettings,
    first: ReferenceMotion,
    printer: Printer = None,
) -> Iterator[str]:
    """The readings the second pass solves, in :func:`reading_order`, read off
    the first pass's solution ``first`` under ``polish_foot_clearance``.

    A reading that schedules the contacts of one already given poses the same
    problem from the same start (solved again, it would fail the same way):
    it is skipped, with a line to ``printer``.
    """
    polished = dataclasses.replace(settings, foot_clearance=settings.polish_foot_clearance)
    guess = guess_from_reference(first, params, polished)  # the guess solve_warm makes
    tried: list[ContactSchedule] = []
    for reading in reading_order(settings):
        schedule = schedule_from_guess(params, polished, guess, reading)
        if any(schedule.same_as(other) for other in tried):
            if printer:
                printer(f"second pass: the {reading} give the contacts already tried; skipped")
            continue
        tried.append(schedule)
        yield reading


def reading_order(settings: ProblemSettings) -> tuple[str, ...]:
    """The schedule readings the second pass tries, in order:
    ``settings.polish_first_reading``, then the others in :data:`SCHEDULE_READINGS`' order."""
    first = settings.polish_first_reading
    return (first, *(reading for reading in SCHEDULE_READINGS if reading != first))


def first_pass_stages(settings: ProblemSettings) -> tuple[Stage, ...]:
    """The first pass's stages: the scheduled ones alone when a second pass follows.

    The second pass starts its unscheduled stages from a point that keeps the
    feet pressing or clear; the first pass's own unscheduled stages would be
    solved again there (docs/physical_fidelity.md, "The first pass's
    unscheduled stages"). Without a second pass, every stage.
    """
    return DEFAULT_STAGES if settings.polish_foot_clearance is None else SCHEDULED_STAGES


def both_passes(
    params: SkaterParams, settings: ProblemSettings, first: SolveResult, printer: Printer = print
) -> SolveResult:
    """The second pass after a first pass of :func:`first_pass_stages`.

    Should the second pass, from a first pass that stopped after its scheduled
    stages, not solve or not find a contact sequence of its own (it keeps the
    schedule it read), the first pass runs its unscheduled stages
    (:func:`trajopt.solver.solve.resume`) and the second pass is solved again
    from there: the path every solve took before the first pass was cut
    short, and its result.
    """
    result = second_pass(params, settings, first, printer)
    cut_short = first_pass_stages(settings) is SCHEDULED_STAGES
    wanting = result is first or not is_optimised(result.contact_sequence)
    if not (wanting and cut_short and first.solved and first.staged is not None):
        result.staged = None  # the compiled problems are not needed past here
        return result
    if printer:
        printer("first pass: its unscheduled stages")
    # the abandoned second pass stays in the log and the time
    first.stage_log, first.wall_time = result.stage_log, result.wall_time
    first.iterations = result.iterations
    resumed = resume(first, UNSCHEDULED_STAGES)
    if is_optimised(resumed.contact_sequence):
        if printer:
            printer("first pass: its own contact sequence; the second pass again")
        result = second_pass(params, settings, resumed, printer)
    elif result is first:  # the second pass did not solve, nor would it again
        result = resumed
    else:
        # the first pass ends where it was: a second pass from there would
        # repeat the one that kept its schedule, which stands
        result.contact_sequence = f"{resumed.contact_sequence}; kept by the second pass"
        result.stage_log, result.wall_time = resumed.stage_log, resumed.wall_time
        result.iterations = resumed.iterations
    result.staged = None  # the compiled problems are not needed past here
    return result


def solve_cold_two_pass(
    params: SkaterParams,
    settings: ProblemSettings,
    seed: int | None = None,
    printer: Printer = print,
) -> SolveResult:
    """:func:`trajopt.solver.solve.solve_cold` (:func:`first_pass_stages`), then
    :func:`both_passes`."""
    stages = first_pass_stages(settings)
    result = solve_cold(params, settings, seed=seed, printer=printer, stages=stages)
    return both_passes(params, settings, result, printer)


def solve_warm_two_pass(
    params: SkaterParams,
    settings: ProblemSettings,
    reference: ReferenceMotion,
    printer: Printer = print,
) -> SolveResult:
    """:func:`trajopt.solver.solve.solve_warm` (:func:`first_pass_stages`), then
    :func:`both_passes`."""
    stages = first_pass_stages(settings)
    result = solve_warm(params, settings, reference, printer=printer, stages=stages)
    return both_passes(params, settings, result, printer)
