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


def state_rows(
    pos: np.ndarray, angle: np.ndarray, vel: np.ndarray, omega: np.ndarray
) -> list[list[float]]:
    """One body state as rows ``[x, y, angle, vx, vy, omega]`` per body (Python floats)."""
    return np.column_stack([pos, angle, vel, omega]).tolist()


def joint_coordinates_of_rows(
    params: SkaterParams, rows: list[list[float]]
) -> tuple[list[float], list[float]]:
    """The five joint coordinates (``JOINT_DOFS``) and their rates from state rows.

    ``rows`` as from :func:`state_rows`. Torso angle relative to the pelvis,
    each hip angle (upper leg relative to the pelvis, plus pi/2) [rad] and
    each leg extension [m], and their rates [rad/s, m/s]. Scalar arithmetic:
    this runs every environment step.
    """
    px, py, th_p, pvx, pvy, w_p = rows[PELVIS]
    half = params.pelvis_length / 2
    torso = rows[TORSO]
    q = [torso[2] - th_p]
    dq = [torso[5] - w_p]
    for upper, lower, sign in ((3, 4, -1.0), (5, 6, 1.0)):
        _, _, th_u, _, _, w_u = rows[upper]
        lx, ly, _, lvx, lvy, _ = rows[lower]
        q.append(th_u - th_p + math.pi / 2)
        dq.append(w_u - w_p)
        ax, ay = sign * half * math.cos(th_p), sign * half * math.sin(th_p)
        hip_vx, hip_vy = pvx - w_p * ay, pvy + w_p * ax
        ux, uy = math.cos(th_u), math.sin(th_u)
        rx, ry = lx - px - ax, ly - py - ay
        q.append(rx * ux + ry * uy - params.lower_leg_length / 2)
        dq.append((lvx - hip_vx) * ux + (lvy - hip_vy) * uy + w_u * (-rx * uy + ry * ux))
    return q, dq


def joint_coordinates(
    params: SkaterParams, pos: np.ndarray, angle: np.ndarray, vel: np.ndarray, omega: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`joint_coordinates_of_rows` of one body state, as arrays (5,) and (5,)."""
    q, dq = joint_coordinates_of_rows(params, state_rows(pos, angle, vel, omega))
    return np.array(q), np.array(dq)


def contact_geometry_of_rows(
    params: SkaterParams, ground, rows: list[list[float]]
) -> tuple[list[float], list[tuple[float, float]]]:
    """Contact-point geometry from state rows (:func:`state_rows`), as Python floats.

    Returns the heights above the ground beneath them [m] of the back and
    front wheels' contact points, the tail and the nose (4,), and each foot
    point in the deck frame [(along, normal), (along, normal)] [m].
    """
    bx, by, th_b = rows[BOARD][:3]
    c, s = math.cos(th_b), math.sin(th_b)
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
        x, y, a = rows[leg][:3]
        fx = x + half_leg * math.cos(a) - bx
        fy = y + half_leg * math.sin(a) - by
        feet.append((c * fx + s * fy, -s * fx + c * fy))
    return gaps, feet


def contact_geometry(params: SkaterParams, ground, pos: np.ndarray, angle: np.ndarray) -> dict:
    """Contact-point geometry of one body state (the model's contact points).

    ``wheel_gap`` (2,): each wheel's contact point above the ground beneath it
    [m]; ``tail_gap``, ``nose_gap``: the deck ends' heights above the ground
    [m]; ``feet_deck`` (2, 2): each foot point in the deck frame [m].
    """
    rows = np.column_stack([pos, angle]).tolist()
    gaps, feet = contact_geometry_of_rows(params, ground, rows)
    return {
        "wheel_gap": np.array(gaps[:2]),
        "tail_gap": gaps[2],
        "nose_gap": gaps[3],
        "feet_deck": np.array(feet),
    }
