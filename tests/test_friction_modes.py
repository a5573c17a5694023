"""The exact-friction stage finished in the friction modes of a complementary
point (trajopt.solver.friction_modes): each loaded foot's mode is read off its
slip, and imposed by bounds so that every friction product vanishes on the
whole feasible set, while everything else keeps the stage's bounds."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from trajopt.formulation.problem import transcribe
from trajopt.formulation.schedule import schedule_from_guess
from trajopt.formulation.settings import build_settings
from trajopt.solver.friction_modes import (
    STICK_SLIP,
    friction_mode_bounds,
    read_friction_modes,
)
from trajopt.solver.guess import initial_guess
from trajopt.solver.nlp import Bounds


@pytest.fixture(scope="module")
def coulomb_stage():
    """SO's problem, its exact-friction stage's bounds, and a point inside
    them with three loaded back-foot nodes: one sliding forward, one back,
    one all but still."""
    params, settings = build_settings("SO")
    guess = initial_guess(params, settings)
    schedule = schedule_from_guess(params, settings, guess, "gaps")
    prob = transcribe(params, settings, dataclasses.replace(schedule, coulomb=True))
    bounds = Bounds.of(prob)
    V = prob.variables
    loaded = np.nonzero(V.unpack(bounds.ubx)["foot_normal"][0] > 0)[0]
    assert loaded.size >= 3, "SO's schedule loads the back foot at some nodes"
    values = {name: np.zeros(block.guess.shape) for name, block in V.blocks.items()}
    forward, back, still = loaded[:3]
    values["slip_pos"][0, forward] = 0.3
    values["slip_neg"][0, back] = 0.2
    values["slip_pos"][0, still] = STICK_SLIP / 10
    return prob, bounds, V.pack(values), (forward, back, still)


def test_the_modes_are_read_off_the_slip_of_the_loaded_feet(coulomb_stage):
    prob, bounds, x, (forward, back, still) = coulomb_stage
    modes = read_friction_modes(prob.variables, bounds.ubx, x)
    assert modes.slide_forward[0, forward] and modes.slide_back[0, back]
    unloaded = prob.variables.unpack(bounds.ubx)["foot_normal"] <= 0
    # every other loaded back-foot node has no slip at all: it sticks
    assert modes.stick[0, still] and modes.stick[0].sum() == (~unloaded[0]).sum() - 2
    masks = modes.stick | modes.slide_forward | modes.slide_back
    assert not (masks & unloaded).any() and (masks | unloaded).all()
    # the masks are disjoint
    assert int(modes.stick.sum() + modes.slide_forward.sum() + modes.slide_back.sum()) == int(
        masks.sum()
    )


def test_the_bounds_make_every_friction_product_vanish(coulomb_stage):
    prob, bounds, x, (forward, back, still) = coulomb_stage
    V = prob.variables
    modes = read_friction_modes(V, bounds.ubx, x)
    fixed = friction_mode_bounds(prob, bounds, modes)
    lo, hi = V.unpack(fixed.lbx), V.unpack(fixed.ubx)

    def zero(name, node):
        return lo[name][0, node] == 0 and hi[name][0, node] == 0

    # sliding forward: no backward slip, the friction pushes back (friction_neg)
    assert zero("slip_neg", forward) and zero("friction_pos", forward)
    assert hi["slip_pos"][0, forward] > 0 and hi["friction_neg"][0, forward] > 0
    assert zero("slip_pos", back) and zero("friction_neg", back)
    assert hi["slip_neg"][0, back] > 0 and hi["friction_pos"][0, back] > 0
    # sticking: no slip either way, the friction free inside its cone
    assert zero("slip_pos", still) and zero("slip_neg", still)
    assert hi["friction_pos"][0, still] > 0 and hi["friction_neg"][0, still] > 0
    # the cone is an equality where the foot slides, an inequality elsewhere
    cone = prob.constraints.slice_of("friction_cone")
    shape = V.unpack(bounds.ubx)["foot_normal"].shape
    upper = fixed.ubg[cone].reshape(shape, order="F")
    lower = fixed.lbg[cone].reshape(shape, order="F")
    assert upper[0, forward] == lower[0, forward] == 0 and upper[0, back] == 0
    assert np.isinf(upper[0, still])
    # an unloaded foot keeps no friction
    unloaded = V.unpack(bounds.ubx)["foot_normal"] <= 0
    assert (hi["friction_pos"][unloaded] == 0).all() and (hi["friction_neg"][unloaded] == 0).all()


def test_nothing_else_changes(coulomb_stage):
    prob, bounds, x, _ = coulomb_stage
    V = prob.variables
    fixed = friction_mode_bounds(prob, bounds, read_friction_modes(V, bounds.ubx, x))
    friction = {"slip_pos", "slip_neg", "friction_pos", "friction_neg"}
    for name, before in V.unpack(bounds.ubx).items():
        if name not in friction:
            assert np.array_equal(V.unpack(fixed.ubx)[name], before), name
            assert np.array_equal(V.unpack(fixed.lbx)[name], V.unpack(bounds.lbx)[name]), name
    cone = prob.constraints.slice_of("friction_cone")
    outside = np.ones(bounds.ubg.size, bool)
    outside[cone] = False
    assert np.array_equal(fixed.ubg[outside], bounds.ubg[outside])
    assert np.array_equal(fixed.lbg, bounds.lbg)
    # the stage's own bounds are left as they were
    assert np.array_equal(bounds.ubx, Bounds.of(prob).ubx)


def test_an_unknown_constraint_group_is_named():
    params, settings = build_settings("SO")
    prob = transcribe(params, settings)
    with pytest.raises(KeyError, match="no constraint group 'no_such_rows'"):
        prob.constraints.slice_of("no_such_rows")
