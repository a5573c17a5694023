"""Did an ollie succeed? One definition for the check, the environment and training.

An ollie succeeded when the board left the ground with both wheels, its lowest
wheel rose to at least ``height_fraction`` of the reference's peak wheel height,
it ended on its wheels, and the rider ended on the board, upright.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

AIRBORNE_GAP = 2e-3  # m: both wheels above this count as airborne
LANDED_GAP = 5e-3  # m: both wheels below this at the end count as landed
ON_BOARD_GAP = 0.02  # m: each foot within this of the deck at the end
UPRIGHT_TOLERANCE = np.radians(30.0)  # rad: torso from vertical at the end
HEIGHT_FRACTION = 0.5  # of the reference's peak wheel height


@dataclass(frozen=True)
class OllieOutcome:
    """The parts of an ollie's success, and the whole."""

    airborne: bool
    peak_wheel_height: float  # m, highest of the lower wheel's height
    height_ratio: float  # peak_wheel_height / reference's peak
    landed: bool
    on_board: bool
    upright: bool

    @property
    def success(self) -> bool:
        return (
            self.airborne
            and self.height_ratio >= HEIGHT_FRACTION
            and self.landed
            and self.on_board
            and self.upright
        )


def ollie_outcome(
    wheel_gap: np.ndarray,
    final_foot_gap: np.ndarray,
    final_torso_angle: float,
    reference_peak: float,
    fell: bool = False,
) -> OllieOutcome:
    """Judge a motion.

    ``wheel_gap`` (T, 2): each wheel's height above the ground beneath it [m],
    over the motion; ``final_foot_gap`` (2,): each foot's height above the deck
    at the end [m]; ``final_torso_angle``: the torso's world angle at the end
    [rad, pi/2 is upright]; ``reference_peak``: the reference's peak height of
    the lower wheel [m]. ``fell`` (the rider fell before the end) fails
    ``upright`` and ``on_board``.
    """
    wheel_gap = np.asarray(wheel_gap, dtype=float)
    lower = np.min(wheel_gap, axis=1)
    peak = float(np.max(lower)) if len(lower) else 0.0
    airborne = bool(np.any(lower > AIRBORNE_GAP))
    landed = bool(len(lower) and np.all(wheel_gap[-1] < LANDED_GAP))
    on_board = bool(np.all(np.abs(np.asarray(final_foot_gap)) < ON_BOARD_GAP)) and not fell
    upright = bool(abs(float(final_torso_angle) - np.pi / 2) < UPRIGHT_TOLERANCE) and not fell
    return OllieOutcome(airborne, peak, peak / max(reference_peak, 1e-9), landed, on_board, upright)
