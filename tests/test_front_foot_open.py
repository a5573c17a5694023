"""``front_foot_open_at_pop``: the front foot carries no force in the scheduled
stages over the nodes either side of the tail strike, so that the strike is
the board's and the tail's alone (docs/physical_fidelity.md, "The front foot
off the deck through the strike")."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import ROLL_OFF
from trajopt.formulation.schedule import SOLUTION_LOADS, schedule_from_guess
from trajopt.formulation.settings import build_settings
from trajopt.solver.guess import initial_guess


def _schedule(manoeuvre: str, nodes: int, reading: str = "gaps", **extra):
    p, s = build_settings(manoeuvre, {"front_foot_open_at_pop": nodes, **extra})
    guess = initial_guess(p, s)
    if reading != "gaps":  # a guess as a solution carries it: every contact loaded
        guess[SOLUTION_LOADS] = np.full((4, s.nodes), 100.0)
    return s, schedule_from_guess(p, s, guess, reading)


@pytest.mark.parametrize("manoeuvre", ["SO", "RO", "OU"])
@pytest.mark.parametrize("reading", ["gaps", "wheel loads", "loads"])
def test_the_front_foot_is_open_either_side_of_the_pop(manoeuvre, reading):
    s, before = _schedule(manoeuvre, 0, reading)
    pop = s.pop_node
    assert before.feet[1, pop - 2 : pop + 2].all()  # the sketch's front foot rests through it
    _, after = _schedule(manoeuvre, 2, reading)
    assert not after.feet[1, pop - 2 : pop + 2].any()
    changed = np.zeros_like(before.feet)
    changed[1, pop - 2 : pop + 2] = True
    np.testing.assert_array_equal(after.feet[~changed], before.feet[~changed])
    np.testing.assert_array_equal(after.wheels, before.wheels)


def test_without_a_pop_the_setting_changes_nothing():
    _, before = _schedule("OD", 0, **ROLL_OFF)
    _, after = _schedule("OD", 3, **ROLL_OFF)
    np.testing.assert_array_equal(after.feet, before.feet)


@pytest.mark.parametrize("bad", [-1, 21, 45])
def test_bad_values_are_refused(bad):
    with pytest.raises(ValueError, match="front_foot_open_at_pop"):
        build_settings("SO", {"front_foot_open_at_pop": bad})
