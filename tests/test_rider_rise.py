"""The rider's least rise (``rider_rise_min``, trajopt.formulation.limits).

The rows bound the rise of the rider's centre of mass (the board left out,
world frame) from the first node to ``peak_node``; the tests read the rise
off a shipped reference's own bodies, a path that does not go through the
transcription.
"""

from __future__ import annotations

import numpy as np
import pytest

from ollie_env.reference import ReferenceMotion, shipped_reference_path
from tests.helpers import ROLL_OFF, constraint_group, evaluate_rows
from trajopt.formulation.problem import transcribe
from trajopt.formulation.settings import build_settings


def _problem(overrides: dict):
    p, s = build_settings("SO", overrides)
    return transcribe(p, s)


def _rider_height(ref: ReferenceMotion) -> np.ndarray:
    """(N,) height of the rider's centre of mass [m] from the file's body rows."""
    mass, pos = ref.arrays["body_mass"], ref.arrays["body_pos"]
    rider = [i for i, name in enumerate(ref.arrays["body_names"]) if name != "board"]
    return (pos[:, rider, 1] * mass[rider]).sum(axis=1) / mass[rider].sum()


def test_the_rise_rows_exist_only_with_the_setting():
    assert constraint_group(_problem({}), "rider_rise") is None
    assert constraint_group(_problem({"rider_rise_min": "0.2"}), "rider_rise") is not None


@pytest.mark.parametrize("least", [0.05, 0.3])
def test_the_rise_row_is_the_riders_rise_to_the_peak_node_less_the_bound(least):
    ref = ReferenceMotion.load(shipped_reference_path("SO"))
    prob = _problem({"rider_rise_min": str(least)})
    V, s = prob.variables, prob.settings
    expr, lo, hi = constraint_group(prob, "rider_rise")
    x = V.pack({"q": ref.arrays["q"].T})
    np.testing.assert_allclose(V.unpack(x)["q"], ref.arrays["q"].T, atol=1e-12)
    row = float(evaluate_rows(prob, expr, x).item())
    height = _rider_height(ref)
    rise = height[s.peak_node] - height[0]
    assert 0.1 < rise < 0.25  # the shipped SO's rider rises about 23 cm by its peak node
    assert row == pytest.approx(rise - least, abs=1e-9)
    assert np.all(lo == 0.0) and np.all(np.isinf(hi))
    # so the shipped motion meets a 5 cm bound and breaks a 30 cm one
    assert (row >= 0) == (least < rise)


@pytest.mark.parametrize(
    ("manoeuvre", "value", "says"),
    [("SO", "0", "rider_rise_min must be positive [m]"), ("OD", "0.2", "needs a peak_node")],
)
def test_a_rise_that_cannot_be_met_is_refused(manoeuvre, value, says):
    no_pop = ROLL_OFF if manoeuvre == "OD" else {}  # the roll-off OD has no peak node
    with pytest.raises(ValueError, match=says.replace("[", r"\[").replace("]", r"\]")):
        build_settings(manoeuvre, {"rider_rise_min": value, **no_pop})
