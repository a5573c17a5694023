"""The tail strike in the transcription: impact first, then the smooth step.

The tail reaches the ground at the pop node ``k`` with the node's velocity
``dq[k]`` (the strike instant). The impact map turns it into ``dq+``; the
smooth step of node ``k`` (efforts, contact forces, gravity, with velocity
``dq+`` in its Coriolis terms) then takes ``dq+`` to ``dq[k+1]``:

    dq+       = impact(q[k], dq[k])
    M(q[k]) (dq[k+1] - dq+) / dt[k] + bias(q[k], dq+) = Q[k]
    q[k+1]    = q[k] + dt[k] dq[k+1]

Three maps (``ProblemSettings.impact``):

- ``"system"`` (default): the whole skater and board, see
  :mod:`trajopt.formulation.impact`; the impulses are variables, the contact modes
  complementarity products (always penalised: no schedule fixes them).
- ``"board"``: the board alone, frictionless Newton restitution at the tail
  through the board's mass matrix (the rider's velocities do not change).
- ``"paper"``: the paper's eq. 7 (only the board's vertical velocity changes),
  in the paper's order: after node k's smooth step (see :func:`add_impact`).

Impulses are variables in BW x master step (``N s / (BW * master_step)``), of
order one. Every map adds the same derived quantities, so the export does not
care which one ran: ``impact_dq`` (NQ, 1) the velocity after [m/s, rad/s],
``impact_normal`` (5, 1) and ``impact_tangential`` (2, 1) the impulses [N s]
(:data:`trajopt.formulation.impact.IMPACT_CONTACTS` order; tangential on the feet, along
the deck).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ollie_env.model import NQ
from trajopt.formulation import contacts
from trajopt.formulation.dynamics import eom_functions, mass_scale
from trajopt.formulation.impact import (
    FOOT_ROWS,
    TAIL_ROW,
    contact_rows,
    inelastic_rows,
    restitutions,
)
from trajopt.formulation.ollie_problem import OllieProblem

ACC_MAX_G = 200.0  # bound on the paper map's pop-node acceleration [g]
IMPULSE_MAX = 50.0  # bound on each impulse variable [BW x master step]


def impulse_unit(prob: OllieProblem) -> float:
    """N s per unit of an impulse variable."""
    return prob.params.body_weight * prob.settings.master_step


def add_impact(
    prob: OllieProblem, q_k, dq_k, dq_next, ground_gap_k, above_k, dt_k, feet_load_before=None
) -> tuple[ca.MX, ca.MX | None]:
    """Add the tail strike's impact map at the pop node.

    ``dq_next``: the next node's velocity; ``ground_gap_k`` (3, 1): gaps of the
    back wheel, front wheel and tail at the pop node [m]; ``above_k`` (2, 1):
    the feet's height above the deck [m]; ``dt_k``: the pop node's step [s];
    ``feet_load_before`` (2, 1): the feet's normal forces over the step into
    the strike [BW] (used with ``impact_foot_preload``).
    Returns the velocity node k's smooth step starts from and, where the map
    sets it, node k's acceleration [g] (None: the velocity step from there).

    The ``"paper"`` map keeps the paper's order, the smooth step first: with
    eq. 7 the tail's velocity does not reverse, so applied at the strike
    instant it would carry the tail into the ground. There node k's
    acceleration is a variable, the map acts on ``dq[k] + dt[k] ddq[k]`` and
    gives ``dq[k+1]``.
    """
    p, s = prob.params, prob.settings
    rows = contact_rows(prob.node_params)(q_k, *prob.design_args)
    jn, jt = rows[1], rows[2]
    acc_k = None
    before = dq_k
    if s.impact == "paper":
        acc_k = prob.variables.add("acc_pop", NQ, 1, -ACC_MAX_G, ACC_MAX_G)
        before = dq_k + dt_k * acc_k * p.gravity
    v_tail_before = ca.mtimes(jn[TAIL_ROW, :], before)
    prob.constraints.add("tail_approaches", v_tail_before, -np.inf, 0.0)
    if s.impact == "system":
        after, normal, tangential = _system(
            prob, q_k, dq_k, jn, jt, ground_gap_k, above_k, dt_k, feet_load_before
        )
    elif s.impact == "board":
        after, normal = _board_only(prob, dq_k, jn)
        tangential = ca.MX.zeros(2, 1)
    else:
        after, normal = _paper(prob, before, v_tail_before)
        tangential = ca.MX.zeros(2, 1)
        prob.constraints.equal("impact_map", dq_next - after)
    prob.derived["impact_dq_before"] = before
    prob.derived["impact_dq"] = after
    prob.derived["impact_normal"] = normal
    prob.derived["impact_tangential"] = tangential
    prob.extra_outputs["tail_impulse"] = normal[TAIL_ROW]
    return (dq_k, acc_k) if acc_k is not None else (after, None)


def _system(prob: OllieProblem, q_k, dq_k, jn, jt, ground_gap_k, above_k, dt_k, load_before):
    """Whole-system impact: momentum balance, restitution, modes by complementarity."""
    p, s, V, C = prob.params, prob.settings, prob.variables, prob.constraints
    v_hi = s.velocity_bounds()
    after = V.add("impact_dq", NQ, 1, -v_hi[:, None], v_hi[:, None])
    normal = V.add("impact_normal", 5, 1, 0.0, IMPULSE_MAX)
    inelastic = inelastic_rows(p)
    for row in set(range(5)) - set(inelastic) - {TAIL_ROW}:
        V.fix("impact_normal", row, 0, 0.0)  # compliant wheels take no impulse
    fric_pos = V.add("impact_friction_pos", 2, 1, 0.0, IMPULSE_MAX)
    fric_neg = V.add("impact_friction_neg", 2, 1, 0.0, IMPULSE_MAX)
    slip_pos = V.add("impact_slip_pos", 2, 1, 0.0, s.speed_max)
    slip_neg = V.add("impact_slip_neg", 2, 1, 0.0, s.speed_max)
    unit = impulse_unit(prob)
    tangential = fric_pos - fric_neg
    mass = eom_functions(prob.node_params)["mass_matrix"](q_k, *prob.design_args)
    generalised = ca.mtimes(jn.T, normal) + ca.mtimes(jt.T, tangential)
    scale = mass_scale(p)
    # momentum balance per generalised coordinate, in m/s (rad/s)
    C.equal("impact_momentum", (ca.mtimes(mass, after - dq_k) - unit * generalised) / scale)
    e = restitutions(p)
    v_before, v_after = ca.mtimes(jn, dq_k), ca.mtimes(jn, after)
    C.equal("impact_tail", v_after[TAIL_ROW] + e[TAIL_ROW] * v_before[TAIL_ROW])
    gaps = ca.vertcat(ground_gap_k[0], ground_gap_k[1], ground_gap_k[2], above_k[0], above_k[1])
    # a contact that is closed at the strike cannot approach after it; an open
    # one may close during the step, at most at the rate its gap allows
    separation = v_after[inelastic] + gaps[inelastic] / dt_k
    C.at_least("impact_separation", separation)
    feet = list(FOOT_ROWS)
    C.equal("impact_slip_split", ca.mtimes(jt, after) - (slip_pos - slip_neg))
    C.at_least(
        "impact_friction_cone",
        contacts.friction_cone(p.foot_friction, normal[feet], fric_pos, fric_neg),
    )
    products = [
        normal[inelastic] * gaps[inelastic],  # only closed contacts take impulses
        normal[inelastic] * separation,  # an impulse leaves its contact closed
        *contacts.coulomb_friction(
            p.foot_friction, normal[feet], fric_pos, fric_neg, slip_pos, slip_neg
        ),
    ]
    if s.impact_foot_preload is not None:
        # a foot takes an impulse only if it pressed with the preload before:
        # short >= preload - load, and impulse * short = 0
        short = V.add("impact_preload_short", 2, 1, 0.0, IMPULSE_MAX)
        preload = s.impact_foot_preload / p.body_weight
        C.at_least("impact_preload", short - (preload - load_before))
        products.append(normal[feet] * short)
    prob.products["impact"] = ca.vertcat(*products)
    return after, normal * unit, tangential * unit


def _board_only(prob: OllieProblem, dq_k, jn):
    """Frictionless restitution at the tail through the board's mass matrix alone."""
    p = prob.model
    board_mass = ca.diag(ca.vertcat(p.board_mass, p.board_mass, p.board_inertia))
    after_board, impulse = contacts.restitution_impulse(
        board_mass, jn[TAIL_ROW, :3], dq_k[:3], p.tail_restitution
    )
    normal = ca.vertcat(0, 0, impulse, 0, 0)
    return ca.vertcat(after_board, dq_k[3:]), normal


def _paper(prob: OllieProblem, dq_k, v_tail_before):
    """The paper's eq. 7: ``vy+ = vy- - e v_tail-`` for the board; nothing else changes."""
    p = prob.model
    jump = -p.tail_restitution * v_tail_before
    after = ca.vertcat(dq_k[0], dq_k[1] + jump, dq_k[2:])
    normal = ca.vertcat(0, 0, p.board_mass * jump, 0, 0)
    return after, normal


def impact_guess(prob_settings, p, q_k: np.ndarray, dq_k: np.ndarray) -> dict[str, np.ndarray]:
    """Starting values of the system impact's variables: the exact impact at the guess.

    ``q_k``, ``dq_k`` (NQ,): the guess at the pop node. Where the guess's tail
    does not approach the ground (no impact to solve), the velocity is kept.
    """
    from ollie_env import kinematics as kin
    from ollie_env.ground import Ground
    from trajopt.formulation.impact import model_impact

    s = prob_settings
    ground = Ground.from_settings(s.to_dict())
    points = kin.evaluate(p, q_k)["ground"][0, :3]  # back wheel, front wheel, tail
    try:
        sol = model_impact(p, q_k, dq_k, ground.height_at(points[:, 0]), closed_tol=5e-3)
    except ValueError:
        return {"impact_dq": dq_k[:, None]}
    unit = p.body_weight * s.master_step
    tangential = sol.tangential / unit
    height, _, jt = (np.asarray(v) for v in contact_rows(p)(q_k))
    slip = jt @ sol.dq_after
    return {
        "impact_dq": sol.dq_after[:, None],
        "impact_normal": sol.normal[:, None] / unit,
        "impact_friction_pos": np.maximum(tangential, 0)[:, None],
        "impact_friction_neg": np.maximum(-tangential, 0)[:, None],
        "impact_slip_pos": np.maximum(slip, 0)[:, None],
        "impact_slip_neg": np.maximum(-slip, 0)[:, None],
    }
