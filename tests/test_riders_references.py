"""The riders' reference family: continuation order, names, bad input, and
that the shipped set is one smooth family (the same wheel events)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ollie_env.reference import ReferenceMotion
from training.riders_references import (
    file_name,
    main,
    next_solve,
    parse_masses,
    reference_mass,
    stepping_stones,
)

ROOT = Path(__file__).resolve().parents[1]
SETS = (ROOT / "training/references/so_riders", ROOT / "training/references/so_riders_heldout")


def test_parse_masses_grid_and_list():
    assert parse_masses("55:95:5") == [55, 60, 65, 70, 75, 80, 85, 90, 95]
    assert parse_masses("62,83") == [62, 83]
    for bad in ("55:95", "95:55:5", "a,b", "0,60", "55:95:0"):
        with pytest.raises(SystemExit, match="--masses"):
            parse_masses(bad)


def test_file_names_keep_decimals():
    assert file_name(62) == "so_62kg.npz"
    assert file_name(57.5) == "so_57p5kg.npz"


def test_each_solve_starts_from_the_nearest_solved_mass():
    solved = {73.0: Path("seed.npz")}
    todo = [55.0, 60.0, 75.0, 95.0]
    order = []
    while todo:
        mass, start = next_solve(todo, solved)
        todo.remove(mass)
        order.append((mass, start.name))
        solved[mass] = Path(f"{mass:g}.npz")
    assert order == [(75, "seed.npz"), (60, "seed.npz"), (55, "60.npz"), (95, "75.npz")]


def test_stepping_stones_keep_every_warm_start_within_the_max_step():
    assert stepping_stones(60, 55, 2.5) == [57.5]
    assert stepping_stones(60, 55, None) == []
    assert stepping_stones(60, 55, 5) == []
    stones = stepping_stones(73, 95, 4)
    steps = np.diff([73, *stones, 95])
    assert len(stones) == 5 and np.all(steps > 0) and np.all(steps <= 4)
    np.testing.assert_allclose(steps, steps[0], atol=1e-5)


def test_a_mass_is_never_its_own_start(tmp_path):
    seed = ROOT / "ollie_env/references/so.npz"
    with pytest.raises(SystemExit, match="every start is a mass to solve"):
        main(["--masses", "73", "--out", str(tmp_path / "out"), "--seed-reference", str(seed)])
    with pytest.raises(SystemExit, match="--max-step"):
        main(["--masses", "60", "--out", str(tmp_path / "out"), "--max-step", "0"])
    assert not (tmp_path / "out").exists()


def test_missing_seed_is_a_clear_error(tmp_path):
    with pytest.raises(SystemExit, match="no seed reference"):
        main(["--masses", "60", "--out", str(tmp_path / "out"), "--seed-reference", "nope.npz"])
    assert not (tmp_path / "out").exists()


def _flight(ref: ReferenceMotion) -> tuple[int, int]:
    """First and last node of the back wheel's longest stretch off the ground."""
    up = np.abs(ref["contact_gap"][:, 0]) >= 1e-3
    best, start = (0, 0), None
    for n, off in enumerate(np.append(up, False)):
        if off and start is None:
            start = n
        elif not off and start is not None:
            best = max(best, (start, n - 1), key=lambda s: s[1] - s[0])
            start = None
    return best


def test_shipped_riders_are_one_family():
    files = sorted((f for folder in SETS for f in folder.glob("*.npz")), key=reference_mass)
    masses = [reference_mass(f) for f in files]
    assert masses[0] == 55 and masses[-1] == 95 and {62, 83} <= set(masses)
    events = []
    for f in files:
        ref = ReferenceMotion.load(f)
        assert "--warm-start" in ref.meta["command"], f"{f.name} was not continued from a neighbour"
        events.append(_flight(ref))
    leaves, lands = np.array(events).T
    # the same flight: take-off and touchdown within a node of each other
    assert leaves.max() - leaves.min() <= 1, events
    assert lands.max() - lands.min() <= 1, events
