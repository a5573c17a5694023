"""Solve an ollie NLP with IPOPT (MUMPS): staged from a cold start.

A cold start first solves the mode-scheduled relaxation (contacts where the
sketch has them; friction smoothed, then exact), then the unscheduled problem
from there (see :data:`DEFAULT_STAGES`). Every stage solves the same NLP: a
schedule changes only bounds, and the penalty weights and the friction
smoothing are NLP parameters, so IPOPT's derivatives are generated once.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ollie_env import kinematics as kin
from ollie_env.ground import Ground
from ollie_env.model import SkaterParams

from .guess import initial_guess
from .interrupt import STOP
from .problem import OllieProblem, transcribe
from .schedule import ContactSchedule, schedule_from_guess
from .settings import ProblemSettings

COMPLEMENTARITY_TOL = 1e-6
WARM_MU_INIT = 1e-8
WARM_INIT = "yes"


@dataclass(frozen=True)
class Stage:
    """One IPOPT run.

    ``scheduled`` stages solve the mode-scheduled relaxation (contacts read off
    the guess) with friction either smooth (``friction_smoothing`` > 0, a tanh
    law of the slip) or exact Coulomb complementarity (``friction_smoothing`` =
    0). Unscheduled stages solve the full problem.
    """

    scheduled: bool
    max_iter: int
    tol: float
    friction_smoothing: float = 0.0  # m/s; 0: Coulomb complementarity
    penalty_scale: float = 1.0  # multiplies alpha
    skip_if_solved: bool = False  # skip when an unscheduled stage already solved it
    acceptable_tol: float = 1e-6  # IPOPT's acceptable (optimality) tolerance
    #: abandon the stage once J_P exceeds this: it started from a complementary
    #: point and diverged (SO's unscheduled stage reached J_P = 5 by iteration
    #: 100 and wandered between 5e-4 and 180 for its remaining 1,400 iterations)
    abort_jp: float = float("inf")


DEFAULT_STAGES = (
    Stage(True, 300, 1e-4, friction_smoothing=0.5),
    Stage(True, 300, 1e-4, friction_smoothing=0.15),
    Stage(True, 300, 1e-6, friction_smoothing=0.05),
    Stage(True, 300, 1e-6, friction_smoothing=0.01),
    Stage(True, 300, 1e-6, friction_smoothing=0.002),
    # optimality to 1e-6, not IPOPT's default 1e-8: past 1e-6 the objective
    # creeps (SO: 410 iterations instead of 150 for a 0.02 % lower objective)
    Stage(True, 2000, 1e-6, acceptable_tol=1e-3),
    # 500 iterations: in the 84-solve benchmark this stage converged within 287
    # or not at all; past that it wandered at J_P ~ 1e-4 for its 1,500
    Stage(False, 500, 1e-8, abort_jp=1.0),
    # abandoned once J_P passes 30: the four SO solves this stage rescued
    # peaked at J_P = 7.9, 0.3, 1e-4 and 7e-5; the default SO solve passed 1 by
    # iteration 59 and reached 347, and used to spend all 500 iterations
    Stage(False, 500, 1e-8, penalty_scale=100.0, skip_if_solved=True, abort_jp=30.0),
)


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
    contact_sequence: str = "optimised"

    @property
    def params(self) -> SkaterParams:
        """The solution's model: the problem's, with a designed board's geometry."""
        return self.problem.designed_params(self.values)

    @property
    def solved(self) -> bool:
        """IPOPT converged and the complementarity penalty is negligible."""
        return self.success and self.objective["J_P"] < COMPLEMENTARITY_TOL


class _Progress(ca.Callback):
    """IPOPT iteration callback: prints iteration, objective, violation and J_P
    every ``every`` iterations (with a printer), and stops IPOPT once J_P exceeds
    ``abort_jp``."""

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
    ):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.np_ = nx, ng, np_
        self.jp, self.lbg, self.ubg = jp, lbg, ubg
        self.printer, self.every, self.abort_jp = printer, every, abort_jp
        self.iteration = 0
        self.aborted = False
        self.peak_jp = 0.0  # the largest J_P seen (where it is watched)
        self.seen_jp = False  # whether J_P was evaluated at all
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
        watch = np.isfinite(self.abort_jp)
        stop = 0
        if report or watch:
            d = dict(zip(ca.nlpsol_out(), arg))
            jp = float(self.jp(d["x"]))
            self.peak_jp = max(self.peak_jp, jp)
            self.seen_jp = True
            if watch and jp > self.abort_jp:
                self.aborted, stop = True, 1
            if report or stop:
                g = np.asarray(d["g"]).ravel()
                viol = np.max(np.maximum(self.lbg - g, 0) + np.maximum(g - self.ubg, 0), initial=0)
                if self.printer is not None:
                    self.printer(
                        f"  {self.label} iter {self.iteration:5d}  objective "
                        f"{float(d['f']):12.5e}  max violation {viol:9.2e}  J_P {jp:9.2e}"
                        + ("  (diverged: stage abandoned)" if stop else "")
                    )
        self.iteration += 1
        return [stop]


def _ipopt_options(stage: Stage, warm: bool) -> dict:
    opts = {
        "ipopt.max_iter": stage.max_iter,
        "ipopt.tol": stage.tol,
        "ipopt.constr_viol_tol": 1e-6,
        "ipopt.compl_inf_tol": stage.tol,
        "ipopt.acceptable_tol": stage.acceptable_tol,
        "ipopt.acceptable_iter": 10,
        "ipopt.acceptable_compl_inf_tol": 1e-9,
        "ipopt.acceptable_constr_viol_tol": 1e-7,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",  # no banner
        "ipopt.linear_solver": "mumps",
        "ipopt.mu_strategy": "adaptive" if stage.scheduled else "monotone",
        "ipopt.bound_relax_factor": 0.0,
        "print_time": False,
    }
    # a stage that follows another starts from its point: IPOPT's warm start
    # keeps it (the default start pushes every variable 1 % into its bounds
    # and restarts the barrier at mu = 0.1; SO's scheduled-Coulomb stage then
    # took 952 iterations instead of 153, to the same objective)
    if warm:
        opts.update(
            {
                "ipopt.warm_start_init_point": WARM_INIT,
                "ipopt.mu_init": WARM_MU_INIT if not stage.scheduled else 1e-4,
                "ipopt.warm_start_bound_push": 1e-8,
                "ipopt.warm_start_mult_bound_push": 1e-8,
                "ipopt.bound_push": 1e-8,
                "ipopt.bound_frac": 1e-8,
            }
        )
    return opts


#: IPOPT's derivative functions, which CasADi would otherwise rebuild for
#: every solver it creates (about 0.9 s for SO; a solve creates up to eight):
#: nlpsol's option for each, and the name of the function a solver holds
_DERIVATIVES = {"grad_f": "nlp_grad_f", "jac_g": "nlp_jac_g", "hess_lag": "nlp_hess_l"}


@dataclass
class _Compiled:
    """The NLP ready for IPOPT: symbolic parts expanded to SX once.

    Every stage of a solve uses this one NLP; a stage's schedule changes only
    the bounds (:class:`_Bounds`), so IPOPT's derivatives are generated once.
    """

    prob: OllieProblem
    nlp: dict
    function: ca.Function  # (x, p) -> (f, g), the SX expressions of ``nlp``
    jp: ca.Function
    derivatives: dict[str, ca.Function] = field(default_factory=dict)
    _call: dict | None = field(default=None, repr=False)
    _last: ca.Function | None = field(default=None, repr=False)

    def solver(self, opts: dict) -> ca.Function:
        """An IPOPT solver with ``opts``; the first one's derivatives serve the rest.

        The first solver differentiates the SX expressions. The later ones see
        the NLP as one call of an SX function: nlpsol then has no expression
        graph to sort again (0.4 s per solver for SO; now a few ms), and the
        values are the same function's.
        """
        if self.derivatives:
            solver = ca.nlpsol("ollie", "ipopt", self._wrapped(), {**opts, **self.derivatives})
            # CasADi caches the functions a solver derives (nlp_grad) only while
            # one holds them: keeping the last solver spares the next one 0.3 s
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
        values = {
            "penalty_scale": 0.0 if mode == "smooth" else penalty_scale,
            "friction_smoothing": max(friction_smoothing, 1e-3),
            "smooth_friction": float(mode == "smooth"),
            "unscheduled_contacts": float(mode == "unscheduled"),
        }
        return [values[name] for name in self.prob.parameters]


@dataclass(frozen=True)
class _Bounds:
    """Variable and constraint bounds of one variant of the problem."""

    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray

    @classmethod
    def of(cls, prob: OllieProblem) -> _Bounds:
        V, C = prob.variables, prob.constraints
        return cls(V.lower(), V.upper(), C.lower(), C.upper())


def objective_expression(prob: OllieProblem) -> ca.MX:
    """What IPOPT minimises: the effort (``J_F + J_tau + J_C``) plus the
    complementarity penalty, or, under the height objective, minus the lower
    wheel's peak height [m] plus the effort weighted by
    ``height_effort_weight`` and the penalty."""
    parts = prob.objective_parts
    effort = parts["J_F"] + parts["J_tau"] + parts["J_C"]
    if prob.settings.objective == "height":
        return prob.settings.height_effort_weight * effort - parts["J_H"] + parts["penalty"]
    return effort + parts["penalty"]


def _compile(prob: OllieProblem) -> _Compiled:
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
    return _Compiled(prob, nlp, ca.Function("nlp", [xs, ps], [fs, gs]), jp)


def _scheduled_bounds(full: OllieProblem, schedule: ContactSchedule) -> _Bounds:
    """Bounds of the scheduled variant; it must share the full problem's layout."""
    variant = transcribe(full.params, full.settings, schedule)
    names = [g[0] for g in variant.constraints.groups]
    if (
        variant.variables.size != full.variables.size
        or names != [g[0] for g in full.constraints.groups]
        or variant.constraints.size != full.constraints.size
    ):
        raise RuntimeError("the scheduled problem must differ from the full one in bounds only")
    return _Bounds.of(variant)


def _resplit(prob: OllieProblem, x: np.ndarray) -> np.ndarray:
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


def solve(
    params: SkaterParams,
    settings: ProblemSettings,
    guess: dict[str, np.ndarray] | None = None,
    stages: tuple[Stage, ...] = DEFAULT_STAGES,
    printer: Callable[[str], None] | None = print,
    progress_every: int = 50,
    schedule_guess: dict[str, np.ndarray] | None = None,
) -> SolveResult:
    """Transcribe and solve. ``guess`` defaults to the deterministic sketch.

    The scheduled stages read their contact schedule off ``schedule_guess``
    (default: ``guess``). A perturbed guess should pass the unperturbed
    sketch here: noise of a few centimetres would otherwise open and close
    the wheels' contacts at random nodes of the schedule.

    With the default stages, a cold start first solves the mode-scheduled
    relaxation (contacts read off the guess), then the unscheduled problem
    from there. A warm start (a guess resampled from an earlier solution, see
    :mod:`trajopt.warm_start`) takes the same stages, its schedule read off
    that solution (the unscheduled problem alone did not converge in 2,500
    iterations even from SO's own 60-node reference).
    """
    start = time.perf_counter()
    STOP.check("setup")
    guess = guess if guess is not None else initial_guess(params, settings)
    schedule_guess = schedule_guess if schedule_guess is not None else guess
    full = _compile(transcribe(params, settings))
    STOP.check("setup (building the NLP)")
    # the stages' variants by mode ("unscheduled", "smooth", "coulomb"): bounds only
    bounds = {"unscheduled": _Bounds.of(full.prob)}
    x0 = full.prob.variables.pack(guess)
    timing: dict[str, float] = {"build": time.perf_counter() - start}
    if printer:
        printer(
            f"{settings.manoeuvre}: {full.prob.variables.size} variables, "
            f"{full.prob.constraints.size} constraints"
        )
    lam_x = lam_g = None
    stage_log = []
    iterations = 0
    schedule = None  # read off schedule_guess once, for the first scheduled stage
    previous = None
    best: tuple[np.ndarray, dict, bool] | None = None  # (x, stats, unscheduled)
    scheduled_end: np.ndarray | None = None  # the last scheduled stage's point
    for i, stage in enumerate(stages):
        if stage.skip_if_solved and best is not None and best[2]:
            continue
        coulomb = stage.friction_smoothing == 0
        mode = "unscheduled" if not stage.scheduled else ("coulomb" if coulomb else "smooth")
        if mode not in bounds:
            if schedule is None:
                schedule = schedule_from_guess(params, settings, schedule_guess)
            variant = dataclasses.replace(schedule, coulomb=coulomb)
            bounds[mode] = _scheduled_bounds(full.prob, variant)
        b = bounds[mode]
        opts = _ipopt_options(stage, warm=i > 0)
        kind = (
            "unscheduled"
            if not stage.scheduled
            else (
                "scheduled, Coulomb friction"
                if coulomb
                else f"scheduled, smooth friction {stage.friction_smoothing:g} m/s"
            )
        )
        label = f"stage {i + 1} ({kind})"
        STOP.check(f"{label}, before it started")
        # every stage has the callback: it also ends IPOPT when a stop is asked for
        callback = _Progress(
            "progress",
            x0.size,
            b.lbg.size,
            0,
            full.jp,
            b.lbg,
            b.ubg,
            printer,
            progress_every,
            stage.abort_jp,
        )
        callback.label = label
        opts["iteration_callback"] = callback
        solver = full.solver(opts)
        kwargs = {
            "x0": np.clip(x0, b.lbx, b.ubx),
            "lbx": b.lbx,
            "ubx": b.ubx,
            "lbg": b.lbg,
            "ubg": b.ubg,
            "p": full.parameters(mode, stage.penalty_scale, stage.friction_smoothing),
        }
        # multipliers carry over between stages of one mode only
        if lam_x is not None and mode == previous:
            kwargs.update(lam_x0=lam_x, lam_g0=lam_g)
        t0 = time.perf_counter()
        sol = solver(**kwargs)
        STOP.check(f"{label}, at iteration {callback.iteration}")
        stats = solver.stats()
        x_new = np.asarray(sol["x"]).ravel()
        if stage.scheduled:
            x_new = _resplit(full.prob, x_new)
        iterations += stats["iter_count"]
        for key, value in stats.items():
            if key.startswith("t_wall_"):
                timing[key] = timing.get(key, 0.0) + value
        jp = float(full.jp(x_new))
        status = stats["return_status"]
        if callback.aborted:
            status = f"Diverged (J_P above {stage.abort_jp:g}; stage abandoned)"
        stage_log.append(
            {
                "stage": label,
                "status": status,
                "iterations": stats["iter_count"],
                "J_P": jp,
                # the largest J_P the callback saw: at every iteration of a stage
                # that can be abandoned, else at the printed ones (None: none seen)
                "peak_J_P": callback.peak_jp if callback.seen_jp else None,
                "tol": stage.tol,
                "max_iter": stage.max_iter,
                "wall_time": time.perf_counter() - t0,
            }
        )
        if printer:
            printer(
                f"  {label}: {status} after {stats['iter_count']} "
                f"iterations ({time.perf_counter() - t0:.1f} s), J_P = {jp:.2e}"
            )
        solved_here = (
            bool(stats["success"]) and jp < COMPLEMENTARITY_TOL and (not stage.scheduled or coulomb)
        )
        if solved_here:
            best = (x_new, stats, not stage.scheduled)
        if stage.scheduled:
            scheduled_end = x_new
        # after a failed unscheduled stage the next one restarts from the best
        # solved point, or else from where the scheduled stages ended, not from
        # the failed stage's (diverged) point; no multipliers: they belong to
        # another problem
        restart = best[0] if best is not None else scheduled_end
        if stage.scheduled or solved_here or restart is None:
            x0, lam_x, lam_g, previous = x_new, sol["lam_x"], sol["lam_g"], mode
        else:
            x0, lam_x, lam_g, previous = restart, None, None, None
    if best is not None:
        x0, stats, free_contacts = best
    else:
        free_contacts = True
    prob = full.prob
    V, C = prob.variables, prob.constraints
    x = V.vector()  # the symbolic (MX) variables the problem's expressions use
    values = prob.with_derived(V.unpack(x0))
    parts = prob.objective_parts
    names = ("J_F", "J_tau", "J_C", "J_P", "J_H")
    parts_fun = ca.Function("parts", [x], [parts[k] for k in names])
    jf, jt, jc, jp, jh = (float(v) for v in parts_fun(x0))
    gval = np.asarray(full.function(x0, full.parameters("unscheduled"))[1]).ravel()
    lbg, ubg = bounds["unscheduled"].lbg, bounds["unscheduled"].ubg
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
    success = bool(stats.get("success", False))
    extras_sequence = (
        "optimised"
        if free_contacts
        else "from the sketch (unscheduled stage did not improve on it)"
    )
    return SolveResult(
        problem=prob,
        values=values,
        success=success,
        status=stats.get("return_status", "?"),
        iterations=iterations,
        wall_time=time.perf_counter() - start,
        objective={
            "J_F": jf,
            "J_tau": jt,
            "J_C": jc,
            "J_P": jp,
            "J_H": jh,
            "total": (
                settings.height_effort_weight * (jf + jt + jc) - jh
                if settings.objective == "height"
                else jf + jt + jc
            )
            + settings.alpha * jp,
        },
        max_complementarity=max_comp,
        max_violation=float(viol.max(initial=0.0)),
        worst_violations=C.violations(gval),
        timing=timing,
        stage_log=stage_log,
        extras=extras,
        contact_sequence=extras_sequence,
    )


#: Sketch variations tried in turn when a cold start does not solve: shifts of
#: the sketch's flight peak in nodes. Deterministic: the same inputs always
#: take the same path.
RETRY_SHIFTS = (0, -3, 3)


def solve_cold(
    params: SkaterParams,
    settings: ProblemSettings,
    seed: int | None = None,
    shifts: tuple[int, ...] = RETRY_SHIFTS,
    printer: Callable[[str], None] | None = print,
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
        result = solve(params, settings, guess=guess, printer=printer, schedule_guess=nominal)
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
