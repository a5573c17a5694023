"""Re-check a reference against the current model, body by body.

A reference is only as good as the model that made it. :func:`audit` recomputes
from the file's arrays (not the optimizer's internals) the equation-of-motion
residuals, the integrator and impact map, and every contact rule, so a change
to the model cannot leave a shipped reference stale silently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ollie_env import kinematics as kin
from ollie_env import metrics
from ollie_env.model import (
    BODY_NAMES,
    SkaterParams,
    mean_wheel_spring_force,
    path_mean_wheel_spring_force_from_heights,
)
from ollie_env.reference import ReferenceMotion
from trajopt.formulation import contacts
from trajopt.formulation.dynamics import eom_functions, eom_state, step_velocity
from trajopt.formulation.impact import IMPACT_CONTACTS, impact_errors
from trajopt.formulation.problem import eom_row_scale

TOLERANCES = {
    "eom": 1e-5,  # scaled residual (acceleration in g)
    "integrator": 1e-6,  # m, m/s
    "impact": 1e-5,  # m/s: momentum balance (or the map), body velocities
    "impact_restitution": 1e-5,  # m/s
    "impact_energy": 1e-6,  # J gained (a physical impact loses energy)
    "impact_rules": 1e-5,  # N s, m/s: pushing impulses, closed contacts, friction
    #: N s: a foot's impulse times the fraction of impact_foot_preload it lacked
    "impact_preload": 1e-5,
    "penetration": 1e-5,  # m (a compliant wheel's depth is its spring's, not penetration)
    "wheel_law": 1e-5,  # BW: compliant wheels' forces against their spring law
    "negative_force": 1e-5,  # BW
    "complementarity": 1e-5,  # BW*m and BW*m/s
    "friction_cone": 1e-5,  # BW
    "friction_direction": 1e-5,  # BW*m/s
}


@dataclass(frozen=True)
class AuditResult:
    errors: dict[str, float]

    @property
    def failures(self) -> dict[str, float]:
        return {k: v for k, v in self.errors.items() if v > TOLERANCES[k]}

    @property
    def passed(self) -> bool:
        return not self.failures


@dataclass(frozen=True)
class EomInputs:
    """What a file says enters each node's equations of motion (N rows, SI).

    ``step_start``: the velocity each node's step starts from (``dq``, but
    after the impact at the strike node; files without impact arrays and the
    paper's map: ``dq``). ``q_eom``, ``dq_eom``: the state the equations hold
    at (``meta.settings.eom_point``: the node, or its step's midpoint).
    ``wheels``: the wheels' vertical forces; ``f_t``, ``f_n``: the feet's
    forces in the deck frame of that state; ``stops``: the hard-stop forces.
    """

    step_start: np.ndarray  # (N, NQ)
    q_eom: np.ndarray  # (N, NQ)
    dq_eom: np.ndarray  # (N, NQ)
    wheels: np.ndarray  # (N, 2) N
    f_t: np.ndarray  # (N, 2) N, back and front foot
    f_n: np.ndarray  # (N, 2) N
    stops: np.ndarray  # (N, 2) N

    def feet_blocks(self, nodes: int) -> np.ndarray:
        """The first ``nodes`` nodes' foot forces as (2, 2) blocks side by side,
        rows (tangential, normal), columns the feet: a mapped EOM's input."""
        blocks = np.zeros((2, 2 * nodes))
        for j in range(2):
            blocks[0, j::2] = self.f_t[:nodes, j]
            blocks[1, j::2] = self.f_n[:nodes, j]
        return blocks


def eom_inputs(ref: ReferenceMotion) -> EomInputs:
    """:class:`EomInputs` of a reference, read off its arrays."""
    settings = ref.meta.get("settings", {})
    q, dq = ref["q"], ref["dq"]
    start = metrics.step_start_velocity(ref)
    point = settings.get("eom_point", "start")
    q_eom, dq_eom = (a.T for a in eom_state(point, q.T, start.T, dq.T))
    force = ref["contact_force"]
    wheels = force[:, [ref.contact("back_wheel"), ref.contact("front_wheel")], 1]
    feet = force[:, [ref.contact("back_foot"), ref.contact("front_foot")]]
    f_t, f_n = kin.deck_components(q_eom[:, 2], feet)
    stops = ref.arrays.get("joint_stop_force", np.zeros((ref.nodes, 2)))
    return EomInputs(start, q_eom, dq_eom, wheels, f_t, f_n, stops)


def params_of(ref: ReferenceMotion) -> SkaterParams:
    return SkaterParams.from_dict(ref.meta["params"])


def audit(ref: ReferenceMotion, params: SkaterParams | None = None) -> AuditResult:
    """Check dynamics, integrator, impact and contact rules of a reference."""
    p = params or params_of(ref)
    settings = ref.meta.get("settings", {})
    bw = p.body_weight
    f = eom_functions(p)
    q, dq, ddq, u, t = ref["q"], ref["dq"], ref["ddq"], ref["u"], ref["t"]
    n = ref.nodes
    ci = {name: ref.contact(name) for name in ref["contact_names"]}
    feet_idx = [ci["back_foot"], ci["front_foot"]]
    scale = eom_row_scale(p)
    impacts = ref["impact_nodes"].tolist()
    has_arrays = "impact_dq" in ref.arrays
    kind = settings.get("impact", "board")
    inputs = eom_inputs(ref)
    dq_step, wheels, f_t, f_n = inputs.step_start, inputs.wheels, inputs.f_t, inputs.f_n
    residual = f["residual"].map(n)(
        inputs.q_eom.T,
        inputs.dq_eom.T,
        ddq.T,
        u.T,
        wheels.T,
        inputs.feet_blocks(n),
        inputs.stops.T,
    )
    eom_err = float(np.abs(np.asarray(residual) / scale[:, None]).max())

    dt = np.diff(t)
    velocity = step_velocity(settings.get("position_rule", "euler"), dq_step[:-1], dq[1:])
    pos_err = np.abs(q[1:] - q[:-1] - dt[:, None] * velocity).max()
    vel_step = dq[1:] - dq_step[:-1] - dt[:, None] * ddq[:-1]
    impact = {
        "impact": 0.0,
        "impact_restitution": 0.0,
        "impact_energy": 0.0,
        "impact_rules": 0.0,
        "impact_preload": 0.0,
    }
    for i, k in enumerate(impacts):
        if not has_arrays or kind == "paper":  # the map after the step (older files too)
            before = dq[k] + dt[k] * ddq[k]
            expected = _impact_after(p, q[k], dq[k], before, kind)
            impact["impact"] = max(impact["impact"], float(np.abs(dq[k + 1] - expected).max()))
            vel_step[k] = 0.0
            continue
        for name, value in _impact_errors(p, ref, i, k, kind).items():
            impact[name] = max(impact[name], value)
    vel_err = np.abs(vel_step).max()

    gaps = ref["contact_gap"]
    wheel_idx = [ci["back_wheel"], ci["front_wheel"]]
    rigid = [i for i in range(gaps.shape[1]) if not (p.compliant_wheels and i in wheel_idx)]
    penetration = float(max(0.0, -gaps[:, rigid].min()))
    normals_bw = np.column_stack([wheels, f_n]) / bw
    negative = float(max(0.0, -normals_bw.min()))
    gap_idx = wheel_idx + feet_idx
    gap_next = np.vstack([gaps[1:, gap_idx], gaps[-1:, gap_idx]])
    law = 0.0
    if p.compliant_wheels:  # the wheels obey their spring law instead
        step_law = ref.meta.get("settings", {}).get("wheel_step_law", "ends")
        law = _wheel_law_error(p, wheels, gaps[:, wheel_idx], t, step_law)
        gap_next[:, :2] = 0.0
    comp = np.abs(normals_bw * gap_next).max()
    mu = p.foot_friction
    cone = float(max(0.0, (np.abs(f_t) - mu * f_n).max() / bw))
    slip = ref["contact_slip"][:, feet_idx]
    slip_next = np.vstack([slip[1:], slip[-1:]])
    # friction on the foot opposes its slip; while slipping it sits on the cone
    opposing = float(max(0.0, (f_t * slip_next).max() / bw))
    below_cone = (mu * f_n - np.abs(f_t)) / bw
    sliding = float(np.abs(below_cone * slip_next).max())
    errors = {
        "eom": eom_err,
        "integrator": float(max(pos_err, vel_err)),
        **impact,
        "penetration": penetration,
        "wheel_law": law,
        "negative_force": negative,
        "complementarity": float(max(comp, sliding)),
        "friction_cone": cone,
        "friction_direction": opposing,
    }
    return AuditResult(errors)


def _wheel_law_error(
    p: SkaterParams, forces: np.ndarray, gaps: np.ndarray, t: np.ndarray, step_law: str = "ends"
) -> float:
    """Largest departure [BW] of compliant wheels' forces (N, 2) from their
    law, the transcription's rule (``trajopt.formulation.problem``) that the
    file's ``wheel_step_law`` names: the mean of the spring force at each
    step's two ends, or along the wheel's path over it; depth ``-gap``."""
    dt = np.append(np.diff(t), t[-1] - t[-2])[:, None]
    if step_law == "path":
        gaps_next = np.vstack([gaps[1:], gaps[-1:]])
        law = path_mean_wheel_spring_force_from_heights(p, gaps, gaps_next, dt)
    else:
        depth = np.maximum(-gaps, 0.0)
        depth_next = np.vstack([depth[1:], depth[-1:]])
        law = mean_wheel_spring_force(p, depth, depth_next, (depth_next - depth) / dt)
    return float(np.abs(forces - law).max() / p.body_weight)


def _impact_errors(p: SkaterParams, ref: ReferenceMotion, i: int, k: int, kind: str) -> dict:
    """Errors of impact ``i`` (at node ``k``) from the file's impact arrays."""
    before, after = ref["impact_dq"][i]
    if kind in ("board", "paper", "consistent"):
        expected = _impact_after(p, ref["q"][k], before, before, kind)
        return {"impact": float(np.abs(after - expected).max())}
    # the impulses in the impact's rows: normal along each contact's normal,
    # tangential along the deck (feet)
    names = list(ref["contact_names"])
    impulse = ref["impact_impulse"][i]
    normals = ref["contact_normal"][k]
    normal = np.array([impulse[names.index(c)] @ normals[names.index(c)] for c in IMPACT_CONTACTS])
    e_s = np.array([np.cos(ref["q"][k, 2]), np.sin(ref["q"][k, 2])])
    tangential = np.array([impulse[names.index(c)] @ e_s for c in IMPACT_CONTACTS[3:]])
    gaps = np.array([ref["contact_gap"][k, names.index(c)] for c in IMPACT_CONTACTS])
    dt = float(ref["t"][k + 1] - ref["t"][k])
    errors = impact_errors(p, ref["q"][k], before, after, normal, tangential, gaps, dt)
    # the bodies' velocities before and after are those of impact_dq
    vel = kin.evaluate(p, np.stack([ref["q"][k]] * 2), ref["impact_dq"][i])
    order = [ref.body(name) for name in BODY_NAMES]
    body = max(
        np.abs(vel["vel"] - ref["impact_body_vel"][i][:, order]).max(),
        np.abs(vel["omega"] - ref["impact_body_omega"][i][:, order]).max(),
        np.abs(before - ref["dq"][k]).max(),
    )
    errors["impact"] = max(errors["impact"], float(body))
    preload = ref.meta.get("settings", {}).get("impact_foot_preload")
    if preload is not None and k > 0:
        # a foot's impulse needs the preload over the step into the strike [N s]
        loads = metrics.contact_loads(ref)[k - 1]
        load = np.array([loads[names.index(c)] for c in IMPACT_CONTACTS[3:]])
        shortfall = np.maximum(preload - load, 0.0) / preload
        errors["impact_preload"] = float(np.max(np.abs(normal[3:]) * shortfall))
    return errors


def _impact_after(
    p: SkaterParams, q: np.ndarray, dq: np.ndarray, before: np.ndarray, impact: str
) -> np.ndarray:
    """Velocity after the tail impact predicted by the model's impact map."""
    half = p.deck_length / 2
    jac = np.array([[0.0, 1.0, -half * np.cos(q[2])]])  # d(tail y)/d(board q)
    after = before.copy()
    if impact == "paper":
        v_tail = dq[1] - half * np.cos(q[2]) * dq[2]
        after[1] = -p.tail_restitution * v_tail + before[1]
        return after
    mass = np.diag([p.board_mass, p.board_mass, p.board_inertia])
    board_after, _ = contacts.restitution_impulse(mass, jac, before[:3], p.tail_restitution)
    after[:3] = np.asarray(board_after).ravel()
    return after
