"""Deterministic initial guess: a kinematic sketch of the manoeuvre.

The sketch moves the board through the phases of an ollie (tilt onto the
tail, pop, flight, landing), keeps the rider upright over the board and
solves the legs' inverse kinematics so the feet stay on the deck. It need not
satisfy the dynamics; it only puts IPOPT in the right neighbourhood. Seeded
perturbations of it are what the benchmark uses to test robustness.
"""

from __future__ import annotations

import math

import numpy as np

from ollie_env import kinematics as kin
from ollie_env.model import NQ, SkaterParams
from trajopt.formulation.impact_nlp import impact_guess
from trajopt.formulation.settings import ProblemSettings

STAND_HIP_HEIGHT = 0.72  # m, pelvis above the deck in the sketch


def _smooth(x: np.ndarray) -> np.ndarray:
    """Smoothstep on [0, 1] (clipped)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def sketch_peak_node(s: ProblemSettings, shift: int = 0) -> int | None:
    """Node of the sketch's highest point: the problem's peak node, moved by
    the settings' ``sketch_peak_shift`` and the retry ladder's ``shift``."""
    if s.pop_node is None:
        return None
    peak = s.peak_node if s.peak_node is not None else (s.pop_node + s.nodes) // 2
    return int(np.clip(peak + s.sketch_peak_shift + shift, s.pop_node + 3, s.nodes - 8))


def earliest_landing_node(s: ProblemSettings) -> int:
    """First node at which the wheels can be back on the ground without
    descending faster than ``wheel_descent_max`` at the nominal step.

    At ``peak_node`` each wheel is at least ``min_wheel_height`` above the
    ground beneath it; an ollie down may land 0.36 m lower still. A sketch
    that lands earlier gives the scheduled stages a contact schedule that no
    trajectory within the bounds can keep: OD's first sketch and every retry
    ladder's -3 one (docs/formulation.md, "The sketch's landing and the
    descent bound"). 0 when nothing bounds it.
    """
    if s.wheel_descent_max is None or s.peak_node is None or s.min_wheel_height is None:
        return 0
    h_before, h_after = s.ground_levels()
    drop = s.min_wheel_height + max(h_before - h_after, 0.0)  # [m]
    steps = math.ceil(drop / (s.wheel_descent_max * s.master_step) - 1e-9)
    return s.peak_node + steps


def landing_node(s: ProblemSettings, shift: int = 0) -> int:
    """Node at which the sketch puts the board back on the ground: as long
    after the sketch's peak as the pop is before it, and, under
    ``sketch_lands_in_time``, no earlier than the descent bound allows
    (:func:`earliest_landing_node`)."""
    peak = sketch_peak_node(s, shift)
    if peak is not None:
        land = 2 * peak - s.pop_node
        if s.sketch_lands_in_time:
            land = max(land, earliest_landing_node(s))
        return min(s.nodes - 6, land)
    return int(0.75 * (s.nodes - 1)) + shift


def board_sketch(p: SkaterParams, s: ProblemSettings, shift: int = 0) -> np.ndarray:
    """Board pose (N, 3) of the sketch: x_s, y_s, th_s.

    ``shift`` moves the sketch's flight peak (and so its landing) by that many
    nodes; the retry ladder uses it to offer IPOPT another contact schedule.
    """
    n = np.arange(s.nodes)
    T = s.master_step * (s.nodes - 1)
    t = n * s.master_step
    half_wb, hc = p.wheelbase / 2, p.ground_clearance
    h_before, h_after = s.ground_levels()
    speed = 0.0
    if s.final_back_wheel_x_min is not None:
        speed = min(
            s.initial_speed_max, (s.final_back_wheel_x_min + 0.1 - s.start_back_wheel_x) / T
        )
    back_wheel_x = s.start_back_wheel_x + speed * t
    land = landing_node(s, shift)
    theta = np.zeros(s.nodes)
    lift = np.zeros(s.nodes)
    if s.pop_node is not None:
        k = s.pop_node
        theta_pop = np.arctan2(hc, p.deck_length / 2 - half_wb)
        start_tilt = max(0, k - 8)
        theta += theta_pop * _smooth((n - start_tilt) / max(k - start_tilt, 1))
        peak = sketch_peak_node(s, shift)
        theta *= 1 - _smooth((n - k) / max(peak - k, 1))
        height = (s.min_wheel_height or 0.0) + 0.05
        if s.has_step and not s.step_down:
            height = max(height, s.step_height + 0.1)
        lift = height * np.sin(np.pi * np.clip((n - k) / max(land - k, 1), 0, 1))
    # ground level under the board: switch when the board centre passes the edge
    centre_x = back_wheel_x + half_wb
    level = (
        np.where(centre_x < s.step_edge_x, h_before, h_after) if s.has_step else np.zeros(s.nodes)
    )
    if s.has_step and s.step_down and s.pop_node is None:
        # fall off the edge ballistically
        t_edge = np.interp(s.step_edge_x, centre_x, t) if speed > 0 else T
        drop = 0.5 * p.gravity * np.clip(t - t_edge, 0, None) ** 2
        level = np.maximum(h_before - drop, h_after)
    elif s.has_step:
        # the level moves to the new ground's between the pop and the landing; a
        # popped ollie down flies over the top until its back wheel passes the
        # edge (a level that fell from the pop on put the back wheel inside the step)
        start = s.pop_node
        if s.pop_node and s.step_down:
            edge = np.interp(s.step_edge_x, back_wheel_x, n) if speed > 0 else start
            start = float(np.clip(edge, start, land - 1))
        blend = _smooth((n - start) / max(land - start, 1)) if s.pop_node else 0
        level = h_before + (h_after - h_before) * blend
    # pivot about the back wheel while tilting
    y = level + hc * np.cos(theta) + half_wb * np.sin(theta) + lift
    x = back_wheel_x + half_wb * np.cos(theta) - hc * np.sin(theta)
    return np.column_stack([x, y, theta])


def _leg_ik(
    hip: np.ndarray, foot: np.ndarray, pelvis_angle: np.ndarray, p: SkaterParams
) -> tuple[np.ndarray, np.ndarray]:
    d = foot - hip
    length = np.linalg.norm(d, axis=1)
    extension = np.clip(length - p.lower_leg_length, 0.02, p.leg_extension_max - 0.02)
    direction = np.arctan2(d[:, 1], d[:, 0])
    hip_angle = direction - pelvis_angle + np.pi / 2
    return np.clip(hip_angle, -1.4, 1.4), extension


def _conserve_horizontal_momentum(p: SkaterParams, q: np.ndarray) -> None:
    """Shift board and rider along x so the total centre of mass moves uniformly.

    No horizontal force acts on board and rider (the wheels are frictionless),
    so their common centre of mass keeps its initial speed; a sketch that
    respects this is much closer to a solution.
    """
    pos = kin.evaluate(p, q)["pos"][:, :, 0]  # (N, B)
    masses = np.array(p.body_masses())
    com = pos @ masses / masses.sum()
    n = np.arange(len(com))
    target = com[0] + (com[1] - com[0]) * n if len(com) > 1 else com
    q[:, [0, 3]] += (target - com)[:, None]


def initial_guess(
    p: SkaterParams,
    s: ProblemSettings,
    seed: int | None = None,
    noise: float = 0.02,
    shift: int = 0,
) -> dict[str, np.ndarray]:
    """Guess for the NLP's variable blocks (arrays shaped as in the transcription).

    With ``seed`` the sketch's coordinates are perturbed by Gaussian noise of
    standard deviation ``noise`` (m or rad) and the step factors jittered.
    ``shift`` moves the sketch's flight peak by that many nodes.
    """
    N = s.nodes
    board = board_sketch(p, s, shift)
    x_s, y_s, th_s = board.T
    e = np.column_stack([np.cos(th_s), np.sin(th_s)])
    frac = _smooth(np.arange(N) / (N - 1))
    along_b = s.back_foot_start + (-s.feet_final - s.back_foot_start) * frac
    along_f = s.front_foot_start + (s.feet_final - s.front_foot_start) * frac
    foot_b = board[:, :2] + along_b[:, None] * e
    foot_f = board[:, :2] + along_f[:, None] * e
    q = np.zeros((N, NQ))
    q[:, :3] = board
    q[:, 3] = x_s + 0.5 * (along_b + along_f)
    q[:, 4] = y_s + STAND_HIP_HEIGHT
    q[:, 5] = 0.0
    q[:, 6] = np.pi / 2
    half_pelvis = p.pelvis_length / 2
    hip_b = q[:, 3:5] - [half_pelvis, 0]
    hip_f = q[:, 3:5] + [half_pelvis, 0]
    q[:, 7], q[:, 8] = _leg_ik(hip_b, foot_b, q[:, 5], p)
    q[:, 9], q[:, 10] = _leg_ik(hip_f, foot_f, q[:, 5], p)
    _conserve_horizontal_momentum(p, q)
    h = np.ones(N - 1)
    if seed is not None:
        rng = np.random.default_rng(seed)
        q[1:] += rng.normal(0.0, noise, size=(N - 1, NQ))
        h = np.clip(1.0 + rng.normal(0.0, 0.05, size=N - 1), s.step_factor_min, s.step_factor_max)
    dt = s.master_step * h
    dq = np.zeros_like(q)
    dq[1:] = np.diff(q, axis=0) / dt[:, None]
    dq[0] = 0.0
    if s.rolling:
        dq[0, [0, 3]] = dq[1, 0]
    on_ground = np.abs(board[:, 1] - board[:, 1].min()) < 0.02
    weight_ratio = p.total_mass / p.rider_mass
    wheel = np.where(on_ground, 0.5 * weight_ratio, 0.0)
    guess = {
        "q": q.T,
        "dq": dq.T,
        "h": h[None, :],
        "u": np.tile(np.array([0.0, 0.0, 0.4, 0.0, 0.4])[:, None], (1, N)),
        "wheel": np.vstack([wheel, wheel]),
        "foot_normal": np.full((2, N), 0.5),
        "start_speed": np.array([[dq[0, 0]]]),
    }
    if s.pop_node is not None:
        k = s.pop_node
        guess.update(impact_guess(s, p, q[k], dq[k]))
        if s.impact == "paper":  # the paper's order: node k's acceleration is a variable
            guess["acc_pop"] = ((dq[k + 1] - dq[k]) / dt[k] / p.gravity)[:, None]
    if s.has_step:
        gx = board[:, 0][None, :] + np.array([[-0.225], [0.225], [-0.4], [0.4]])
        rel = gx - s.step_edge_x
        guess["step_ahead"] = np.maximum(rel, 0)
        guess["step_behind"] = np.maximum(-rel, 0)
        h_before, h_after = s.ground_levels()
        guess["ground_height"] = np.where(rel < 0, h_before, h_after)
    return guess
