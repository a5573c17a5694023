"""``foot_end_margin``: the feet's centres of pressure keep off the deck's very ends.

A foot point on the deck's end has half its sole over the edge; in the
simulator it slides off at the first millimetre of drift. The setting narrows
the band along the deck that each foot's contact point may use.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from tests.helpers import RIGID_WHEELS
from trajopt.formulation.problem import transcribe
from trajopt.formulation.settings import build_settings
from trajopt.solver.guess import initial_guess


def _group(prob, name: str):
    ((expr, lo, hi),) = [(e, lo, hi) for n, e, lo, hi in prob.constraints.groups if n == name]
    return expr, np.broadcast_to(lo, expr.shape), np.broadcast_to(hi, expr.shape)


@pytest.mark.parametrize("margin", [0.0, 0.03])
def test_the_feet_keep_the_margin_from_their_ends_of_the_deck(margin):
    p, s = build_settings("SO", {"foot_end_margin": margin})
    _, lo, hi = _group(transcribe(p, s), "foot_on_deck")
    half = p.deck_length / 2
    # row 0: the back foot, on the tail's half; row 1: the front foot, on the nose's
    np.testing.assert_allclose(lo[0], -(half - margin))
    np.testing.assert_allclose(hi[0], 0.0)
    np.testing.assert_allclose(lo[1], 0.0)
    np.testing.assert_allclose(hi[1], half - margin)


def test_a_designed_deck_length_moves_the_bound_with_the_deck():
    margin = 0.03
    # --design takes rigid wheels
    p, s = build_settings(
        "SO", {"foot_end_margin": margin, "design": "deck_length", **RIGID_WHEELS}
    )
    prob = transcribe(p, s)
    expr, lo, _ = _group(prob, "foot_within_deck")
    V = prob.variables
    x = V.pack(initial_guess(p, s))
    rows = np.asarray(ca.Function("rows", [V.vector()], [expr])(x))
    half = float(np.asarray(V.unpack(x)["design"]).ravel()[0]) / 2  # the deck's length
    assert np.all(lo == 0.0)
    # at the first node the guess's feet stand at their starts, -0.33 and 0.05 m
    np.testing.assert_allclose(rows[0, 0], -0.33 + half - margin, atol=1e-9)
    np.testing.assert_allclose(rows[1, 0], half - 0.05 - margin, atol=1e-9)


def test_a_margin_that_leaves_a_foot_start_off_its_band_is_refused():
    with pytest.raises(ValueError, match="back_foot_start"):
        build_settings("SO", {"foot_end_margin": 0.08})
    with pytest.raises(ValueError, match="foot_end_margin"):
        build_settings("SO", {"foot_end_margin": -0.01})
