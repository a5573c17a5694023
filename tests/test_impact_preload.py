"""``impact_foot_preload``: a foot takes part in the tail strike's impact only
if it pressed on the deck with the preload over the step into it."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ollie_env.reference import ReferenceMotion
from tests.helpers import PREVIOUS_SO
from trajopt.formulation.impact import FOOT_ROWS
from trajopt.formulation.problem import transcribe
from trajopt.formulation.settings import ProblemSettings, build_settings
from trajopt.outputs.audit import audit
from trajopt.solver.guess import initial_guess


def _preload_rows(prob, values: dict) -> tuple[np.ndarray, np.ndarray]:
    """The ``impact_preload`` constraint rows (>= 0 holds) and the feet's impact products."""
    x = prob.variables.pack(values)
    rows = [expr for name, expr, _, _ in prob.constraints.groups if name == "impact_preload"]
    f = ca.Function("f", [prob.variables.vector()], [ca.vertcat(*rows), prob.products["impact"]])
    bound, products = (np.asarray(v).ravel() for v in f(x))
    return bound, products[-2:]


def test_an_unloaded_foot_cannot_take_an_impulse_and_a_loaded_one_can():
    preload = 100.0  # N
    p, s = build_settings("SO", {"impact_foot_preload": preload})
    prob = transcribe(p, s)
    k, share = s.pop_node, preload / p.body_weight  # the preload in BW
    values = prob.variables.unpack(prob.variables.pack(initial_guess(p, s)))
    values["impact_normal"] = np.array(values["impact_normal"], dtype=float)
    values["impact_normal"][list(FOOT_ROWS)] = 0.1  # both feet take an impulse

    # unloaded before the strike: the bound forces the shortfall up, so the product is positive
    values["foot_normal"] = np.array(values["foot_normal"], dtype=float)
    values["foot_normal"][:, k - 1] = 0.0
    values["impact_preload_short"] = np.full((2, 1), share)
    bound, products = _preload_rows(prob, values)
    assert np.all(bound >= -1e-12)
    assert np.all(products >= 0.1 * share * (1 - 1e-9))
    values["impact_preload_short"] = np.full((2, 1), 0.5 * share)  # a smaller shortfall breaks it
    assert np.all(_preload_rows(prob, values)[0] < 0)

    # loaded with twice the preload: no shortfall is needed, and the impulse is free
    values["foot_normal"][:, k - 1] = 2 * share
    values["impact_preload_short"] = np.zeros((2, 1))
    bound, products = _preload_rows(prob, values)
    assert np.all(bound > 0) and np.allclose(products, 0.0)


def test_without_the_setting_there_is_no_preload_rule():
    p, s = build_settings("SO", {})
    prob = transcribe(p, s)
    assert "impact_preload_short" not in prob.variables
    assert all(name != "impact_preload" for name, *_ in prob.constraints.groups)


def test_bad_preload_is_a_clear_error():
    with pytest.raises(ValueError, match="impact_foot_preload must be positive"):
        ProblemSettings(impact_foot_preload=0.0)


def test_the_audit_flags_a_foot_impulse_without_the_preload():
    """The previous SO reference strikes with the front foot on the deck,
    pressing it the step before (tens of newtons): a foot impulse there passes
    a preload below that load and fails one above it, by the share of the
    preload missing."""
    ref = ReferenceMotion.load(PREVIOUS_SO)
    k = int(ref["impact_nodes"][0])
    names = [str(n) for n in ref["contact_names"]]
    front = names.index("front_foot")
    load = ref["contact_force"][k - 1, front] @ ref["contact_normal"][k - 1, front]
    assert 20.0 < load < 200.0 and abs(ref["contact_gap"][k, front]) < 1e-9
    low, high = 0.5 * load, 2.0 * load
    assert np.abs(ref["impact_impulse"][0, 4:]).max() < 1e-6  # no foot takes part

    def preload_error(preload: float, foot_impulse: float) -> float:
        arrays = dict(ref.arrays)
        impulse = arrays["impact_impulse"].copy()
        impulse[0, front] = foot_impulse * ref["contact_normal"][k, front]
        arrays["impact_impulse"] = impulse
        settings = {**ref.meta["settings"], "impact_foot_preload": preload}
        return audit(ReferenceMotion(arrays, {**ref.meta, "settings": settings})).errors[
            "impact_preload"
        ]

    assert preload_error(high, 0.0) < 1e-6  # no foot impulse: nothing to flag
    # 3 N s with (high - load) / high of the preload missing
    assert preload_error(high, 3.0) == pytest.approx(3.0 * (high - load) / high, rel=1e-6)
    assert preload_error(low, 3.0) < 1e-6  # the front foot pressed with more
