"""Scalar per-step features agree with the vectorised and CasADi definitions."""

from __future__ import annotations

import numpy as np
import pytest

from ollie_env import features as ft
from ollie_env import kinematics as kin
from ollie_env.ground import Ground
from ollie_env.model import JOINT_DOFS
from ollie_env.reference import ReferenceMotion, shipped_reference_path
from ollie_env.sim import OllieSim


@pytest.mark.parametrize("manoeuvre,node", [("SO", 30), ("OD", 25), ("OU", 40)])
def test_step_features_match_the_model_kinematics(manoeuvre, node):
    ref = ReferenceMotion.load(shipped_reference_path(manoeuvre))
    sim = OllieSim(ground=Ground.from_settings(ref.meta["settings"]))
    sim.set_state_from_reference(ref, node)
    for k in range(3):  # move off the reference, so the state is the simulator's own
        sim.step(ref["u"][node + k])
    body = sim.body_state()
    q, dq = sim.coordinates()
    qj, dqj = ft.joint_coordinates(
        sim.params, body["pos"], body["angle"], body["vel"], body["omega"]
    )
    np.testing.assert_allclose(qj, q[list(JOINT_DOFS)], atol=1e-12)
    np.testing.assert_allclose(dqj, dq[list(JOINT_DOFS)], atol=1e-12)
    geometry = ft.contact_geometry(sim.params, sim.ground, body["pos"], body["angle"])
    points = kin.evaluate(sim.params, q[None])["ground"][0]
    gaps = points[:, 1] - sim.ground.height_at(points[:, 0])
    np.testing.assert_allclose(geometry["wheel_gap"], gaps[:2], atol=1e-12)
    assert geometry["tail_gap"] == pytest.approx(gaps[2], abs=1e-12)
    assert geometry["nose_gap"] == pytest.approx(gaps[3], abs=1e-12)
    np.testing.assert_allclose(
        geometry["feet_deck"], ft.feet_deck(sim.params, body["pos"], body["angle"]), atol=1e-12
    )
