"""The feet's approach to the deck (``foot_approach_max``, trajopt.formulation.limits).

The rows bound each foot's velocity along the deck's normal, relative to the
deck point beneath it, at the end of every step. The tests read that velocity
off a shipped reference's own bodies (the foot's and the deck point's
rigid-body velocities), a path that does not go through the transcription.
"""

from __future__ import annotations

import numpy as np
import pytest

from ollie_env.model import FEET
from ollie_env.reference import ReferenceMotion, shipped_reference_path
from tests.helpers import constraint_group, evaluate_rows
from trajopt.formulation.problem import transcribe
from trajopt.formulation.settings import build_settings


def _point_velocity(ref: ReferenceMotion, body: str, point: np.ndarray) -> np.ndarray:
    """(N, 2) world velocity [m/s] of the points ``point`` (N, 2) fixed on ``body``."""
    b = ref.body(body)
    r = point - ref["body_pos"][:, b]
    omega = ref["body_omega"][:, b][:, None]
    return ref["body_vel"][:, b] + omega * np.column_stack([-r[:, 1], r[:, 0]])


def _feet_normal_speed(ref: ReferenceMotion) -> np.ndarray:
    """(N, 2) each foot's velocity along the deck normal relative to the deck [m/s]."""
    out = []
    for foot, leg in (("back_foot", "back_lower_leg"), ("front_foot", "front_lower_leg")):
        c = ref.contact(foot)
        point, normal = ref["contact_point"][:, c], ref["contact_normal"][:, c]
        relative = _point_velocity(ref, leg, point) - _point_velocity(ref, "board", point)
        out.append((relative * normal).sum(axis=1))
    return np.column_stack(out)


def _rows(overrides: dict, ref: ReferenceMotion):
    p, s = build_settings("SO", overrides)
    prob = transcribe(p, s)
    V = prob.variables
    group = constraint_group(prob, "foot_approach")
    if group is None:
        return None
    expr, lo, hi = group
    x = V.pack({"q": ref.arrays["q"].T, "dq": ref.arrays["dq"].T})
    values = V.unpack(x)
    np.testing.assert_allclose(values["q"], ref.arrays["q"].T, atol=1e-12)
    np.testing.assert_allclose(values["dq"], ref.arrays["dq"].T, atol=1e-12)
    return evaluate_rows(prob, expr, x), lo, hi


def test_the_approach_rows_exist_only_with_the_setting():
    ref = ReferenceMotion.load(shipped_reference_path("SO"))
    assert _rows({}, ref) is None
    assert _rows({"foot_approach_max": "1"}, ref) is not None


def test_the_approach_rows_are_the_feet_normal_speed_at_each_steps_end_plus_the_bound():
    ref = ReferenceMotion.load(shipped_reference_path("SO"))
    rows, lo, hi = _rows({"foot_approach_max": "0.5"}, ref)
    speed = _feet_normal_speed(ref)  # (N, 2)
    assert rows.shape == (2, ref.nodes - 1)
    np.testing.assert_allclose(rows, speed[1:].T + 0.5, atol=1e-9)
    assert np.all(lo == 0.0) and np.all(np.isinf(hi))
    # the shipped SO stamps a foot onto the deck faster than 0.5 m/s somewhere
    assert speed[1:].min() < -0.5 and rows.min() < 0


def test_a_bound_that_is_not_a_speed_is_refused():
    with pytest.raises(ValueError, match=r"foot_approach_max must be positive \[m/s\]"):
        build_settings("SO", {"foot_approach_max": "-1"})


def test_with_an_approach_time_the_bound_grows_with_the_feet_gap():
    # -v <= v_max + gap / T at each step's end: the gap is the file's own
    # contact_gap of each foot, the speed its bodies' (not the transcription's)
    ref = ReferenceMotion.load(shipped_reference_path("SO"))
    rows, lo, hi = _rows({"foot_approach_max": "0.5", "foot_approach_time": "0.02"}, ref)
    speed = _feet_normal_speed(ref)
    gap = np.column_stack([ref["contact_gap"][:, ref.contact(f)] for f in FEET])
    np.testing.assert_allclose(rows, speed[1:].T + 0.5 + gap[1:].T / 0.02, atol=1e-9)
    assert np.all(lo == 0.0) and np.all(np.isinf(hi))
    # a foot well clear of the deck gains room: where the gap exceeds 1 cm the
    # row is at least 0.5 m/s looser than without the time
    plain, _, _ = _rows({"foot_approach_max": "0.5"}, ref)
    clear = gap[1:].T > 0.01
    assert clear.any() and np.all(rows[clear] - plain[clear] >= 0.5 - 1e-9)


def test_an_approach_time_without_an_approach_speed_is_refused():
    with pytest.raises(ValueError, match="foot_approach_time needs foot_approach_max"):
        build_settings("SO", {"foot_approach_time": "0.02"})
    with pytest.raises(ValueError, match=r"foot_approach_time must be positive \[s\]"):
        build_settings("SO", {"foot_approach_max": "0.5", "foot_approach_time": "0"})
