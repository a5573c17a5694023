"""Turn a solved NLP into a :class:`ollie_env.reference.ReferenceMotion`."""

from __future__ import annotations

import numpy as np

import ollie_env
from ollie_env import kinematics as kin
from ollie_env.ground import Ground
from ollie_env.model import BODY_NAMES, FEET, GROUND_POINTS, Q_NAMES, U_NAMES, SkaterParams
from ollie_env.reference import FORMAT_NAME, FORMAT_VERSION, ReferenceMotion
from trajopt.formulation.dynamics import eom_state
from trajopt.formulation.impact import FOOT_ROWS, IMPACT_CONTACTS
from trajopt.formulation.settings import ProblemSettings
from trajopt.outputs.provenance import platform_record
from trajopt.solver.grid import start_grid_bits

CONTACT_NAMES = GROUND_POINTS + FEET


def node_times(s: ProblemSettings, h: np.ndarray) -> np.ndarray:
    """Node times [s] from the step factors."""
    return np.concatenate([[0.0], np.cumsum(s.master_step * np.ravel(h))])


def ground_under(s: ProblemSettings, x: np.ndarray, solved: np.ndarray | None) -> np.ndarray:
    """Ground height [m] under points at ``x``; the optimizer's own value where given."""
    if solved is not None and s.has_step:
        return solved
    return Ground.from_settings(s.to_dict()).height_at(x)


def reference_from_values(
    p: SkaterParams, s: ProblemSettings, values: dict[str, np.ndarray], stats: dict
) -> ReferenceMotion:
    """Build the reference arrays from the NLP's variable blocks (BW-scaled forces).

    ``values`` also holds the derived accelerations "acc" (NQ, N) [g]; see
    :meth:`trajopt.formulation.problem.OllieProblem.with_derived`.
    """
    bw = p.body_weight
    q, dq = values["q"].T, values["dq"].T
    ddq = values["acc"].T * p.gravity
    t = node_times(s, values["h"])
    n = q.shape[0]
    k = kin.evaluate(p, q, dq, ddq)
    e_s, n_s = kin.deck_axes_numeric(q[:, 2])
    midpoint = s.eom_point == "midpoint"
    if midpoint:  # node n's forces act, and its bodies balance, at its step's midpoint
        start = _step_start(s, dq, values)
        q_mid, dq_mid = (a.T for a in eom_state("midpoint", q.T, start.T, dq.T))
        k_mid = kin.evaluate(p, q_mid, dq_mid, ddq)
        k["acc"], k["alpha"] = k_mid["acc"], k_mid["alpha"]
        e_mid, n_mid = kin.deck_axes_numeric(q_mid[:, 2])
    else:
        e_mid, n_mid = e_s, n_s

    points = np.concatenate([k["ground"], k["feet"]], axis=1)  # (N, 6, 2)
    normals = np.zeros_like(points)
    normals[:, :4] = [0.0, 1.0]
    normals[:, 4:] = n_s[:, None, :]
    solved_ground = values.get("ground_height")
    ground = ground_under(
        s, k["ground"][:, :, 0], None if solved_ground is None else solved_ground.T
    )
    gap = np.concatenate([k["ground"][:, :, 1] - ground, k["feet_deck"][:, :, 1]], axis=1)
    # slip: velocity along the tangent (normal rotated by -90 deg)
    vel_ground = np.stack(
        [
            k["vel"][:, 0, :] + _spin_velocity(dq[:, 2], k["ground"][:, j] - q[:, :2])
            for j in range(4)
        ],
        axis=1,
    )
    slip = np.concatenate([vel_ground[:, :, 0], k["feet_deck_vel"][:, :, 0]], axis=1)

    force = np.zeros((n, len(CONTACT_NAMES), 2))
    force[:, 0, 1] = values["wheel"][0] * bw
    force[:, 1, 1] = values["wheel"][1] * bw
    tangential = (values["friction_pos"] - values["friction_neg"]).T * bw  # (N, 2)
    normal = values["foot_normal"].T * bw
    for j in range(2):
        force[:, 4 + j] = tangential[:, j, None] * e_mid + normal[:, j, None] * n_mid
    impact_nodes = np.array([] if s.pop_node is None else [s.pop_node], dtype=np.int64)
    impacts = {}
    if s.pop_node is not None:
        impacts = impact_arrays(p, q[s.pop_node], ddq[s.pop_node], values)
        step_acc, step_alpha = impacts.pop("_acc"), impacts.pop("_alpha")
        if s.impact != "paper" and not midpoint:
            # the smooth step of the impact node starts from the velocity after
            # the impact: its body accelerations are those of that velocity
            k["acc"][s.pop_node], k["alpha"][s.pop_node] = step_acc, step_alpha

    u = values["u"].T.copy()
    u *= bw  # torques in BW*m -> N*m and forces in BW -> N
    arrays = {
        "t": t,
        "q": q,
        "dq": dq,
        "ddq": ddq,
        "q_names": np.array(Q_NAMES),
        "u": u,
        "u_names": np.array(U_NAMES),
        "body_names": np.array(BODY_NAMES),
        "body_mass": np.array(p.body_masses()),
        "body_inertia": np.array(p.body_inertias()),
        "body_pos": k["pos"],
        "body_angle": k["ang"],
        "body_vel": k["vel"],
        "body_omega": k["omega"],
        "body_acc": k["acc"],
        "body_alpha": k["alpha"],
        "contact_names": np.array(CONTACT_NAMES),
        "contact_surface": np.array(["ground"] * 4 + ["deck"] * 2),
        "contact_point": points,
        "contact_normal": normals,
        "contact_gap": gap,
        "contact_slip": slip,
        "contact_force": force,
        "impact_nodes": impact_nodes,
        "joint_stop_force": (values["stop_out"] - values["stop_in"]).T * bw,
        **impacts,
    }
    meta = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "toolkit_version": ollie_env.__version__,
        "manoeuvre": s.manoeuvre,
        "params": p.to_dict(),
        "settings": s.to_dict(),
        "solver": stats,
        "platform": platform_record(),
        "units": "SI; forces on the contact owner from the surface; world frame x forward, y up",
    }
    return ReferenceMotion(arrays, meta)


def impact_arrays(
    p: SkaterParams, q_k: np.ndarray, ddq_k: np.ndarray, values: dict
) -> dict[str, np.ndarray]:
    """The impact's arrays (one impact, K = 1) from the derived ``impact_*`` blocks.

    ``impact_impulse`` (1, C, 2): world-frame impulse on each contact's owner
    from its surface [N s]; ``impact_dq`` (1, 2, Q) and ``impact_body_vel``
    (1, 2, B, 2), ``impact_body_omega`` (1, 2, B): before [0] and after [1].
    Also ``_acc`` and ``_alpha``: the bodies' accelerations of the smooth step
    that follows, at the velocity after the impact.
    """
    before, after = np.ravel(values["impact_dq_before"]), np.ravel(values["impact_dq"])
    normal = np.ravel(values["impact_normal"])  # IMPACT_CONTACTS order
    tangential = np.ravel(values["impact_tangential"])
    e_s, n_s = (a[0] for a in kin.deck_axes_numeric(np.array([q_k[2]])))
    impulse = np.zeros((len(CONTACT_NAMES), 2))
    for row, name in enumerate(IMPACT_CONTACTS):
        j = CONTACT_NAMES.index(name)
        if row in FOOT_ROWS:
            impulse[j] = tangential[row - FOOT_ROWS[0]] * e_s + normal[row] * n_s
        else:
            impulse[j, 1] = normal[row]
    before_k = kin.evaluate(p, q_k, before)
    after_k = kin.evaluate(p, q_k, after, ddq_k)
    return {
        "impact_impulse": impulse[None],
        "impact_dq": np.stack([before, after])[None],
        "impact_body_vel": np.stack([before_k["vel"][0], after_k["vel"][0]])[None],
        "impact_body_omega": np.stack([before_k["omega"][0], after_k["omega"][0]])[None],
        "_acc": after_k["acc"][0],
        "_alpha": after_k["alpha"][0],
    }


def _step_start(s: ProblemSettings, dq: np.ndarray, values: dict) -> np.ndarray:
    """The velocity each node's step starts from (N, NQ): ``dq``, but after the
    impact at the strike node."""
    start = dq.copy()
    if s.pop_node is not None and s.impact != "paper":
        start[s.pop_node] = np.ravel(values["impact_dq"])
    return start


def _spin_velocity(omega: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """Velocity ``omega x rel`` of points rigidly attached to a spinning body."""
    return np.column_stack([-omega * rel[:, 1], omega * rel[:, 0]])


def solution_reference(p: SkaterParams, s: ProblemSettings, result, **extra) -> ReferenceMotion:
    """The reference of a :class:`trajopt.solver.solve.SolveResult`, with its statistics and facts.

    ``meta.solver.solved`` is True when IPOPT succeeded, J_P is below tolerance
    and every fact of the manoeuvre holds.
    """
    from trajopt.outputs.facts import check_facts

    stats = {
        "status": result.status,
        "success": result.success,
        "iterations": result.iterations,
        "wall_time_s": round(result.wall_time, 3),
        "J_F": result.objective["J_F"],
        "J_tau": result.objective["J_tau"],
        "J_P": result.objective["J_P"],
        "max_complementarity": result.max_complementarity,
        "max_constraint_violation": result.max_violation,
        "stages": result.stage_log,
        "tail_impulse": result.extras.get("tail_impulse", 0.0),
        "contact_sequence": result.contact_sequence,
        # each stage's tolerance and iteration limit are in its "stages" entry
        "ipopt": {"linear_solver": "mumps"},
        # the grid IPOPT's inputs were rounded to (trajopt.solver.grid; None: none)
        "start_grid_bits": start_grid_bits(),
        **extra,
    }
    # a designed board: the chosen geometry (and the deck mass it implies)
    p = result.params
    ref = reference_from_values(p, s, result.values, stats)
    facts = check_facts(ref, s)
    ref.meta["solver"]["facts"] = {f.name: f.holds for f in facts}
    ref.meta["solver"]["fact_details"] = {f.name: f.detail for f in facts}
    ref.meta["solver"]["solved"] = bool(result.solved and all(f.holds for f in facts))
    return ref
