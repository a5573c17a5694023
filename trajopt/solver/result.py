"""What a staged solve returns: :class:`SolveResult`, built from its final
point by :func:`result_of`, and how its contact sequence is named.

A solve's point comes from one of three places (its *origin*): a scheduled
stage (the contacts of the sketch or of a warm start), an unscheduled stage
that converged (the optimiser's own contact sequence), or a polish: a
scheduled stage whose contacts were read off the best complementary iterate
an unscheduled stage passed before it diverged
(:meth:`trajopt.solver.solve.StagedSolve.polish`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ollie_env.model import SkaterParams
from trajopt.formulation.problem import OllieProblem
from trajopt.solver.nlp import CompiledNLP
from trajopt.solver.stages import COMPLEMENTARITY_TOL

#: where a solve's point came from (module docstring)
ORIGINS = ("scheduled", "unscheduled", "polished")
OPTIMISED = "optimised"
#: the contact sequence of a polished point: found by an unscheduled stage,
#: its point solved under that schedule
POLISHED = "optimised (an unscheduled stage's contacts, polished under their schedule)"


def is_optimised(sequence: str) -> bool:
    """Whether a contact sequence is the optimiser's own (an unscheduled
    stage's, converged or polished) rather than the sketch's or a warm start's."""
    return sequence.startswith(OPTIMISED)


@dataclass
class SolveResult:
    """Outcome of a solve: the variables by block and the solver's statistics."""

    problem: OllieProblem
    values: dict[str, np.ndarray]
    success: bool
    status: str
    iterations: int
    wall_time: float
    objective: dict[str, float]
    max_complementarity: float
    max_violation: float
    worst_violations: list[tuple[str, int, int, float]]
    timing: dict[str, float] = field(default_factory=dict)
    stage_log: list[dict] = field(default_factory=list)
    extras: dict[str, float] = field(default_factory=dict)
    contact_sequence: str = OPTIMISED
    #: the solve's stages and their state, to run more of them
    #: (a :class:`trajopt.solver.solve.StagedSolve`; :func:`trajopt.solver.solve.resume`)
    staged: Any = field(default=None, repr=False, compare=False)

    @property
    def params(self) -> SkaterParams:
        """The solution's model: the problem's, with a designed board's geometry."""
        return self.problem.designed_params(self.values)

    @property
    def solved(self) -> bool:
        """IPOPT converged and the complementarity penalty is negligible."""
        return self.success and self.objective["J_P"] < COMPLEMENTARITY_TOL


def sequence_label(origin: str, stage_log: list[dict], from_solution: bool) -> str:
    """How a result names its contact sequence, from its point's ``origin``."""
    if origin not in ORIGINS:
        raise ValueError(f"origin must be one of {ORIGINS}, got {origin!r}")
    if origin == "unscheduled":
        return OPTIMISED
    if origin == "polished":
        return POLISHED
    source = "the warm start" if from_solution else "the sketch"
    if any(not stage["scheduled"] for stage in stage_log):
        return f"from {source} (unscheduled stage did not improve on it)"
    return f"from {source} (scheduled stages only)"


def result_of(
    full: CompiledNLP,
    unscheduled_bounds: tuple[np.ndarray, np.ndarray],
    x0: np.ndarray,
    stats: dict,
    sequence: str,
    wall: float,
    iterations: int,
    timing: dict[str, float],
    stage_log: list[dict],
) -> SolveResult:
    """The :class:`SolveResult` of the point ``x0`` of ``full``; its
    violations are measured against the unscheduled problem's bounds
    ``unscheduled_bounds`` (lbg, ubg)."""
    prob = full.prob
    settings = prob.settings
    V, C = prob.variables, prob.constraints
    x = V.vector()  # the symbolic (MX) variables the problem's expressions use
    values = prob.with_derived(V.unpack(x0))
    parts = prob.objective_parts
    names = ("J_F", "J_tau", "J_C", "J_R", "J_S", "J_P", "J_H")
    parts_fun = ca.Function("parts", [x], [parts[k] for k in names])
    jf, jt, jc, jr, js, jp, jh = (float(v) for v in parts_fun(x0))
    gval = np.asarray(full.function(x0, full.parameters("unscheduled"))[1]).ravel()
    lbg, ubg = unscheduled_bounds
    viol = np.maximum(lbg - gval, 0) + np.maximum(gval - ubg, 0)
    products = ca.Function(
        "products", [x], [ca.vertcat(*[ca.vec(e) for e in prob.products.values()])]
    )
    max_comp = float(np.max(np.abs(np.asarray(products(x0)))))
    extras = {
        name: float(ca.Function(name, [x], [expr])(x0))
        for name, expr in prob.extra_outputs.items()
        if expr.numel() == 1
    }
    effort = jf + jt + jc + jr + js
    total = (
        settings.height_effort_weight * effort - jh if settings.objective == "height" else effort
    )
    return SolveResult(
        problem=prob,
        values=values,
        success=bool(stats.get("success", False)),
        status=stats.get("return_status", "?"),
        iterations=iterations,
        wall_time=wall,
        objective={
            "J_F": jf,
            "J_tau": jt,
            "J_C": jc,
            "J_R": jr,
            "J_S": js,
            "J_P": jp,
            "J_H": jh,
            "total": total + settings.alpha * jp,
        },
        max_complementarity=max_comp,
        max_violation=float(viol.max(initial=0.0)),
        worst_violations=C.violations(gval),
        timing=timing,
        stage_log=stage_log,
        extras=extras,
        contact_sequence=sequence,
    )
