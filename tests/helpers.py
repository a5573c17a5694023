"""Shared test fixtures: a format-valid reference without running a solve,
the rows of one named constraint group of a transcribed problem, and the
pieces of a staged solve whose IPOPT runs a test scripts."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from trajopt.formulation.problem import transcribe
from trajopt.formulation.settings import build_settings
from trajopt.outputs.export import reference_from_values
from trajopt.solver.guess import initial_guess

#: references shipped before a re-solve (training/references/README.md)
SHIPPED_BEFORE = Path(__file__).resolve().parents[1] / "training" / "references"
#: the SO shipped until the midpoint defaults (2026-12-23), solved with the
#: start-point rule: its front foot rests on the deck at the tail strike
PREVIOUS_SO = SHIPPED_BEFORE / "shipped_until_2026-12-23" / "so.npz"

#: the rigid-wheel references shipped until the compliant defaults
#: (2026-12-24): SO, RO and OU with the midpoint rule, OD's roll-off
RIGID_REFERENCES = SHIPPED_BEFORE / "shipped_until_2026-12-24"
#: the OD shipped until the defaults of 2026-12-25 (the sketch that lands in
#: time, the tail 2 cm off the step's corner): solved without either
PREVIOUS_OD = SHIPPED_BEFORE / "shipped_until_2026-12-25" / "od.npz"
#: rigid wheels, the paper's (model overrides; the default wheels are springs)
RIGID_WHEELS = {"wheel_stiffness": 0.0, "wheel_damping": 0.0}
#: OD without a pop: the authors' roll-off off the step (as ``--set`` values)
ROLL_OFF = {
    "pop_node": "none",
    "peak_node": "none",
    "min_wheel_height": "none",
    "step_corner_clearance": "none",
    "sketch_lands_in_time": "false",
}


def sketch_reference(manoeuvre: str = "SO"):
    """The kinematic sketch exported as a reference (valid format, not a solution)."""
    p, s = build_settings(manoeuvre, {})
    prob = transcribe(p, s)
    values = prob.with_derived(prob.variables.unpack(prob.variables.pack(initial_guess(p, s))))
    return reference_from_values(p, s, values, {"status": "sketch"})


def arrays_equal(a, b) -> bool:
    return set(a) == set(b) and all(np.array_equal(a[k], b[k]) for k in a)


def constraint_group(prob, name: str):
    """``(expression, lower, upper)`` of the constraint group ``name`` of a
    transcribed problem, or None where the problem has no such group."""
    groups = [(e, lo, hi) for group, e, lo, hi in prob.constraints.groups if group == name]
    if not groups:
        return None
    ((expr, lo, hi),) = groups
    return expr, lo, hi


def evaluate_rows(prob, expr, x) -> np.ndarray:
    """The value of the expression ``expr`` at the packed variables ``x``."""
    return np.asarray(ca.Function("rows", [prob.variables.vector()], [expr])(x))


def feed_iterate(callback, x: list[float], f: float) -> None:
    """Hand an IPOPT iteration callback (trajopt.solver.nlp.Progress) one
    iterate of a problem whose one constraint is ``g = sum(x)``, in nlpsol's
    output order."""
    values = {"x": ca.DM(x), "f": ca.DM(f), "g": ca.DM(sum(x))}
    callback.eval([values.get(name, ca.DM()) for name in ca.nlpsol_out()])


def bare_staged_solve_state(run, settings) -> None:
    """Give a StagedSolve built without its __init__ (no NLP) the state its
    ``run`` reads and writes, as at the start of a solve."""
    run.settings = settings
    run.stage_log, run.last_stats, run.stages_run, run.iterations = [], {}, 0, 0
    run.best, run.scheduled_end = None, None
    run.x0 = run.lam_x = run.lam_g = run.previous = None
