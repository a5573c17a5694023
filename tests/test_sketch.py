"""The cold start's kinematic sketch keeps the board's wheels out of the ground
on every manoeuvre, a popped ollie down included."""

from __future__ import annotations

import numpy as np
import pytest

from ollie_env import kinematics as kin
from ollie_env.ground import Ground
from trajopt.formulation.settings import build_settings
from trajopt.solver.guess import board_sketch, landing_node


def wheel_gaps(manoeuvre: str, overrides: dict[str, str]) -> np.ndarray:
    """(N, 2) height of the sketch's back and front wheel above the ground
    beneath it [m]."""
    params, settings = build_settings(manoeuvre, overrides)
    board = board_sketch(params, settings)  # x_s, y_s, th_s: what ground_points reads
    ground = Ground.from_settings(settings.to_dict())
    gaps = np.zeros((settings.nodes, 2))
    for n in range(settings.nodes):
        for w, point in enumerate(kin.ground_points(board[n], params)[:2]):
            x, y = float(point[0]), float(point[1])
            gaps[n, w] = y - ground.level_at(x)
    return gaps


@pytest.mark.parametrize(
    ("manoeuvre", "overrides"),
    [
        # (the default OD, without a pop, drops the whole board once its centre
        # passes the edge: its back wheel dips up to 15 mm into the step for four
        # nodes; the shipped OD is solved from that sketch, so it stays as it is)
        ("SO", {}),
        ("RO", {}),
        ("OU", {}),
        ("OD", {"pop_node": "20", "peak_node": "37"}),
        ("OD", {"pop_node": "20", "peak_node": "33", "min_wheel_height": "0.1"}),
    ],
)
def test_the_sketch_never_puts_a_wheel_inside_the_ground(manoeuvre, overrides):
    assert wheel_gaps(manoeuvre, overrides).min() > -1e-3


def test_a_popped_ollie_down_flies_over_the_top_and_lands_below():
    overrides = {"pop_node": "20", "peak_node": "37"}
    gaps = wheel_gaps("OD", overrides)
    _, settings = build_settings("OD", overrides)
    land = landing_node(settings)
    # airborne from just after the pop until the landing, down on both wheels after it
    assert gaps[settings.pop_node + 1 : land].min() > 0.0
    assert np.abs(gaps[land:]).max() < 1e-3
