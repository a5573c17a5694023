"""The cold start's kinematic sketch keeps the board's wheels out of the ground
on every manoeuvre, a popped ollie down included."""

from __future__ import annotations

import numpy as np
import pytest

from ollie_env import kinematics as kin
from ollie_env import metrics
from ollie_env.ground import Ground
from ollie_env.reference import ReferenceMotion, shipped_reference_path
from trajopt.formulation.settings import build_settings
from trajopt.solver.guess import (
    board_sketch,
    earliest_landing_node,
    initial_guess,
    landing_node,
    sketch_peak_node,
)
from trajopt.solver.solve import RETRY_SHIFTS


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
        # (the authors' roll-off OD, without a pop, drops the whole board once
        # its centre passes the edge: its back wheel dips up to 15 mm into the
        # step for four nodes; configs/ollie_down_roll_off.toml)
        ("SO", {}),
        ("RO", {}),
        ("OU", {}),
        ("OD", {}),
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


def touchdown_node(manoeuvre: str) -> int:
    """First node after the pop at which the shipped reference has both wheels
    within 1 mm of the ground."""
    gaps = metrics.wheel_gaps(ReferenceMotion.load(shipped_reference_path(manoeuvre)))
    _, settings = build_settings(manoeuvre)
    after = np.arange(settings.nodes) > settings.pop_node + 5
    return int(np.flatnonzero(after & (gaps.max(axis=1) < metrics.CONTACT_TOL))[0])


@pytest.mark.parametrize(
    ("manoeuvre", "overrides"),
    [("SO", {}), ("RO", {}), ("OU", {}), ("OD", {}), ("OD", {"sketch_peak_shift": "3"})],
)
def test_the_sketch_lands_within_two_nodes_of_the_shipped_solution(manoeuvre, overrides):
    _, settings = build_settings(manoeuvre, overrides)
    assert abs(landing_node(settings) - touchdown_node(manoeuvre)) <= 2


@pytest.mark.parametrize("manoeuvre", ["SO", "RO", "OD", "OU"])
@pytest.mark.parametrize("shift", RETRY_SHIFTS)
def test_every_sketch_of_the_retry_ladder_lands_late_enough_for_the_descent_bound(manoeuvre, shift):
    # from min_wheel_height at peak_node (and, for OD, the step's 0.36 m
    # further) down to the ground, at most wheel_descent_max per nominal step
    _, s = build_settings(manoeuvre, {"sketch_lands_in_time": "true"})
    h_before, h_after = s.ground_levels()
    drop = s.min_wheel_height + max(h_before - h_after, 0.0)
    steps = landing_node(s, shift) - s.peak_node
    assert steps * s.master_step * s.wheel_descent_max >= drop - 1e-9


def test_the_descent_bound_moves_only_the_landings_it_forbids():
    in_time = {"sketch_lands_in_time": "true"}
    for manoeuvre in ("SO", "RO", "OU"):  # 13 nodes of 4 cm cover the 0.5 m
        _, s = build_settings(manoeuvre, in_time)
        for shift in (0, 3):
            peak = s.peak_node + shift
            assert landing_node(s, shift) == 2 * peak - s.pop_node
        assert landing_node(s, -3) == s.peak_node + 13 > 2 * (s.peak_node - 3) - s.pop_node
    # OD's 2 peak - pop lands 11 nodes after its peak, where 0.61 m at 4 m/s
    # takes 16: the sketch waits for them
    _, od = build_settings("OD", in_time)
    assert 2 * od.peak_node - od.pop_node == 42
    assert landing_node(od) == earliest_landing_node(od) == od.peak_node + 16
    _, unbounded = build_settings("OD", {**in_time, "wheel_descent_max": "none"})
    assert landing_node(unbounded) == 42 and earliest_landing_node(unbounded) == 0


def test_ods_default_sketch_lands_in_time_and_level_grounds_would_not():
    # OD's defaults land the sketch when its wheels can reach the ground below
    # the step; 2 peak - pop, as on level ground, lands six nodes before the
    # shipped solution, whose board drops 0.36 m further
    _, settings = build_settings("OD")
    assert settings.sketch_lands_in_time
    assert landing_node(settings) == earliest_landing_node(settings)
    _, level = build_settings("OD", {"sketch_lands_in_time": "false"})
    assert landing_node(level) == 2 * level.peak_node - level.pop_node
    assert touchdown_node("OD") - landing_node(level) >= 5
    # RO's too since 2026-12-25 (only its -3 sketch moves); SO and OU keep theirs
    assert build_settings("RO")[1].sketch_lands_in_time
    for manoeuvre in ("SO", "OU"):
        assert not build_settings(manoeuvre)[1].sketch_lands_in_time


def test_the_sketch_peak_shift_moves_only_the_guess_as_the_ladder_would():
    params, plain = build_settings("OD")
    _, shifted = build_settings("OD", {"sketch_peak_shift": "3"})
    assert plain.sketch_peak_shift == 0
    assert sketch_peak_node(shifted) == sketch_peak_node(plain) + 3 == shifted.peak_node + 3
    for seed in (None, 4):
        a = initial_guess(params, shifted, seed=seed)
        b = initial_guess(params, plain, seed=seed, shift=3)
        assert all(np.array_equal(a[key], b[key]) for key in a)
    assert not np.array_equal(
        initial_guess(params, plain)["q"], initial_guess(params, shifted)["q"]
    )


def test_a_sketch_peak_shift_without_a_pop_is_refused():
    with pytest.raises(ValueError, match="sketch_peak_shift needs a pop_node"):
        build_settings(
            "OD",
            {
                "pop_node": "none",
                "peak_node": "none",
                "min_wheel_height": "none",
                "sketch_peak_shift": "3",
            },
        )
