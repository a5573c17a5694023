"""``back_wheel_open_before_pop``: the back wheel carries no force in the
scheduled stages over the nodes just before the tail strike.

Once the back foot has left the tail, the board spins at 17-19 rad/s about a
point near its back wheel, the solutions put no load on the wheel, and the
simulator's board lifts it. A schedule that keeps the wheel's gap closed
there leaves the optimiser one way to meet it: an unloaded wheel that rings
at zero gap.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import ROLL_OFF
from trajopt.formulation.schedule import SOLUTION_LOADS, schedule_from_guess
from trajopt.formulation.settings import build_settings
from trajopt.solver.guess import initial_guess


def _schedule(manoeuvre: str, nodes: int, reading: str = "gaps", **extra):
    p, s = build_settings(manoeuvre, {"back_wheel_open_before_pop": nodes, **extra})
    guess = initial_guess(p, s)
    if reading != "gaps":  # a guess as a solution carries it: every contact loaded
        guess[SOLUTION_LOADS] = np.full((4, s.nodes), 100.0)
    return s, schedule_from_guess(p, s, guess, reading)


@pytest.mark.parametrize("reading", ["gaps", "wheel loads", "loads"])
def test_the_back_wheel_is_open_over_the_nodes_before_the_pop(reading):
    s, before = _schedule("SO", 0, reading)
    pop = s.pop_node
    assert before.wheels[0, pop - 3 : pop].all()  # the sketch's wheel is down to the strike
    _, after = _schedule("SO", 2, reading)
    assert not after.wheels[0, pop - 2 : pop].any()
    changed = np.zeros_like(before.wheels)
    changed[0, pop - 2 : pop] = True
    np.testing.assert_array_equal(after.wheels[~changed], before.wheels[~changed])
    np.testing.assert_array_equal(after.feet, before.feet)


def test_without_a_pop_the_setting_changes_nothing():
    _, before = _schedule("OD", 0, **ROLL_OFF)
    _, after = _schedule("OD", 3, **ROLL_OFF)
    np.testing.assert_array_equal(after.wheels, before.wheels)


@pytest.mark.parametrize("bad", [-1, 20, 25])
def test_bad_values_are_refused(bad):
    with pytest.raises(ValueError, match="back_wheel_open_before_pop"):
        build_settings("SO", {"back_wheel_open_before_pop": bad})
