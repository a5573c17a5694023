"""Planar kinematics of the board and rider, written once in CasADi.

The same expressions serve the optimizer (symbolic), the reference writer and
the simulator (numeric, through compiled :class:`casadi.Function` objects), so
the two sides cannot disagree about where a body or a contact point is.

Frames: world frame x forward, y up. The deck frame has its origin at the deck
centre, axis ``e_s = (cos th_s, sin th_s)`` along the deck toward the nose and
normal ``n_s = (-sin th_s, cos th_s)`` pointing up out of the grip tape.
Leg angles are measured from the pelvis's downward normal: a hip angle of 0
points the leg straight down from a level pelvis.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from .model import BODY_NAMES, NQ, SkaterParams


def _unit(angle):
    return ca.vertcat(ca.cos(angle), ca.sin(angle))


def _normal(angle):
    return ca.vertcat(-ca.sin(angle), ca.cos(angle))


@dataclass(frozen=True)
class BodyFrames:
    """World position of each body's centre of mass and its absolute angle."""

    positions: list  # per body, a 2-vector [m]
    angles: list  # per body, a scalar [rad]


def board_point(q, along: float, normal: float):
    """World position of the board point at deck coordinates (along, normal) [m]."""
    c = ca.vertcat(q[0], q[1])
    return c + along * _unit(q[2]) + normal * _normal(q[2])


def hips(q, p: SkaterParams):
    """World positions of the back and front hips [m]."""
    c = ca.vertcat(q[3], q[4])
    half = 0.5 * p.pelvis_length * _unit(q[5])
    return c - half, c + half


def leg_direction(q, hip_angle_index: int):
    """Unit vector from hip to foot for the leg whose hip angle is ``q[index]``."""
    return _unit(q[5] + q[hip_angle_index] - ca.pi / 2)


def feet(q, p: SkaterParams):
    """World positions of the back and front feet (far ends of the lower legs) [m]."""
    hb, hf = hips(q, p)
    fb = hb + (q[8] + p.lower_leg_length) * leg_direction(q, 7)
    ff = hf + (q[10] + p.lower_leg_length) * leg_direction(q, 9)
    return fb, ff


def body_frames(q, p: SkaterParams) -> BodyFrames:
    """Centre-of-mass positions and absolute angles, in ``BODY_NAMES`` order."""
    pelvis = ca.vertcat(q[3], q[4])
    torso_angle = q[5] + q[6]
    torso = pelvis + 0.5 * p.torso_length * _unit(torso_angle)
    hb, hf = hips(q, p)
    db, df = leg_direction(q, 7), leg_direction(q, 9)
    positions = [
        ca.vertcat(q[0], q[1]),
        torso,
        pelvis,
        hb + 0.5 * p.upper_leg_length * db,
        hb + (q[8] + 0.5 * p.lower_leg_length) * db,
        hf + 0.5 * p.upper_leg_length * df,
        hf + (q[10] + 0.5 * p.lower_leg_length) * df,
    ]
    leg_b = q[5] + q[7] - ca.pi / 2
    leg_f = q[5] + q[9] - ca.pi / 2
    angles = [q[2], torso_angle, q[5], leg_b, leg_b, leg_f, leg_f]
    assert len(positions) == len(BODY_NAMES)
    return BodyFrames(positions, angles)


def ground_points(q, p: SkaterParams):
    """World positions of back wheel, front wheel, tail and nose [m] (``GROUND_POINTS``)."""
    half_wb, half_deck = 0.5 * p.wheelbase, 0.5 * p.deck_length
    return [
        board_point(q, -half_wb, -p.ground_clearance),
        board_point(q, half_wb, -p.ground_clearance),
        board_point(q, -half_deck, 0.0),
        board_point(q, half_deck, 0.0),
    ]


def to_deck_frame(q, world_point):
    """Deck-frame coordinates (along, above) of a world point [m]."""
    rel = world_point - ca.vertcat(q[0], q[1])
    return ca.dot(rel, _unit(q[2])), ca.dot(rel, _normal(q[2]))


def deck_axes(q):
    """Deck tangent ``e_s`` and normal ``n_s`` (world frame unit vectors)."""
    return _unit(q[2]), _normal(q[2])


def centre_of_mass(q, p: SkaterParams, rider_only: bool = True):
    """Centre of mass of the rider (or rider and board) in the world frame [m]."""
    frames = body_frames(q, p)
    masses = p.body_masses()
    start = 1 if rider_only else 0
    total = sum(masses[start:])
    acc = 0
    for pos, m in zip(frames.positions[start:], masses[start:]):
        acc = acc + m * pos
    return acc / total


@lru_cache(maxsize=32)
def numeric_kinematics(p: SkaterParams) -> ca.Function:
    """Compiled map ``(q, dq, ddq) -> body and point kinematics`` for one node.

    Outputs: ``pos`` (2, B), ``ang`` (1, B), ``vel`` (2, B), ``omega`` (1, B),
    ``acc`` (2, B), ``alpha`` (1, B), ``ground`` (2, 4) ground points and
    ``ground_vel`` (2, 4) their velocities, ``feet``
    (2, 2), ``feet_deck`` (2, 2) deck-frame foot coordinates, ``feet_deck_vel``
    (2, 2) their rates, ``com`` (2, 1) rider centre of mass.
    """
    q, dq, ddq = ca.SX.sym("q", NQ), ca.SX.sym("dq", NQ), ca.SX.sym("ddq", NQ)
    frames = body_frames(q, p)
    pos = ca.horzcat(*frames.positions)
    ang = ca.horzcat(*frames.angles)

    def rate(expr):
        return ca.jtimes(expr, q, dq)

    def second_rate(expr):
        first = rate(expr)
        return ca.jtimes(first, q, dq) + ca.jtimes(expr, q, ddq)

    fb, ff = feet(q, p)
    feet_deck = ca.horzcat(
        ca.vertcat(*to_deck_frame(q, fb)),
        ca.vertcat(*to_deck_frame(q, ff)),
    )
    return ca.Function(
        "kinematics",
        [q, dq, ddq],
        [
            pos,
            ang,
            rate(pos),
            rate(ang),
            second_rate(pos),
            second_rate(ang),
            ca.horzcat(*ground_points(q, p)),
            rate(ca.horzcat(*ground_points(q, p))),
            ca.horzcat(fb, ff),
            feet_deck,
            rate(feet_deck),
            centre_of_mass(q, p),
        ],
        ["q", "dq", "ddq"],
        [
            "pos",
            "ang",
            "vel",
            "omega",
            "acc",
            "alpha",
            "ground",
            "ground_vel",
            "feet",
            "feet_deck",
            "feet_deck_vel",
            "com",
        ],
    )


def evaluate(
    p: SkaterParams, q: np.ndarray, dq: np.ndarray | None = None, ddq: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """Numeric kinematics for a trajectory ``q`` of shape (N, NQ) (or one node).

    Returns arrays with the node axis first, e.g. ``pos`` (N, B, 2).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    n = q.shape[0]
    dq = np.zeros_like(q) if dq is None else np.atleast_2d(dq)
    ddq = np.zeros_like(q) if ddq is None else np.atleast_2d(ddq)
    f = numeric_kinematics(p).map(n)
    out = f(q=q.T, dq=dq.T, ddq=ddq.T)
    result: dict[str, np.ndarray] = {}
    for name, value in out.items():
        arr = np.asarray(value)  # (rows, cols * n)
        rows = arr.shape[0]
        cols = arr.shape[1] // n
        arr = arr.reshape(rows, n, cols).transpose(1, 2, 0)  # (n, cols, rows)
        if rows == 1:
            arr = arr[..., 0]
        result[name] = arr
    return result


def deck_axes_numeric(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Deck tangent ``e_s`` and normal ``n_s`` for board angles ``theta`` (N,): each (N, 2)."""
    theta = np.asarray(theta, dtype=float)
    e_s = np.column_stack([np.cos(theta), np.sin(theta)])
    n_s = np.column_stack([-np.sin(theta), np.cos(theta)])
    return e_s, n_s


def deck_components(theta: np.ndarray, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangential and normal deck-frame components of world vectors (N, K, 2): each (N, K)."""
    e_s, n_s = deck_axes_numeric(theta)
    return np.einsum("nj,nkj->nk", e_s, vectors), np.einsum("nj,nkj->nk", n_s, vectors)
