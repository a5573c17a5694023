"""The ollie NLP compiled for IPOPT: expanded once, bounds per schedule, the
progress callback, and the point clean-up between stages.

Every stage of a solve uses one compiled NLP; a stage's schedule changes only
the bounds (:class:`Bounds`), and the penalty weights and friction smoothing
are NLP parameters, so IPOPT's derivatives are generated once.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ollie_env import kinematics as kin
from ollie_env.ground import Ground
from trajopt.formulation.problem import OllieProblem, transcribe
from trajopt.formulation.schedule import ContactSchedule
from trajopt.solver.interrupt import STOP


class Progress(ca.Callback):
    """IPOPT iteration callback: prints iteration, objective, violation and J_P
    every ``every`` iterations (with a printer), and stops IPOPT once J_P exceeds
    ``abort_jp``.

    Given ``harvest_jp``, it also keeps the iterate with the lowest objective
    among those that are complementary (J_P below ``harvest_jp``) and feasible
    (no constraint violated by more than ``harvest_violation``), ranked by
    ``merit`` (default: IPOPT's objective): :attr:`harvest`. An unscheduled
    stage that then diverges may have passed a better contact sequence on its
    way (:meth:`trajopt.solver.solve.StagedSolve.polish`); an exact-friction
    stage that ends unsolved may have passed next to a solution
    (:meth:`trajopt.solver.solve.StagedSolve.restart_from_harvest`).
    """

    def __init__(
        self,
        name: str,
        nx: int,
        ng: int,
        np_: int,
        jp: ca.Function,
        lbg: np.ndarray,
        ubg: np.ndarray,
        printer: Callable[[str], None] | None,
        every: int,
        abort_jp: float = float("inf"),
        harvest_jp: float | None = None,  # None: no harvest
        harvest_violation: float = 0.0,
        merit: ca.Function | None = None,
    ):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.np_ = nx, ng, np_
        self.jp, self.lbg, self.ubg = jp, lbg, ubg
        self.printer, self.every, self.abort_jp = printer, every, abort_jp
        self.harvest_jp, self.harvest_violation = harvest_jp, harvest_violation
        self.merit = merit  # ranks the harvest (default: IPOPT's objective)
        self.iteration = 0
        self.aborted = False
        self.peak_jp = 0.0  # the largest J_P seen (where it is watched)
        self.seen_jp = False  # whether J_P was evaluated at all
        #: the best complementary, feasible iterate seen where J_P is watched
        self.harvest: Harvest | None = None
        self.label = ""
        self.construct(name, {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        if name == "lam_p":
            return ca.Sparsity.dense(self.np_)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        if STOP.requested:  # Ctrl-C or SIGTERM: end IPOPT at this iteration
            self.iteration += 1
            return [1]
        report = self.printer is not None and self.iteration % self.every == 0
        # J_P is watched to abandon a stage, or to harvest its iterates
        watch = np.isfinite(self.abort_jp) or self.harvest_jp is not None
        stop = 0
        if report or watch:
            d = dict(zip(ca.nlpsol_out(), arg))
            jp = float(self.jp(d["x"]))
            self.peak_jp = max(self.peak_jp, jp)
            self.seen_jp = True
            if jp > self.abort_jp:
                self.aborted, stop = True, 1
            harvesting = watch and not stop and self.harvest_jp is not None
            if harvesting or report or stop:
                g = np.asarray(d["g"]).ravel()
                viol = np.max(np.maximum(self.lbg - g, 0) + np.maximum(g - self.ubg, 0), initial=0)
            if harvesting:
                self._consider(d, jp, viol)
            if report or stop:
                if self.printer is not None:
                    self.printer(
                        f"  {self.label} iter {self.iteration:5d}  objective "
                        f"{float(d['f']):12.5e}  max violation {viol:9.2e}  J_P {jp:9.2e}"
                        + ("  (diverged: stage abandoned)" if stop else "")
                    )
        self.iteration += 1
        return [stop]

    def _consider(self, d: dict, jp: float, viol: float) -> None:
        """Keep this iterate if it is complementary, feasible and the best so far."""
        if jp >= self.harvest_jp or viol > self.harvest_violation:
            return
        f = float(d["f"]) if self.merit is None else float(self.merit(d["x"]))
        if self.harvest is None or f < self.harvest.objective:
            x = np.asarray(d["x"]).ravel().copy()
            self.harvest = Harvest(x, f, jp, float(viol), self.iteration)


@dataclass(frozen=True)
class Harvest:
    """An iterate an IPOPT run passed: its point, objective, J_P, largest
    constraint violation and iteration."""

    x: np.ndarray
    objective: float
    jp: float
    violation: float
    iteration: int


@dataclass
class StageOutcome:
    """What one stage gave (:class:`trajopt.solver.solve.StagedSolve`): its point
    and multipliers, and its log entry."""

    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    stats: dict
    solved: bool  # converged, complementary, and (scheduled) with exact friction
    log: dict
    #: the best complementary, feasible iterate (unscheduled stages only)
    harvest: Harvest | None = None


#: BLAS threads of the OpenBLAS that IPOPT's MUMPS uses, unless the caller's
#: environment sets OPENBLAS_NUM_THREADS itself. A solve's KKT systems are a
#: few thousand rows, so a second thread gains no time (benchmarks/
#: blas_threads.py), and the thread count changes the factorisations'
#: round-off: one thread makes a solve's result independent of the machine's
#: core count.
SOLVER_BLAS_THREADS = "1"


def pin_solver_threads() -> None:
    """Set OPENBLAS_NUM_THREADS for IPOPT's linear algebra (where unset).

    CasADi loads IPOPT's OpenBLAS with the first IPOPT solver of the process,
    and OpenBLAS reads the variable once, then: this must run before that.
    """
    os.environ.setdefault("OPENBLAS_NUM_THREADS", SOLVER_BLAS_THREADS)


#: IPOPT's derivative functions, which CasADi would otherwise rebuild for
#: every solver it creates (a solve creates up to eight):
#: nlpsol's option for each, and the name of the function a solver holds
_DERIVATIVES = {"grad_f": "nlp_grad_f", "jac_g": "nlp_jac_g", "hess_lag": "nlp_hess_l"}


@dataclass
class CompiledNLP:
    """The NLP ready for IPOPT: symbolic parts expanded to SX once.

    Every stage of a solve uses this one NLP; a stage's schedule changes only
    the bounds (:class:`Bounds`), so IPOPT's derivatives are generated once.
    """

    prob: OllieProblem
    nlp: dict
    function: ca.Function  # (x, p) -> (f, g), the SX expressions of ``nlp``
    jp: ca.Function
    merit: ca.Function | None = None  # x -> the objective without the penalty
    derivatives: dict[str, ca.Function] = field(default_factory=dict)
    _call: dict | None = field(default=None, repr=False)
    _last: ca.Function | None = field(default=None, repr=False)

    def solver(self, opts: dict) -> ca.Function:
        """An IPOPT solver with ``opts``; the first one's derivatives serve the rest.

        The first solver differentiates the SX expressions. The later ones see
        the NLP as one call of an SX function: nlpsol then has no expression
        graph to sort again, and the values are the same function's.
        """
        pin_solver_threads()
        if self.derivatives:
            solver = ca.nlpsol("ollie", "ipopt", self._wrapped(), {**opts, **self.derivatives})
            # CasADi caches the functions a solver derives (nlp_grad) only while
            # one holds them: keeping the last solver spares the next one that work
            self._last = solver
            return solver
        solver = ca.nlpsol("ollie", "ipopt", self.nlp, opts)
        self.derivatives = {
            option: solver.get_function(name) for option, name in _DERIVATIVES.items()
        }
        return solver

    def _wrapped(self) -> dict:
        if self._call is None:
            x, p = (ca.MX.sym(k, self.nlp[k].shape[0]) for k in ("x", "p"))
            f, g = self.function(x, p)
            self._call = {"x": x, "p": p, "f": f, "g": g}
        return self._call

    def parameters(
        self, mode: str, penalty_scale: float = 1.0, friction_smoothing: float = 0.0
    ) -> list[float]:
        """The NLP's parameter vector for a stage of ``mode``.

        ``mode`` is "smooth" or "coulomb" (scheduled, with smooth or exact
        friction) or "unscheduled". Smooth friction replaces the products of
        the foot's friction, and a schedule fixes the other contacts.
        """
        # a smooth stage penalises only the impact's modes, where settings say so
        keep_penalty = mode != "smooth" or self.prob.settings.smooth_impact_modes
        values = {
            "penalty_scale": penalty_scale if keep_penalty else 0.0,
            "friction_smoothing": max(friction_smoothing, 1e-3),
            "smooth_friction": float(mode == "smooth"),
            "unscheduled_contacts": float(mode == "unscheduled"),
        }
        return [values[name] for name in self.prob.parameters]


@dataclass(frozen=True)
class Bounds:
    """Variable and constraint bounds of one variant of the problem."""

    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray

    @classmethod
    def of(cls, prob: OllieProblem) -> Bounds:
        V, C = prob.variables, prob.constraints
        return cls(V.lower(), V.upper(), C.lower(), C.upper())


def merit_expression(prob: OllieProblem) -> ca.MX:
    """The objective without the complementarity penalty: the effort
    (``J_F + J_tau + J_C + J_R + J_S``), or, under the height objective, minus
    the lower wheel's peak height [m] plus the effort weighted by
    ``height_effort_weight``. It compares points of different stages."""
    parts = prob.objective_parts
    effort = parts["J_F"] + parts["J_tau"] + parts["J_C"] + parts["J_R"] + parts["J_S"]
    if prob.settings.objective == "height":
        return prob.settings.height_effort_weight * effort - parts["J_H"]
    return effort


def objective_expression(prob: OllieProblem) -> ca.MX:
    """What IPOPT minimises: :func:`merit_expression` plus the complementarity penalty."""
    return merit_expression(prob) + prob.objective_parts["penalty"]


def compile_problem(prob: OllieProblem) -> CompiledNLP:
    V, C = prob.variables, prob.constraints
    x = V.vector()
    parts = prob.objective_parts
    f = objective_expression(prob)
    p = ca.vertcat(*prob.parameters.values())
    # expand the MX graph to SX once, instead of once per solver
    expanded = ca.Function("nlp", [x, p], [f, C.vector()]).expand()
    xs, ps = ca.SX.sym("x", x.shape[0]), ca.SX.sym("p", p.shape[0])
    fs, gs = expanded(xs, ps)
    nlp = {"x": xs, "f": fs, "g": gs, "p": ps}
    jp = ca.Function("J_P", [x], [parts["J_P"]])
    merit = ca.Function("merit", [x], [merit_expression(prob)])
    return CompiledNLP(prob, nlp, ca.Function("nlp", [xs, ps], [fs, gs]), jp, merit)


def scheduled_bounds(full: OllieProblem, schedule: ContactSchedule) -> Bounds:
    """Bounds of the scheduled variant; it must share the full problem's layout."""
    variant = transcribe(full.params, full.settings, schedule)
    names = [g[0] for g in variant.constraints.groups]
    if (
        variant.variables.size != full.variables.size
        or names != [g[0] for g in full.constraints.groups]
        or variant.constraints.size != full.constraints.size
    ):
        raise RuntimeError("the scheduled problem must differ from the full one in bounds only")
    return Bounds.of(variant)


def resplit(prob: OllieProblem, x: np.ndarray) -> np.ndarray:
    """Re-split signed quantities into disjoint positive and negative parts."""
    values = prob.variables.unpack(x)
    for pos, neg in (("friction_pos", "friction_neg"), ("slip_pos", "slip_neg")):
        signed = values[pos] - values[neg]
        values[pos], values[neg] = np.maximum(signed, 0), np.maximum(-signed, 0)
    s = prob.settings
    if s.has_step:
        # the ground under each point from its side of the edge (a scheduled
        # stage may have held an airborne point to the higher level instead)
        board = prob.designed_params(values)
        gx = kin.evaluate(board, values["q"].T)["ground"][:, :, 0].T  # (4, N)
        values["step_ahead"] = np.maximum(gx - s.step_edge_x, 0)
        values["step_behind"] = np.maximum(s.step_edge_x - gx, 0)
        values["ground_height"] = Ground.from_settings(s.to_dict()).height_at(gx)
    return prob.variables.pack(values)
