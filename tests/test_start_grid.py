"""The start grid: IPOPT's inputs rounded so that last-bit differences vanish."""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.formulation.settings import build_settings
from trajopt.solver import grid
from trajopt.solver.grid import START_GRID_BITS, snap
from trajopt.solver.guess import initial_guess
from trajopt.solver.solve import StagedSolve
from trajopt.solver.stages import DEFAULT_STAGES, Stage


@pytest.fixture
def start_grid():
    """Set this process's grid for one test, and turn it off after."""
    yield grid.set_start_grid_bits
    grid.set_start_grid_bits(None)


def test_snap_moves_each_number_by_at_most_its_grid_and_keeps_special_values():
    rng = np.random.default_rng(3)
    a = rng.standard_normal(10_000) * 10.0 ** rng.uniform(-6, 6, 10_000)
    s = snap(a)
    move = np.abs(s - a) / np.maximum(np.abs(a), 1.0)  # relative, absolute below 1
    assert move.max() <= 2.0**-START_GRID_BITS
    assert move.max() > 2.0 ** -(START_GRID_BITS + 2)  # it does round
    np.testing.assert_array_equal(snap(s), s)  # on the grid already
    assert np.all(snap(np.array([1e-17, -3e-12])) == 0.0)  # below the grid of 1
    special = np.array([0.0, -0.0, np.inf, -np.inf, 0.5, 3.0, -1024.0])
    np.testing.assert_array_equal(snap(special), special)
    assert np.isnan(snap(np.array([np.nan]))[0])
    np.testing.assert_array_equal(snap(a, None), a)
    for bad in (0, 53, 2.5, True):
        with pytest.raises(ValueError, match="significand bits"):
            snap(a, bad)


def test_last_bit_differences_snap_to_the_same_numbers():
    rng = np.random.default_rng(4)
    a = rng.uniform(-3.0, 3.0, 100_000)
    b = a * (1.0 + rng.choice([-1, 1], a.size) * 2.0**-52)  # an ulp or so apart
    assert np.count_nonzero(a != b) > 90_000
    # only a number within an ulp of a grid cell's edge may still differ
    assert np.count_nonzero(snap(a) != snap(b)) < 10


def _first_stage_points(settings_overrides: dict) -> list[np.ndarray]:
    """SO's first stage, 8 iterations, from the default guess and from the
    guess with every velocity moved by one ulp (zeros to the smallest float)."""
    params, settings = build_settings("SO", settings_overrides)
    guess = initial_guess(params, settings)
    moved = {**guess, "dq": np.nextafter(guess["dq"], np.inf)}
    stage = Stage(**{**DEFAULT_STAGES[0].__dict__, "max_iter": 8})
    return [
        StagedSolve(params, settings, start, guess, None, 0).run_stage(0, stage).x
        for start in (guess, moved)
    ]


def test_on_the_grid_a_start_moved_in_its_last_bits_gives_the_same_iterates(start_grid):
    start_grid(START_GRID_BITS)
    a, b = _first_stage_points({})
    np.testing.assert_array_equal(a, b)


def test_off_the_grid_the_same_two_starts_part_ways():
    assert grid.start_grid_bits() is None  # the default
    a, b = _first_stage_points({})
    assert np.count_nonzero(a != b) > 100


def test_the_cli_checks_the_grid_and_sets_it_for_the_solve(start_grid, tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="significand bits"):
        start_grid(60)
    from trajopt.cli import main
    from trajopt.outputs import two_pass

    out = tmp_path / "x.npz"
    assert main(["solve", "SO", "--out", str(out), "--start-grid", "0"]) == 2
    seen = []

    def interrupted_solve(*args, **kwargs):
        seen.append(grid.start_grid_bits())
        raise KeyboardInterrupt

    monkeypatch.setattr(two_pass, "solve_cold_two_pass", interrupted_solve)
    assert main(["solve", "SO", "--out", str(out), "--start-grid", "32"]) == 130
    assert seen == [32] and not out.exists()
