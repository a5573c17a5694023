"""Task-space features of a body state, computed the same way for a reference and the simulator.

A *body state* is every body's centre-of-mass position (B, 2), angle (B,),
velocity (B, 2) and angular velocity (B,) in the world frame (x forward, y
up, SI units), in ``BODY_NAMES`` order, optionally with a leading time axis.
"""

from __future__ import annotations

import math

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


def rider_com_weights(params: SkaterParams) -> np.ndarray:
    """Weights (B,) whose product with body positions (B, 2) is the rider's centre of mass."""
    masses = np.array(params.body_masses())
    masses[BOARD] = 0.0
    return masses / masses.sum()


def rider_com(params: SkaterParams, pos: np.ndarray) -> np.ndarray:
    """The rider's centre of mass (board excluded), world frame (..., 2) [m]."""
    return np.einsum("b,...bj->...j", rider_com_weights(params), pos)


def joint_coordinates(
    params: SkaterParams, pos: np.ndarray, angle: np.ndarray, vel: np.ndarray, omega: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The five joint coordinates (``JOINT_DOFS``) and their rates from one body state.

    Torso angle relative to the pelvis, each hip angle (upper leg relative to
    the pelvis, plus pi/2) [rad] and each leg extension [m], and their rates.
    Scalar arithmetic: this runs every environment step.
    """
    pos, vel = pos.tolist(), vel.tolist()
    angle, omega = angle.tolist(), omega.tolist()
    th_p, w_p = angle[PELVIS], omega[PELVIS]
    (px, py), (pvx, pvy) = pos[PELVIS], vel[PELVIS]
    half = params.pelvis_length / 2
    q = [angle[TORSO] - th_p]
    dq = [omega[TORSO] - w_p]
    for upper, lower, sign in ((3, 4, -1.0), (5, 6, 1.0)):
        q.append(angle[upper] - th_p + math.pi / 2)
        dq.append(omega[upper] - w_p)
        ax, ay = sign * half * math.cos(th_p), sign * half * math.sin(th_p)
        hip_vx, hip_vy = pvx - w_p * ay, pvy + w_p * ax
        ux, uy = math.cos(angle[upper]), math.sin(angle[upper])
        rx, ry = pos[lower][0] - px - ax, pos[lower][1] - py - ay
        q.append(rx * ux + ry * uy - params.lower_leg_length / 2)
        dq.append(
            (vel[lower][0] - hip_vx) * ux
            + (vel[lower][1] - hip_vy) * uy
            + omega[upper] * (-rx * uy + ry * ux)
        )
    return np.array(q), np.array(dq)


def contact_geometry(params: SkaterParams, ground, pos: np.ndarray, angle: np.ndarray) -> dict:
    """Contact-point geometry of one body state (the model's contact points).

    ``wheel_gap`` (2,): each wheel's contact point above the ground beneath it
    [m]; ``tail_gap``, ``nose_gap``: the deck ends' heights above the ground
    [m]; ``feet_deck`` (2, 2): each foot point in the deck frame [m].
    Scalar arithmetic: this runs every environment step.
    """
    bx, by = pos[BOARD].tolist()
    c, s = math.cos(angle[BOARD]), math.sin(angle[BOARD])
    half_wb, half_deck = params.wheelbase / 2, params.deck_length / 2
    gaps = []
    for lx, ly in (
        (-half_wb, -params.ground_clearance),
        (half_wb, -params.ground_clearance),
        (-half_deck, 0.0),
        (half_deck, 0.0),
    ):
        x, y = bx + c * lx - s * ly, by + s * lx + c * ly
        gaps.append(y - ground.level_at(x))
    half_leg = params.lower_leg_length / 2
    feet = []
    for leg in LOWER_LEGS:
        a = float(angle[leg])
        fx = pos[leg, 0] + half_leg * math.cos(a) - bx
        fy = pos[leg, 1] + half_leg * math.sin(a) - by
        feet.append((c * fx + s * fy, -s * fx + c * fy))
    return {
        "wheel_gap": np.array(gaps[:2]),
        "tail_gap": gaps[2],
        "nose_gap": gaps[3],
        "feet_deck": np.array(feet),
    }
