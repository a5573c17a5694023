"""What ``Ollie-v0`` is made of: its constants, reward terms, observation
bounds, physics settings and small helpers (the episode logic is
:mod:`ollie_env.env`, the reading of the simulator :mod:`ollie_env.env_tracking`)."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .reference import MANOEUVRES, ReferenceMotion, shipped_reference_path
from .sim import SimConfig

CONTACT_NAMES = ("back_wheel", "front_wheel", "tail", "back_foot", "front_foot")

REWARD_TERMS = (
    "pose",
    "velocity",
    "end_effector",
    "board",
    "board_velocity",
    "com",
    "contact",
)
#: Reward weights (they sum to one) and kernel scales: r_i = exp(-scale_i * e_i).
DEFAULT_REWARD_WEIGHTS: dict[str, float] = {
    "pose": 0.20,
    "velocity": 0.05,
    "end_effector": 0.20,
    "board": 0.25,
    "board_velocity": 0.10,
    "com": 0.10,
    "contact": 0.10,
}
DEFAULT_REWARD_SCALES: dict[str, float] = {
    "pose": 2.0,
    "velocity": 0.1,
    "end_effector": 400.0,
    "board": 20.0,
    "board_velocity": 0.5,
    "com": 10.0,
    "contact": 1.0,
}
#: PD mode: an action of +-1 moves a joint target this far from the reference.
PD_RANGE_HINGE = 0.5  # rad
PD_RANGE_LEG = 0.1  # m
RESET_OPTIONS = frozenset({"node"})  # the keys reset(options=...) takes
LOOKAHEAD = (1, 3)  # reference steps ahead in the observation
OBS_SIZE = 50
CONTACT_TOL = 3e-3  # m: a gap below this counts as touching
OFF_BOARD_GAP = 0.10  # m: a foot this far above the deck (or past its ends) has left it
LOST_BOARD_MARGIN = 5  # steps beyond the reference's longest both-feet-off stretch
FALL_PELVIS_DROP = 0.25  # m below the reference's lowest pelvis height
FALL_TORSO_TILT = math.radians(60.0)  # rad from vertical
#: rad beyond the reference's own largest tilt, where that is the larger limit
FALL_TORSO_MARGIN = math.radians(15.0)
FLIP_ANGLE = math.radians(90.0)  # rad of board pitch


@dataclass(slots=True)
class Reading:
    """The simulator's state after a step, and what the task reads off it."""

    rows: list[list[float]]  # per body [x, y, angle, vx, vy, omega], BODY_NAMES order
    q: list[float]  # joint coordinates (JOINT_DOFS) [rad, m]
    dq: list[float]  # their rates [rad/s, m/s]
    gaps: list[float]  # back wheel, front wheel, tail, nose above the ground [m]
    feet: list[tuple[float, float]]  # foot points in the deck frame [m]
    contacts: tuple[bool, ...]  # CONTACT_NAMES order
    features: list[float]  # tracking features (see OllieEnv._tracking_features)

    def table(self) -> np.ndarray:
        """The body rows as an array (B, 6)."""
        return np.array(self.rows)


#: Physics for learning: half the check's substeps, a sixth of its solver
#: iterations and a spatial hash for the collision search. How this was
#: chosen, and its agreement with the check's physics: docs/environment.md
#: (``python benchmarks/env_bench.py`` measures it again).
ENV_SIM_CONFIG = SimConfig(substeps=10, iterations=10, spatial_hash_cell=2.0)


def observation_bounds() -> tuple[np.ndarray, np.ndarray]:
    """Finite bounds of every observation entry (see the class docstring's table)."""
    pos, ang, vel, spin = 5.0, 2 * np.pi, 50.0, 100.0
    high = np.array(
        [pos, ang, vel, vel, spin]  # board
        + [pos, pos, ang, vel, vel, spin]  # pelvis
        + [ang, ang, 1.0, ang, 1.0]  # joint coordinates (legs in m)
        + [spin, spin, vel, spin, vel]  # joint rates
        + [pos] * 4  # feet in the deck frame
        + [5.0, 1.0]  # ground
        + [1.0] * 5  # contact flags
        + [1.0, 1.0]  # phase
        + ([ang, ang, 1.0, ang, 1.0, pos, pos, ang] * 2),  # reference ahead
        dtype=np.float32,
    )
    low = -high
    low[27:32] = 0.0
    return low, high


def load_reference(
    manoeuvre: str, reference: str | os.PathLike | ReferenceMotion | None
) -> ReferenceMotion:
    if isinstance(reference, ReferenceMotion):
        return reference
    if reference is not None:
        return ReferenceMotion.load(reference)
    if not isinstance(manoeuvre, str) or manoeuvre.upper() not in MANOEUVRES:
        raise ValueError(
            f"unknown manoeuvre {manoeuvre!r}; choose one of {', '.join(MANOEUVRES)} "
            "or pass reference=<path to a reference .npz>"
        )
    return ReferenceMotion.load(shipped_reference_path(manoeuvre))


def check_arguments(
    action_mode: str, render_mode: str | None, render_modes: list[str], **numbers: float
) -> None:
    """Refuse an unknown action or render mode, and a negative or non-finite number."""
    if action_mode not in ("pd", "effort"):
        raise ValueError(f"action_mode must be 'pd' or 'effort', got {action_mode!r}")
    if render_mode is not None and render_mode not in render_modes:
        raise ValueError(f"render_mode must be one of {render_modes}, got {render_mode!r}")
    for name, value in numbers.items():
        if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a non-negative number, got {value!r}")


def merge_weights(what: str, defaults: dict[str, float], overrides: Mapping[str, float] | None):
    merged = dict(defaults)
    for key, value in dict(overrides or {}).items():
        if key not in defaults:
            raise KeyError(f"unknown {what} key {key!r}; known: {', '.join(defaults)}")
        if not np.isfinite(value) or value < 0:
            raise ValueError(f"{what}[{key!r}] must be a non-negative number, got {value!r}")
        merged[key] = float(value)
    return merged


def longest_run(mask: np.ndarray) -> int:
    best = run = 0
    for value in mask:
        run = run + 1 if value else 0
        best = max(best, run)
    return best


def wrap_angle(angle: float) -> float:
    """An angle [rad] in [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi
