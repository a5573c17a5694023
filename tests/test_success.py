"""The ollie success metric on hand-built episodes."""

from __future__ import annotations

import numpy as np

from ollie_env.success import ollie_outcome

REF_PEAK = 0.40  # m


def wheel_gaps(peak: float, land: float = 0.0, n: int = 40) -> np.ndarray:
    """Both wheels rise to ``peak`` and come down to ``land`` (m)."""
    rise = np.sin(np.linspace(0, np.pi, n)) * peak
    rise[-5:] = land
    return np.column_stack([rise, rise * 1.05])


def test_a_clean_ollie_succeeds():
    outcome = ollie_outcome(wheel_gaps(0.3), np.array([0.0, 0.001]), np.pi / 2, REF_PEAK)
    assert outcome.success
    assert outcome.peak_wheel_height == np.max(wheel_gaps(0.3)[:, 0])
    assert abs(outcome.height_ratio - outcome.peak_wheel_height / REF_PEAK) < 1e-12


def test_too_low_fails():
    outcome = ollie_outcome(wheel_gaps(0.15), np.zeros(2), np.pi / 2, REF_PEAK)
    assert outcome.airborne and outcome.landed and not outcome.success


def test_one_wheel_on_the_ground_is_not_airborne():
    gaps = wheel_gaps(0.3)
    gaps[:, 0] = 0.0  # back wheel never leaves
    outcome = ollie_outcome(gaps, np.zeros(2), np.pi / 2, REF_PEAK)
    assert not outcome.airborne and not outcome.success


def test_not_landed_on_the_wheels_fails():
    outcome = ollie_outcome(wheel_gaps(0.3, land=0.05), np.zeros(2), np.pi / 2, REF_PEAK)
    assert not outcome.landed and not outcome.success


def test_rider_off_the_board_or_fallen_fails():
    off = ollie_outcome(wheel_gaps(0.3), np.array([0.0, 0.2]), np.pi / 2, REF_PEAK)
    assert not off.on_board and not off.success
    tilted = ollie_outcome(wheel_gaps(0.3), np.zeros(2), np.radians(40), REF_PEAK)
    assert not tilted.upright and not tilted.success
    fell = ollie_outcome(wheel_gaps(0.3), np.zeros(2), np.pi / 2, REF_PEAK, fell=True)
    assert not fell.success


def test_outcome_parts_are_plain_booleans():
    outcome = ollie_outcome(wheel_gaps(0.3), np.zeros(2), np.pi / 2, REF_PEAK)
    for part in ("airborne", "landed", "on_board", "upright"):
        assert type(getattr(outcome, part)) is bool
