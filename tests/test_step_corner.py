"""``step_corner_clearance``: the board's ground points keep clear of the
step's corner between nodes, where the transcription sees no ground.

A popped OD's tail passes the edge between two nodes, over the top at one
and over the ground below at the next; without the bound it may cross the
corner by a centimetre or less, and a replay that runs a centimetre low
catches the tail on it (docs/physical_fidelity.md, "Another machine, OD's
sketch and its step's corner").
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from ollie_env.metrics import step_corner_clearance
from ollie_env.reference import ReferenceMotion, shipped_reference_path
from tests.helpers import PREVIOUS_OD
from trajopt.formulation.limits import add_step_corner_clearance
from trajopt.formulation.nlp_blocks import Constraints
from trajopt.formulation.settings import build_settings


def _rows(points: np.ndarray, clearance: float = 0.04) -> dict[str, np.ndarray]:
    """The bound's rows for ground points ``points`` (4, N, 2) [m], by group."""
    _, settings = build_settings("OD", {"step_corner_clearance": str(clearance)})
    prob = SimpleNamespace(settings=settings, constraints=Constraints())
    add_step_corner_clearance(prob, ca.DM(points[..., 0]), ca.DM(points[..., 1]))
    return {name: np.array(ca.DM(expr)) for name, expr, _, _ in prob.constraints.groups}


def _tail_path(height_at_edge: float) -> np.ndarray:
    """Four ground points over three nodes: the tail crosses OD's edge (1.2 m,
    top 0.36 m) between nodes 1 and 2, descending; the rest stay far away."""
    points = np.tile(np.array([0.0, 2.0]), (4, 3, 1))
    points[2] = [[1.15, height_at_edge + 0.09], [1.19, height_at_edge + 0.02],
                 [1.21, height_at_edge - 0.02]]  # fmt: skip
    return points


def test_a_tail_that_grazes_the_corner_between_nodes_breaks_the_bound():
    rows = _rows(_tail_path(0.36 + 0.015))
    # the nodes either side of the edge are 3.6 and 1.1 cm from the corner,
    # both inside the 4 cm bound, and so is their chord's midpoint (1.5 cm)
    assert rows["step_corner"][2].min() < 0
    assert rows["step_corner_midpoint"][2, 1] == pytest.approx(0.015**2 / 0.04**2 - 1)
    assert (rows["step_corner"][[0, 1, 3]] > 0).all()


def test_a_tail_that_clears_the_corner_keeps_the_bound():
    rows = _rows(_tail_path(0.36 + 0.08))
    assert all((values > 0).all() for values in rows.values())


def test_the_bound_needs_a_step_and_a_pop():
    with pytest.raises(ValueError, match="step_corner_clearance"):
        build_settings("SO", {"step_corner_clearance": "0.04"})
    with pytest.raises(ValueError, match="step_corner_clearance"):
        build_settings("OD", {"step_corner_clearance": "0"})


def _node_and_midpoint_clearance(ref: ReferenceMotion, name: str) -> float:
    """Closest distance [m] of ground point ``name`` to the step's corner at
    the nodes and at the chords' midpoints: where the bound is imposed."""
    settings = ref.meta["settings"]
    corner = np.array([settings["step_edge_x"], settings["step_height"]])
    points = ref["contact_point"][:, ref.contact(name)]
    both = np.concatenate([points, (points[:-1] + points[1:]) / 2])
    return float(np.linalg.norm(both - corner, axis=1).min())


def test_the_shipped_od_keeps_its_bound_off_the_corner():
    # solved under OD's default bound of 2 cm, imposed at the nodes and the
    # chords' midpoints, which its tail reaches (node 42, 2 cm out beside the
    # corner); the straight chord from the node before comes 2 mm closer near
    # its end, still clear of the 1.4 cm and closer at which replays caught
    # their tails. The shipped OD of before, without the bound, passed at 1.6
    # cm (docs/physical_fidelity.md, "Another machine, OD's sketch and its
    # step's corner")
    ref = ReferenceMotion.load(shipped_reference_path("OD"))
    bound = ref.meta["settings"]["step_corner_clearance"]
    assert bound == 0.02
    imposed = {
        name: _node_and_midpoint_clearance(ref, name) for name in ("tail", "nose", "back_wheel")
    }
    assert min(imposed.values()) >= bound * (1 - 1e-6)
    assert imposed["tail"] < bound + 1e-3  # the bound is active
    clearance = step_corner_clearance(ref)
    assert 0.015 < clearance["tail"] <= imposed["tail"]
    assert bound + 0.005 < min(clearance["back_wheel"], clearance["nose"])
    before = ReferenceMotion.load(PREVIOUS_OD)
    assert before.meta["settings"].get("step_corner_clearance") is None
    assert step_corner_clearance(before)["tail"] < 0.017
