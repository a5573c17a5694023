"""Finish an exact-friction stage in the friction modes of a complementary iterate.

The scheduled exact-friction stage (:data:`~trajopt.solver.stages.COULOMB_STAGE`)
keeps Coulomb friction as complementarity (paper eqs. 16-20,
:func:`trajopt.formulation.contacts.coulomb_friction`): at each foot and node
either the foot sticks (no slip, the force anywhere inside the cone) or it
slides (the force on the cone, opposing the slip). At a point where those
products vanish the multipliers of an MPCC need not be unique, and IPOPT can
wander beside such a point until its iteration limit without meeting its dual
tolerance (docs/formulation.md, "An exact-friction stage finished in its
friction modes").

:func:`friction_mode_bounds` reads each loaded foot's mode off such a point
and imposes it by bounds alone: a sticking foot's slip is zero; a sliding
foot's slip keeps its sign, its friction the opposite one, and its cone row
becomes an equality. Every friction product is then zero on the whole
feasible set, so what is left is a smooth NLP on one piece of the
complementarity problem, and :func:`finish_in_friction_modes` solves it from
that point. Its solution is feasible for the exact-friction stage, with its
products exactly zero.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np

from trajopt.formulation.nlp_blocks import DecisionVariables
from trajopt.formulation.ollie_problem import OllieProblem
from trajopt.solver.nlp import Bounds, CompiledNLP, Harvest, StageOutcome
from trajopt.solver.stages import Stage, stage_label


class StagedRun(Protocol):
    """What the finish uses of a staged solve
    (:class:`trajopt.solver.solve.StagedSolve`, which imports this module):
    the compiled NLP, where the next stage starts, and its stage runner."""

    full: CompiledNLP

    def bounds_for(self, stage: Stage) -> Bounds: ...

    def start_from(self, x: np.ndarray) -> None: ...

    def run_and_advance(
        self,
        index: int,
        stage: Stage,
        run_as: Stage | None = None,
        label: str | None = None,
        bounds: Bounds | None = None,
    ) -> StageOutcome: ...

    def restart_from_harvest(self, index: int, stage: Stage, harvest: Harvest) -> StageOutcome: ...


#: m/s: a loaded foot that slips less than this at a complementary point sticks
STICK_SLIP = 1e-4
#: iteration limit of the finish: from a complementary point a smooth NLP
#: either converges quickly or not at all (docs/formulation.md)
FINISH_MAX_ITER = 500


@dataclasses.dataclass(frozen=True)
class FrictionModes:
    """Each foot's friction mode at each node, read off a point: (2, N) masks,
    back foot then front foot; a node in none of them carries no load."""

    stick: np.ndarray
    slide_forward: np.ndarray  # slip > 0 along the deck, friction pushes back
    slide_back: np.ndarray  # slip < 0, friction pushes forward

    def counts(self) -> dict[str, int]:
        """How many foot-nodes are in each mode (for the stage log)."""
        return {
            "stick": int(self.stick.sum()),
            "slide_forward": int(self.slide_forward.sum()),
            "slide_back": int(self.slide_back.sum()),
        }


def read_friction_modes(
    variables: DecisionVariables, ubx: np.ndarray, x: np.ndarray, stick_slip: float = STICK_SLIP
) -> FrictionModes:
    """The friction modes of point ``x`` under upper bounds ``ubx``: a foot
    is loaded where its normal force may act (its upper bound is positive),
    and it sticks or slides by its slip [m/s] at ``x``."""
    values, upper = variables.unpack(x), variables.unpack(ubx)
    loaded = upper["foot_normal"] > 0
    slip = values["slip_pos"] - values["slip_neg"]
    sticks = np.abs(slip) < stick_slip
    slides = loaded & ~sticks
    return FrictionModes(loaded & sticks, slides & (slip > 0), slides & (slip < 0))


def friction_mode_bounds(prob: OllieProblem, bounds: Bounds, modes: FrictionModes) -> Bounds:
    """``bounds`` (the exact-friction stage's) with ``modes`` imposed: the
    friction complementarity then holds by bounds alone (module docstring).
    A foot that carries no load keeps no friction."""
    V, C = prob.variables, prob.constraints
    lower, upper = V.unpack(bounds.lbx.copy()), V.unpack(bounds.ubx.copy())
    unloaded = ~(modes.stick | modes.slide_forward | modes.slide_back)
    for name, zero in (
        ("slip_pos", modes.stick | modes.slide_back),
        ("slip_neg", modes.stick | modes.slide_forward),
        ("friction_pos", modes.slide_forward | unloaded),
        ("friction_neg", modes.slide_back | unloaded),
    ):
        lower[name] = np.where(zero, 0.0, lower[name])
        upper[name] = np.where(zero, 0.0, upper[name])
    ubg = bounds.ubg.copy()
    cone = C.slice_of("friction_cone")
    on_cone = (modes.slide_forward | modes.slide_back).ravel(order="F")
    ubg[cone] = np.where(on_cone, bounds.lbg[cone], ubg[cone])
    return Bounds(V.flat(lower), V.flat(upper), bounds.lbg.copy(), ubg)


def finish_in_friction_modes(
    run: StagedRun, index: int, stage: Stage, harvest: Harvest, source: str = "its"
) -> StageOutcome:
    """Run exact-friction stage ``index``, which ended unsolved after its
    restart, once more from ``harvest`` (its best complementary, feasible
    iterate, passed by ``source``: "its" run or "its restart's") with that
    iterate's friction modes fixed (:func:`friction_mode_bounds`), warm and
    without multipliers; record it as the stage (:meth:`StagedSolve.advance`)."""
    base = run.bounds_for(stage)
    modes = read_friction_modes(run.full.prob.variables, base.ubx, harvest.x)
    bounds = friction_mode_bounds(run.full.prob, base, modes)
    run.start_from(harvest.x)
    label = (
        f"{stage_label(index, stage)}, finished in the friction modes of "
        f"{source} iteration {harvest.iteration}"
    )
    again = dataclasses.replace(stage, warm_first=True, max_iter=FINISH_MAX_ITER)
    outcome = run.run_and_advance(index, stage, run_as=again, label=label, bounds=bounds)
    # the same dict as the stage log's entry
    outcome.log.update(friction_modes=modes.counts(), harvest_iteration=harvest.iteration)
    return outcome


def rescue_exact_friction(
    run: StagedRun, index: int, stage: Stage, harvest: Harvest
) -> StageOutcome:
    """What follows exact-friction stage ``index`` when it ends unsolved,
    having passed the complementary, feasible iterate ``harvest``: the stage
    once more from there (:meth:`StagedSolve.restart_from_harvest`), and should
    that fail too, its finish in the friction modes of the better (by the
    objective without the penalty) of the two runs' best such iterates."""
    outcome = run.restart_from_harvest(index, stage, harvest)
    if outcome.solved:
        return outcome
    if outcome.harvest is not None and outcome.harvest.objective < harvest.objective:
        return finish_in_friction_modes(run, index, stage, outcome.harvest, "its restart's")
    return finish_in_friction_modes(run, index, stage, harvest, "its")
