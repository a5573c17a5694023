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


def joint_coordinates(
    params: SkaterParams, pos: np.ndarray, angle: np.ndarray, vel: np.ndarray, omega: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The five joint coordinates (``JOINT_DOFS``) and their rates from one body state.

    Torso angle relative to the pelvis, each hip angle (upper leg relative to
    the pelvis, plus pi/2) [rad] and each leg extension [m], and their rates.
    """
    q, dq = np.zeros(5), np.zeros(5)
    pelvis = PELVIS
    q[0] = angle[TORSO] - angle[pelvis]
    dq[0] = omega[TORSO] - omega[pelvis]
    c, s = np.cos(angle[pelvis]), np.sin(angle[pelvis])
    half = params.pelvis_length / 2
    for i, (upper, lower, sign) in enumerate(((3, 4, -1.0), (5, 6, 1.0))):
        q[1 + 2 * i] = angle[upper] - angle[pelvis] + np.pi / 2
        dq[1 + 2 * i] = omega[upper] - omega[pelvis]
        arm = sign * half * np.array([c, s])
        hip = pos[pelvis] + arm
        hip_vel = vel[pelvis] + omega[pelvis] * np.array([-arm[1], arm[0]])
        axis = np.array([np.cos(angle[upper]), np.sin(angle[upper])])
        rel = pos[lower] - hip
        q[2 + 2 * i] = rel @ axis - params.lower_leg_length / 2
        dq[2 + 2 * i] = (vel[lower] - hip_vel) @ axis + omega[upper] * (
            rel @ np.array([-axis[1], axis[0]])
        )
    return q, dq


def contact_geometry(params: SkaterParams, ground, pos: np.ndarray, angle: np.ndarray) -> dict:
    """Contact-point geometry of one body state (the model's contact points).

    ``wheel_gap`` (2,): each wheel's contact point above the ground beneath it
    [m]; ``tail_gap``, ``nose_gap``: the deck ends' heights above the ground
    [m]; ``feet_deck`` (2, 2): each foot point in the deck frame [m].
    """
    c, s = np.cos(angle[BOARD]), np.sin(angle[BOARD])
    half_wb, half_deck = params.wheelbase / 2, params.deck_length / 2
    local = np.array(
        [
            [-half_wb, -params.ground_clearance],
            [half_wb, -params.ground_clearance],
            [-half_deck, 0.0],
            [half_deck, 0.0],
        ]
    )
    world = pos[BOARD] + local @ np.array([[c, s], [-s, c]])
    gaps = world[:, 1] - ground.height_at(world[:, 0])
    return {
        "wheel_gap": gaps[:2],
        "tail_gap": float(gaps[2]),
        "nose_gap": float(gaps[3]),
        "feet_deck": feet_deck(params, pos, angle),
    }
