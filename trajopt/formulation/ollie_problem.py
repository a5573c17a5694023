"""The NLP of one manoeuvre as data: variables, constraints, objective parts.

:func:`trajopt.formulation.problem.transcribe` fills one; the impact map, the solver and
the export read it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ollie_env.model import SkaterParams
from trajopt.formulation.design import BoardDesign
from trajopt.formulation.nlp_blocks import Constraints, DecisionVariables
from trajopt.formulation.settings import ProblemSettings


@dataclass
class OllieProblem:
    """The NLP of one manoeuvre: variables, constraints, objective parts."""

    params: SkaterParams
    settings: ProblemSettings
    variables: DecisionVariables = field(default_factory=DecisionVariables)
    constraints: Constraints = field(default_factory=Constraints)
    products: dict[str, ca.MX] = field(default_factory=dict)
    objective_parts: dict[str, ca.MX] = field(default_factory=dict)
    extra_outputs: dict[str, ca.MX] = field(default_factory=dict)
    #: per-node quantities that are expressions, not variables: "acc" (NQ, N) [g]
    derived: dict[str, ca.MX] = field(default_factory=dict)
    #: NLP parameters (changed between stages without rebuilding the solver)
    parameters: dict[str, ca.MX] = field(
        default_factory=lambda: {
            "penalty_scale": ca.MX.sym("penalty_scale"),
            "friction_smoothing": ca.MX.sym("friction_smoothing"),
            # 1 where friction follows the smooth law, 0 elsewhere
            "smooth_friction": ca.MX.sym("smooth_friction"),
            # 1: the wheel, step, foot-contact and hard-stop products are
            # penalised (unscheduled contacts); 0: a schedule fixes them
            "unscheduled_contacts": ca.MX.sym("unscheduled_contacts"),
        }
    )

    #: the board design (None: the board is fixed), see :mod:`trajopt.formulation.design`
    design: BoardDesign | None = None
    #: the params the per-node functions are built from (SX design symbols)
    node_params: Any = None
    #: the params for expressions written in the NLP's graph (MX design variable)
    model: Any = None
    #: extra arguments of every per-node function call: the design variable, or none
    design_args: list = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.node_params is None:
            self.node_params = self.params
        if self.model is None:
            self.model = self.params

    @property
    def bw(self) -> float:
        return self.params.body_weight

    def designed_params(self, values: dict[str, np.ndarray]) -> SkaterParams:
        """The solution's board: the base params with the design's values."""
        if self.design is None:
            return self.params
        return self.design.params(values["design"])

    def with_derived(self, values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``values`` (variable blocks by name) with the :attr:`derived` quantities added."""
        derived = ca.Function("derived", [self.variables.vector()], list(self.derived.values()))
        outputs = derived.call([self.variables.pack(values)])
        return {**values, **{n: np.asarray(v) for n, v in zip(self.derived, outputs)}}
