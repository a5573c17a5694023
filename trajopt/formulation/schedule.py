"""Contact schedule for the relaxed first stage of a cold-start solve.

The full problem leaves every contact unscheduled (complementarity). From a
cold start, IPOPT finds it far more reliably when it first solves a smooth,
*mode-scheduled* relaxation: the wheels and feet are in contact exactly where
the kinematic sketch (:mod:`trajopt.solver.guess`) says, friction may take any value
inside its cone, and the hard stops are unused. The relaxed solution is
dynamically consistent, so it is a good warm start for the unscheduled
problem, which then chooses its own contact sequence.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ollie_env import kinematics as kin
from ollie_env.model import SkaterParams
from trajopt.formulation.settings import SCHEDULE_READINGS, ProblemSettings

EDGE_MARGIN = 0.3  # m: airborne points this close to a step-up edge may be on either side
CONTACT_GAP = 1e-3  # m: a sketch point this close to its surface is in contact
BACK_FOOT_OFF = (2, 3)  # nodes before and after the pop without back-foot force
#: a guess resampled from a solution carries its contacts' loads under this
#: key: (4, N) [N], back and front wheel, back and front foot, the force of
#: node n (the one that pairs with the gap at node n+1)
SOLUTION_LOADS = "solution_loads"
LOAD_MIN = 1.0  # N: under a load reading, a contact that carries less is open
# how a schedule is read off a guess (SCHEDULE_READINGS): "gaps" (wheels
# closed where they touch, feet by the sketch's pattern), "wheel loads" (wheels
# closed where they touch and carry load, feet by the pattern), "loads" (wheels
# and feet by their loads)


@dataclass(frozen=True)
class ContactSchedule:
    """Which contacts carry force at each node, and the side of the step edge.

    ``wheels`` (2, N) and ``feet`` (2, N): True where the force at node n may
    act, i.e. where the gap at node n+1 is closed. ``ahead`` (4, N): True where
    the ground point (wheels, tail, nose) is past the step edge.
    """

    wheels: np.ndarray
    feet: np.ndarray
    ahead: np.ndarray
    #: friction by exact Coulomb complementarity (True) or the smooth law (False)
    coulomb: bool = False
    #: (4, N) True where an airborne point near a step-up edge may be on either
    #: side; it must then clear the higher level
    either_side: np.ndarray | None = None

    def same_as(self, other: ContactSchedule) -> bool:
        """True when ``other`` schedules the same contacts, node for node (the
        same bounds: a problem solved under one is the problem under the other)."""

        def same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
            return (a is None and b is None) or (
                a is not None and b is not None and np.array_equal(a, b)
            )

        return self.coulomb == other.coulomb and all(
            same(getattr(self, name), getattr(other, name))
            for name in ("wheels", "feet", "ahead", "either_side")
        )


def schedule_from_guess(
    p: SkaterParams, s: ProblemSettings, guess: dict[str, np.ndarray], reading: str = "gaps"
) -> ContactSchedule:
    """Read a contact schedule off a guess (``reading``: one of ``SCHEDULE_READINGS``).

    ``"gaps"`` reads the guess's kinematics: a wheel is closed where it
    touches the ground, and the feet follow the sketch's pattern (on the deck
    throughout, but for the back foot around the pop). A guess from a
    solution (one that carries :data:`SOLUTION_LOADS`) can be read off its
    loads instead: under ``"wheel loads"`` a wheel is closed only where it
    also carries at least :data:`LOAD_MIN`, so that a wheel skimming the
    ground a millimetre up and down is left free rather than closed and
    opened node by node; under ``"loads"`` the feet are read the same way,
    closed where they carry ``LOAD_MIN`` (``foot_touch_load`` under
    ``foot_clearance``, below which a foot must clear the deck).
    """
    if reading not in SCHEDULE_READINGS:
        raise ValueError(f"schedule reading must be one of {SCHEDULE_READINGS}, got {reading!r}")
    loads = guess.get(SOLUTION_LOADS)
    if reading != "gaps" and loads is None:
        raise ValueError(f"the {reading!r} schedule reading needs a guess from a solution")
    q = guess["q"].T
    k = kin.evaluate(p, q)
    points = k["ground"]  # (N, 4, 2)
    h_before, h_after = s.ground_levels()
    ahead = points[:, :, 0] > s.step_edge_x if s.has_step else np.zeros(points.shape[:2], bool)
    ground = np.where(ahead, h_after, h_before)
    gap = points[:, :, 1] - ground
    wheel_down = gap[:, :2] < CONTACT_GAP
    # force at node n pairs with the gap at node n+1
    wheels = np.vstack([wheel_down[1:], wheel_down[-1:]]).T
    feet = np.ones((2, s.nodes), dtype=bool)
    if reading != "gaps":
        loads = np.asarray(loads)
        wheels = wheels & (loads[:2] >= LOAD_MIN)
    if s.pop_node is not None and s.back_wheel_open_before_pop:
        # the spinning board lifts its back wheel before the tail strikes
        wheels[0, max(0, s.pop_node - s.back_wheel_open_before_pop) : s.pop_node] = False
    if reading == "loads":
        foot_min = LOAD_MIN if s.foot_clearance is None else s.foot_touch_load
        feet = loads[2:] >= foot_min
        if s.foot_clearance is not None:
            feet = close_one_node_lifts(feet)
    elif s.pop_node is not None:
        # the back foot leaves the tail just before it strikes the ground
        lo, hi = max(0, s.pop_node - BACK_FOOT_OFF[0]), min(s.nodes, s.pop_node + BACK_FOOT_OFF[1])
        feet[0, lo:hi] = False
    if s.pop_node is not None and s.front_foot_open_at_pop:
        # the front foot off the deck through the strike: the impact is the board's
        n = s.front_foot_open_at_pop
        feet[1, s.pop_node - n : s.pop_node + n] = False
    either = np.zeros_like(ahead)
    if s.has_step and not s.step_down:
        touching = np.zeros_like(ahead)
        touching[:, :2] = wheel_down
        near = np.abs(points[:, :, 0] - s.step_edge_x) < EDGE_MARGIN
        either = near & ~touching
    return ContactSchedule(wheels=wheels, feet=feet, ahead=ahead.T, either_side=either.T)


def close_one_node_lifts(feet: np.ndarray) -> np.ndarray:
    """``feet`` (2, N) with every single open node between two closed ones closed.

    Under ``foot_clearance`` an open foot must end its step that far off the
    deck, so one open node between two closed ones schedules a hop: off the
    deck by the clearance and back within two steps. A foot read as open
    there carried less than ``foot_touch_load`` for one node, a light load
    while it stays on the deck, not a lift (docs/physical_fidelity.md, "A
    light load is not a lift"). Longer open runs are kept.
    """
    closed = feet.copy()
    closed[:, 1:-1] |= feet[:, :-2] & feet[:, 2:]
    return closed
