"""Where a node's equations of motion hold (``eom_point``): at the node, or at
its step's midpoint (the implicit midpoint rule with the trapezoidal positions)."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from ollie_env.model import SkaterParams
from ollie_env.reference import ReferenceMotion, shipped_reference_path
from tests.helpers import PREVIOUS_SO, RIGID_REFERENCES
from trajopt.formulation.dynamics import eom_functions, eom_state, forward_dynamics
from trajopt.formulation.problem import eom_row_scale
from trajopt.formulation.settings import ProblemSettings
from trajopt.outputs.audit import audit
from trajopt.outputs.step_error import integration_defects

#: a flying, spinning rider: legs swinging at 20 rad/s and extending at 2 m/s
FLYING_Q = np.array([0.2, 0.4, 0.3, 0.2, 1.1, -0.2, 1.6, 0.4, 0.3, -0.3, 0.25])
FLYING_DQ = np.array([2.0, -3.0, 8.0, 1.5, 0.5, -6.0, 4.0, 20.0, 2.0, -18.0, -1.5])
EFFORT = np.array([40.0, -120.0, 300.0, 90.0, -250.0])  # U_NAMES order, N m and N


def test_eom_state_of_start_and_midpoint():
    q = np.arange(12.0).reshape(3, 4)
    dq_start = q + 100.0
    dq = q + 200.0
    same_q, same_dq = eom_state("start", q, dq_start, dq)
    assert same_q is q and same_dq is dq_start
    q_mid, dq_mid = eom_state("midpoint", q, dq_start, dq)
    np.testing.assert_allclose(q_mid[:, 0], (q[:, 0] + q[:, 1]) / 2)
    np.testing.assert_allclose(dq_mid[:, 2], (dq_start[:, 2] + dq[:, 3]) / 2)
    np.testing.assert_allclose(q_mid[:, -1], q[:, -1])  # the last node has no step
    np.testing.assert_allclose(dq_mid[:, -1], dq[:, -1])
    symbolic = ca.MX.sym("q", 3, 4)
    assert eom_state("midpoint", symbolic, symbolic, symbolic)[0].shape == (3, 4)


def _flight(p: SkaterParams, dt: float, steps: int, substeps: int = 50):
    """The continuous motion with the efforts held (RK4), sampled every ``dt``."""
    q, dq = FLYING_Q.copy(), FLYING_DQ.copy()
    qs, dqs = [q], [dq]
    h = dt / substeps

    def acc(x, v):
        return forward_dynamics(p, x, v, u=EFFORT)

    for _ in range(steps * substeps):
        k1 = (dq, acc(q, dq))
        k2 = (dq + h / 2 * k1[1], acc(q + h / 2 * k1[0], dq + h / 2 * k1[1]))
        k3 = (dq + h / 2 * k2[1], acc(q + h / 2 * k2[0], dq + h / 2 * k2[1]))
        k4 = (dq + h * k3[1], acc(q + h * k3[0], dq + h * k3[1]))
        q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        dq = dq + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        qs.append(q), dqs.append(dq)
    return np.array(qs[::substeps]).T, np.array(dqs[::substeps]).T


def _largest_residual(p: SkaterParams, point: str, dt: float) -> float:
    """The largest scaled EOM residual of the continuous motion sampled every ``dt``."""
    q, dq = _flight(p, dt, steps=4)
    acc = np.diff(dq, axis=1) / dt
    residual = eom_functions(p)["residual"]
    q_e, dq_e = eom_state(point, q, dq, dq)
    none = (np.zeros(2), np.zeros((2, 2)), np.zeros(2))  # no contact, no hard stop
    rows = [
        np.asarray(residual(q_e[:, n], dq_e[:, n], acc[:, n], EFFORT, *none)).ravel()
        for n in range(acc.shape[1])
    ]
    return float(np.abs(np.array(rows) / eom_row_scale(p)).max())


def test_midpoint_equations_are_second_order_on_the_continuous_motion():
    """The continuous motion, sampled at the nodes, nearly satisfies the
    midpoint equations but not the node's own: halving the step halves the
    node's residual (first order) and quarters the midpoint's (second). A
    reference solved at the midpoint is one a simulator reproduces step by step."""
    p = SkaterParams()
    start = [_largest_residual(p, "start", dt) for dt in (0.01, 0.005)]
    mid = [_largest_residual(p, "midpoint", dt) for dt in (0.01, 0.005)]
    assert 1.6 < start[0] / start[1] < 2.5, start
    assert mid[0] / mid[1] > 3.3, mid
    assert mid[0] < 0.1 * start[0], (start, mid)


def test_midpoint_rejects_the_papers_impact():
    with pytest.raises(ValueError, match="eom_point=midpoint"):
        ProblemSettings(manoeuvre="SO", impact="paper", eom_point="midpoint")
    with pytest.raises(ValueError, match="eom_point must be one of"):
        ProblemSettings(manoeuvre="SO", eom_point="end")


def test_the_papers_impact_chosen_alone_solves_at_the_start_of_each_step():
    """The midpoint rule is the default; ``--impact paper`` alone switches to the
    rule its map needs, and asking for both is still an error."""
    from trajopt.formulation.settings import build_settings

    assert build_settings("SO")[1].eom_point == "midpoint"
    assert build_settings("SO", {"impact": "paper"})[1].eom_point == "start"
    assert build_settings("SO", {"impact": "board"})[1].eom_point == "midpoint"
    with pytest.raises(ValueError, match="eom_point=midpoint"):
        build_settings("SO", {"impact": "paper", "eom_point": "midpoint"})


def test_audit_reads_the_eom_point_from_the_file():
    """A reference solved at one point fails the other point's equations."""
    ref = ReferenceMotion.load(shipped_reference_path("OD"))
    point = ref.meta["settings"].get("eom_point", "start")
    other = "start" if point == "midpoint" else "midpoint"
    assert audit(ref).errors["eom"] < 1e-5
    meta = {**ref.meta, "settings": {**ref.meta["settings"], "eom_point": other}}
    assert audit(ReferenceMotion(dict(ref.arrays), meta)).errors["eom"] > 1e-3


#: the four default solves under the midpoint rule (docs/physical_fidelity.md,
#: "Where the one-step defects come from"; their commands are in their meta)
MIDPOINT_REFERENCES = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "midpoint"


def test_a_midpoint_reference_audits_at_its_own_point():
    ref = ReferenceMotion.load(MIDPOINT_REFERENCES / "od.npz")
    assert ref.meta["settings"]["eom_point"] == "midpoint"
    result = audit(ref)
    assert result.passed, result.failures
    meta = {**ref.meta, "settings": {**ref.meta["settings"], "eom_point": "start"}}
    assert audit(ReferenceMotion(dict(ref.arrays), meta)).errors["eom"] > 1e-3


def test_the_midpoint_rule_removes_the_integrators_part_of_the_defect():
    """The start-point SO's step is far from the continuous motion under its
    own forces; the midpoint SOs' are not (all solved from the default guess:
    the previous shipped SO, the midpoint one of 2026-12-18 and today's)."""
    start = integration_defects(ReferenceMotion.load(PREVIOUS_SO))
    assert np.percentile(start, 90) > 0.2
    for path in (MIDPOINT_REFERENCES / "so.npz", shipped_reference_path("SO")):
        mid = integration_defects(ReferenceMotion.load(path))
        assert np.percentile(mid, 90) < 0.05 and mid.max() < 0.2, path


def test_a_midpoint_files_foot_loads_are_read_in_the_frame_where_they_act():
    """Its foot forces are rotated by the deck's angle at each step's midpoint:
    read there, the rigid-wheeled RO shipped until 2026-12-24 carries exactly
    its 30 N touch load on the front foot through its flight; read on the
    node's deck normal, 1-2 N less."""
    from ollie_env.metrics import contact_loads

    ref = ReferenceMotion.load(RIGID_REFERENCES / "ro.npz")
    assert ref.meta["settings"]["eom_point"] == "midpoint"
    front = ref.contact("front_foot")
    loads = contact_loads(ref)[28:32, front]
    on_node_normal = np.einsum(
        "nj,nj->n", ref["contact_force"][28:32, front], ref["contact_normal"][28:32, front]
    )
    assert loads == pytest.approx(30.0, abs=1e-3)
    assert np.all(on_node_normal < 29.5)
