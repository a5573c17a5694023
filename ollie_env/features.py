"""Task-space features of a body state, computed the same way for a reference and the simulator.

A *body state* is every body's centre-of-mass position (B, 2), angle (B,),
velocity (B, 2) and angular velocity (B,) in the world frame (x forward, y
up, SI units), in ``BODY_NAMES`` order, optionally with a leading time axis.
"""

from __future__ import annotations

import numpy as np

from .model import BODY_NAMES, SkaterParams

BOARD = BODY_NAMES.index("board")
PELVIS = BODY_NAMES.index("pelvis")
TORSO = BODY_NAMES.index("torso")
LOWER_LEGS = (BODY_NAMES.index("back_lower_leg"), BODY_NAMES.index("front_lower_leg"))
RIDER = tuple(i for i, name in enumerate(BODY_NAMES) if name != "board")


def feet_world(params: SkaterParams, pos: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Foot points (the far ends of the lower legs) in the world frame: (..., 2, 2) [m]."""
    half = params.lower_leg_length / 2
    legs = list(LOWER_LEGS)
    a = angle[..., legs]
    return pos[..., legs, :] + half * np.stack([np.cos(a), np.sin(a)], axis=-1)


def to_deck_frame(points: np.ndarray, board_pos: np.ndarray, board_angle: np.ndarray) -> np.ndarray:
    """World points (..., K, 2) in the deck frame [m]: x along the deck, y along its normal."""
    rel = points - board_pos[..., None, :]
    c, s = np.cos(board_angle)[..., None], np.sin(board_angle)[..., None]
    return np.stack([c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1]], -1)


def feet_deck(params: SkaterParams, pos: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Foot points in the deck frame (..., 2, 2) [m]."""
    return to_deck_frame(feet_world(params, pos, angle), pos[..., BOARD, :], angle[..., BOARD])


def rider_com(params: SkaterParams, pos: np.ndarray) -> np.ndarray:
    """The rider's centre of mass (board excluded), world frame (..., 2) [m]."""
    masses = np.array(params.body_masses())[list(RIDER)]
    return np.einsum("b,...bj->...j", masses, pos[..., list(RIDER), :]) / masses.sum()
