"""Shared test fixtures: a format-valid reference without running a solve."""

from __future__ import annotations

import numpy as np

from trajopt.formulation.problem import transcribe
from trajopt.formulation.settings import build_settings
from trajopt.outputs.export import reference_from_values
from trajopt.solver.guess import initial_guess


def sketch_reference(manoeuvre: str = "SO"):
    """The kinematic sketch exported as a reference (valid format, not a solution)."""
    p, s = build_settings(manoeuvre, {})
    prob = transcribe(p, s)
    values = prob.with_derived(prob.variables.unpack(prob.variables.pack(initial_guess(p, s))))
    return reference_from_values(p, s, values, {"status": "sketch"})


def arrays_equal(a, b) -> bool:
    return set(a) == set(b) and all(np.array_equal(a[k], b[k]) for k in a)
