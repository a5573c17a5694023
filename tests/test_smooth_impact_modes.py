"""The smooth-friction stages and the tail strike's modes (``smooth_impact_modes``).

In a smooth-friction stage the feet's friction follows the smooth law, so
its complementarity products must not be penalised; the impact's modes (which
contacts take an impulse, which separate) have no smooth law. With
``smooth_impact_modes`` the stage penalises the impact's products alone;
without it, nothing.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from tests.helpers import evaluate_rows
from trajopt.formulation.problem import transcribe
from trajopt.formulation.settings import build_settings
from trajopt.solver.guess import initial_guess
from trajopt.solver.nlp import compile_problem


def _penalty_and_products(impact_modes: bool, mode: str):
    p, s = build_settings("SO", {"smooth_impact_modes": impact_modes})
    full = compile_problem(transcribe(p, s))
    prob = full.prob
    x = prob.variables.vector()
    pars = ca.vertcat(*prob.parameters.values())
    values = prob.variables.unpack(prob.variables.pack(initial_guess(p, s)))
    # a start whose products are all far from complementary: every split
    # variable and impulse at a positive value
    for name in ("slip_pos", "slip_neg", "friction_pos", "friction_neg"):
        values[name] = np.full_like(values[name], 0.3)
    values["impact_normal"] = np.full_like(values["impact_normal"], 0.5)
    values["impact_slip_pos"] = np.full_like(values["impact_slip_pos"], 0.2)
    values["impact_friction_pos"] = np.full_like(values["impact_friction_pos"], 0.1)
    at = prob.variables.pack(values)
    penalty = ca.Function("pen", [x, pars], [prob.objective_parts["penalty"]])
    sums = {name: float(evaluate_rows(prob, e, at).sum()) for name, e in prob.products.items()}
    value = float(penalty(at, full.parameters(mode, 1.0, 0.05)))
    return value, sums, s.alpha


def test_a_smooth_stage_penalises_the_impact_modes_alone():
    value, sums, alpha = _penalty_and_products(True, "smooth")
    assert sums["impact"] > 0 and sums["foot_friction"] > 0  # both far from complementary
    assert value == pytest.approx(alpha * sums["impact"], rel=1e-9)


def test_without_the_setting_a_smooth_stage_penalises_nothing():
    value, _, _ = _penalty_and_products(False, "smooth")
    assert value == 0.0


@pytest.mark.parametrize("impact_modes", [True, False])
def test_the_coulomb_stage_penalises_friction_and_impact_either_way(impact_modes):
    value, sums, alpha = _penalty_and_products(impact_modes, "coulomb")
    assert value == pytest.approx(alpha * (sums["impact"] + sums["foot_friction"]), rel=1e-9)
