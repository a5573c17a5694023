"""Transcription of the ollie into a nonlinear program (paper section II-B).

Decision variables live on N nodes; the dynamics are enforced with
semi-implicit Euler (paper eqs. 2-3) and per-node step factors ``h_n``. Forces
are decision variables in body weights (BW) and accelerations (expressions of
the velocities, see :func:`node_accelerations`) in g, so the NLP sees numbers
of order one. Contacts come from :mod:`trajopt.formulation.contacts`; the
manoeuvre's boundary conditions from :class:`trajopt.formulation.settings.ProblemSettings`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ollie_env import kinematics as kin
from ollie_env.model import (
    NQ,
    NU,
    U_IS_FORCE,
    SkaterParams,
    mean_wheel_spring_force,
    path_mean_wheel_spring_force,
    wheel_spring_force,
)
from trajopt.formulation import contacts
from trajopt.formulation.design import MIN_OVERHANG, BoardDesign, design_inputs, parse_design
from trajopt.formulation.dynamics import eom_functions, eom_state, mass_scale, step_velocity
from trajopt.formulation.impact_nlp import add_impact
from trajopt.formulation.limits import (
    add_foot_approach,
    add_human_limits,
    add_step_corner_clearance,
    add_stop_path,
)
from trajopt.formulation.nlp_blocks import DecisionVariables
from trajopt.formulation.objective import add_objective
from trajopt.formulation.ollie_problem import OllieProblem
from trajopt.formulation.schedule import ContactSchedule
from trajopt.formulation.settings import ProblemSettings

#: deepest a compliant wheel may sink into the ground [m]
WHEEL_DEPTH_MAX = 0.1


def eom_row_scale(p: SkaterParams) -> np.ndarray:
    """Per-row scale of the EOM residual: the diagonal of M at a standing pose times g."""
    return mass_scale(p) * p.gravity


@dataclass
class NodeFunctions:
    """Per-node SX functions, mapped over the nodes by the transcription."""

    eom: ca.Function  # scaled EOM residual
    geometry: ca.Function  # contact geometry of one node


def build_node_functions(p: SkaterParams) -> NodeFunctions:
    bw, g = p.body_weight, p.gravity
    q, dq, acc = ca.SX.sym("q", NQ), ca.SX.sym("dq", NQ), ca.SX.sym("acc", NQ)
    u = ca.SX.sym("u", NU)
    wheel, stops = ca.SX.sym("wheel", 2), ca.SX.sym("stops", 2)
    tangential, normal = ca.SX.sym("ft", 2), ca.SX.sym("fn", 2)
    effort_si = ca.vertcat(*[u[k] * bw for k in range(NU)])
    feet_si = ca.vertcat(tangential.T, normal.T) * bw
    extra = design_inputs(p)  # a designed board's geometry, a last input
    residual = eom_functions(p)["residual"](
        q, dq, acc * g, effort_si, wheel * bw, feet_si, stops * bw, *extra
    )
    residual = residual / eom_row_scale(p)
    eom = ca.Function(
        "eom_scaled", [q, dq, acc, u, wheel, tangential, normal, stops, *extra], [residual]
    )
    points = kin.ground_points(q, p)
    fb, ff = kin.feet(q, p)
    along_b, above_b = kin.to_deck_frame(q, fb)
    along_f, above_f = kin.to_deck_frame(q, ff)
    along = ca.vertcat(along_b, along_f)
    geometry = ca.Function(
        "geometry",
        [q, dq, *extra],
        [
            ca.vertcat(*[pt[0] for pt in points]),
            ca.vertcat(*[pt[1] for pt in points]),
            along,
            ca.vertcat(above_b, above_f),
            ca.jtimes(along, q, dq),
            ca.jtimes(ca.vertcat(points[0][1], points[1][1], above_b, above_f), q, dq),
        ],
        ["q", "dq", *(["design"] if extra else [])],
        ["x", "y", "along", "above", "slip", "gap_rate"],
    )
    return NodeFunctions(eom, geometry)


def node_accelerations(dq, dt, gravity: float, pop_node: int | None, dq_after=None, acc_pop=None):
    """Generalised acceleration of every node's smooth step [g], (NQ, N).

    Semi-implicit Euler's velocity step ``(dq[n+1] - dq[n]) / dt[n]``, except at
    the tail-pop node, whose step starts from the impact map's velocity
    ``dq_after`` (NQ, 1): there it is ``(dq[k+1] - dq_after) / dt[k]``, or
    ``acc_pop`` where the impact map makes it a variable (the paper's). The last
    node's is zero: the rider ends still, the contacts carrying the weight.
    ``dt`` is (1, N-1) [s]; numbers: :meth:`OllieProblem.with_derived`.
    """
    steps = (dq[:, 1:] - dq[:, :-1]) / (ca.repmat(dt, NQ, 1) * gravity)
    columns = [steps[:, n] for n in range(steps.shape[1])]
    if acc_pop is not None:
        columns[pop_node] = acc_pop
    elif pop_node is not None:
        columns[pop_node] = (dq[:, pop_node + 1] - dq_after) / (dt[0, pop_node] * gravity)
    return ca.horzcat(*columns, ca.DM.zeros(NQ, 1))


def _next(x):
    """Columns shifted by one node; the last node pairs with itself."""
    return ca.horzcat(x[:, 1:], x[:, -1])


def _slip_limits(s: ProblemSettings, n: int) -> float | np.ndarray:
    """Each node's limit [m/s] on a loaded foot's slip: ``loaded_slip_max``,
    tightened to ``landing_slip_max`` from ``peak_node`` on (a (2, n) array
    then; a number while the limit is the same at every node)."""
    loose = 2 * s.speed_max  # slip_pos + slip_neg never reaches it: no limit
    every = loose if s.loaded_slip_max is None else s.loaded_slip_max
    if s.landing_slip_max is None:
        return every
    limit = np.full((2, n), float(every))
    first = 0 if s.peak_node is None else s.peak_node
    limit[:, first:] = np.minimum(limit[:, first:], s.landing_slip_max)
    return limit


def transcribe(
    p: SkaterParams, s: ProblemSettings, schedule: ContactSchedule | None = None
) -> OllieProblem:
    """Build the NLP for parameters ``p`` and settings ``s``.

    With a ``schedule`` (see :mod:`trajopt.formulation.schedule`) the contacts follow it
    instead of complementarity: the relaxed problem of a cold start's first
    stage. A schedule changes bounds only: both variants share the variables,
    the constraint rows and the expressions, so one compiled NLP serves both
    and either warm-starts the other.
    """
    prob = OllieProblem(p, s)
    V, C = prob.variables, prob.constraints
    N = s.nodes
    keys = parse_design(s.design)
    if keys and p.compliant_wheels:
        raise ValueError("board design (--design) and compliant wheels cannot be combined yet")
    if keys:
        prob.design = BoardDesign(p, keys)
        design = prob.design
        d = V.add(
            "design",
            len(keys),
            1,
            design.lower()[:, None],
            design.upper()[:, None],
            design.nominal()[:, None],
        )
        prob.node_params, prob.model, prob.design_args = prob.design.sx, prob.design.mx(d), [d]
        mp = prob.model
        # the tail and the nose reach beyond their wheels
        C.at_least("design_overhang", mp.deck_length - mp.wheelbase, 2 * MIN_OVERHANG)
    fn = build_node_functions(prob.node_params)
    mapped = [ca.repmat(a, 1, N) for a in prob.design_args]
    fmax = s.contact_force_max_bw

    # ---------------- variables ----------------
    q_lo = np.array(
        [-2, -0.5, -np.pi / 2, -2, -0.5, -np.pi / 2, np.pi / 4, -np.pi / 2, 0, -np.pi / 2, 0]
    )
    q_hi = np.array(
        [
            6,
            3,
            np.pi / 2,
            6,
            4,
            np.pi / 2,
            3 * np.pi / 4,
            np.pi / 2,
            p.leg_extension_max,
            np.pi / 2,
            p.leg_extension_max,
        ]
    )
    v_hi = s.velocity_bounds()
    q = V.add("q", NQ, N, q_lo[:, None], q_hi[:, None])
    dq = V.add("dq", NQ, N, -v_hi[:, None], v_hi[:, None])
    k = s.pop_node
    h = V.add("h", 1, N - 1, s.step_factor_min, s.step_factor_max, 1.0)
    u_hi = np.array([p.leg_force_max_bw if f else p.torque_max_bwm for f in U_IS_FORCE])
    u = V.add("u", NU, N, -u_hi[:, None], u_hi[:, None])
    wheel = V.add("wheel", 2, N, 0, fmax)
    # compliant wheels: how far each wheel's contact point is below the ground [m]
    depth = V.add("wheel_depth", 2, N, 0, WHEEL_DEPTH_MAX) if p.compliant_wheels else None
    normal = V.add("foot_normal", 2, N, 0, fmax)
    fric_pos = V.add("friction_pos", 2, N, 0, fmax)
    fric_neg = V.add("friction_neg", 2, N, 0, fmax)
    slip_pos = V.add("slip_pos", 2, N, 0, s.speed_max)
    slip_neg = V.add("slip_neg", 2, N, 0, s.speed_max)
    stop_out = V.add("stop_out", 2, N, 0, fmax)
    stop_in = V.add("stop_in", 2, N, 0, fmax)
    start_speed = V.add("start_speed", 1, 1, 0, s.initial_speed_max)

    dt = s.master_step * h  # (1, N-1) [s]
    dt_node = ca.horzcat(dt, dt[:, -1])  # weight of each node's effort

    # ---------------- contact geometry ----------------
    geo = fn.geometry.map(N)
    gx, gy, along, above, slip, _ = geo(q, dq, *mapped)
    _, _, _, _, slip_after, gap_rate_after = geo(_next(q), _next(dq), *mapped)
    h_before, h_after = s.ground_levels()
    if s.has_step:
        ahead = V.add("step_ahead", 4, N, 0, 10)
        behind = V.add("step_behind", 4, N, 0, 10)
        lo, hi = sorted((h_before, h_after))
        ground = V.add("ground_height", 4, N, lo, hi)
        split, step_products = contacts.step_ground(
            gx, s.step_edge_x, h_before, h_after, ahead, behind, ground
        )
        C.equal("step_split", split)
        prob.products["step"] = ca.vertcat(*step_products)
        gap = gy - ground
        if s.step_corner_clearance is not None:
            add_step_corner_clearance(prob, gx, gy)
    else:
        gap = gy

    # ---------------- dynamics ----------------
    # the tail strike: impact first (at the strike instant, velocity dq[k]),
    # then node k's smooth step from the velocity after it
    start, acc_k = None, None
    dq_eom = dq
    if k is not None:
        start, acc_k = add_impact(
            prob,
            q[:, k],
            dq[:, k],
            dq[:, k + 1],
            gap[:3, k],
            above[:, k],
            dt[0, k],
            normal[:, k - 1],
        )
        dq_eom = ca.horzcat(dq[:, :k], start, dq[:, k + 1 :])
    eom = fn.eom.map(N)
    tangential = fric_pos - fric_neg
    acc = prob.derived["acc"] = node_accelerations(dq, dt, p.gravity, k, start, acc_k)
    q_eom, dq_state = eom_state(s.eom_point, q, dq_eom, dq)  # at each node, or mid-step
    stops = stop_out - stop_in
    C.equal("eom", eom(q_eom, dq_state, acc, u, wheel, tangential, normal, stops, *mapped))
    # the step starts from dq_eom (after the impact at the strike node)
    velocity = step_velocity(s.position_rule, dq_eom[:, :-1], dq[:, 1:])
    pos_res = q[:, 1:] - q[:, :-1] - ca.repmat(dt, NQ, 1) * velocity
    C.equal("integrate_q", pos_res)

    add_human_limits(prob, u, q, dq, gy[:2, :], dt)
    add_stop_path(prob, q, dq_eom, dt)

    # ---------------- contacts ----------------
    if depth is None:
        C.at_least("ground_gap", gap)  # wheels, tail and nose stay above the ground
    else:  # a compliant wheel may sink into the ground, by its depth
        C.at_least("ground_gap", gap + ca.vertcat(depth, ca.MX.zeros(2, N)))
    wheel_gap_next = _next(gap[:2, :])
    C.at_least("foot_gap", above)
    if prob.design is None:
        half = p.deck_length / 2 - s.foot_end_margin
        C.add("foot_on_deck", along, np.array([[-half], [0.0]]), np.array([[0.0], [half]]))
    else:  # the deck's ends move with its length
        half = ca.repmat(prob.model.deck_length / 2 - s.foot_end_margin, 1, N)
        C.add("foot_on_deck", along, np.array([[-np.inf], [0.0]]), np.array([[0.0], [np.inf]]))
        C.at_least("foot_within_deck", ca.vertcat(along[0, :] + half, half - along[1, :]))
    mu = p.foot_friction
    C.equal("slip_split", slip_after - (slip_pos - slip_neg))
    C.at_least("friction_cone", contacts.friction_cone(mu, normal, fric_pos, fric_neg))
    if s.loaded_slip_max is not None or s.landing_slip_max is not None:
        # a loaded foot drags over the grip tape, it does not skid across it:
        # N (|slip| - limit) <= 0, the slip being that of the force's step
        limit = _slip_limits(s, N)
        C.add("loaded_slip", normal * (slip_pos + slip_neg - limit), -np.inf, 0.0)
    above_after = _next(above)[:, :-1]  # each foot's gap at its load's step's end
    add_foot_approach(prob, gap_rate_after[2:, :-1], above_after)
    if s.foot_clearance is not None:  # no foot rests on the deck unloaded
        margin = contacts.touch_or_clear(
            above_after, normal[:, :-1], s.foot_clearance, s.foot_touch_load / prob.bw
        )
        C.at_least("foot_touch_or_clear", margin)
    # the smooth Coulomb law of the scheduled stages that smooth friction:
    # friction opposes slip, saturating at the cone; elsewhere a free row of
    # zeros (its weight is 0), so that it cannot disturb the linear algebra
    eps = prob.parameters["friction_smoothing"]
    smooth = tangential + mu * normal * ca.tanh((slip_pos - slip_neg) / eps)
    C.add("smooth_friction", prob.parameters["smooth_friction"] * smooth, -np.inf, np.inf)
    ext_next = _next(q[[8, 10], :])
    if depth is None:
        prob.products["wheel_ground"] = ca.vertcat(
            *contacts.unilateral_contact(wheel_gap_next, wheel)
        )
    else:
        prob.products["wheel_ground"] = _compliant_wheels(prob, wheel, depth, gap[:2, :], dt_node)
    prob.products["foot_contact"] = ca.vertcat(*contacts.unilateral_contact(_next(above), normal))
    prob.products["foot_friction"] = ca.vertcat(
        *contacts.coulomb_friction(mu, normal, fric_pos, fric_neg, slip_pos, slip_neg)
    )
    prob.products["hard_stop"] = ca.vertcat(
        *contacts.hard_stop(ext_next, 0.0, p.leg_extension_max, stop_out, stop_in)
    )
    if schedule is not None:
        _apply_schedule(prob, schedule, h_before, h_after)

    # ---------------- boundary conditions ----------------
    _boundary_conditions(prob, q, dq, gap, along, above, start_speed, h_before)

    # ---------------- objective ----------------
    gap_after = ca.vertcat(wheel_gap_next[:, :-1], above_after)
    rate_after = gap_rate_after[:, :-1]
    add_objective(prob, u, wheel, normal, gap_after, rate_after, dt, dt_node, depth is not None)
    return prob


def _compliant_wheels(prob: OllieProblem, wheel, depth, gap, dt_node) -> ca.MX:
    """The compliant wheels' law; returns the depth's complementarity products.

    The depth is the penetration where the wheel is below the ground and 0
    elsewhere: ``depth >= 0``, ``depth + gap >= 0`` (the ``ground_gap`` rows)
    and their product 0. The force of node n is the mean of the spring law
    (:func:`ollie_env.model.wheel_spring_force`) at the step's two ends, with
    the depth's rate over the step (the trapezoidal rule): the force the
    simulator's spring gives over the step when the depth changes steadily.
    The law at the step's end alone (implicit) would overstate a compressing
    spring's force by its change over the step, 30 % at a landing. Under
    ``wheel_step_law = "path"`` the force is the law's mean along the wheel's
    straight path over the step
    (:func:`ollie_env.model.path_mean_wheel_spring_force`): a wheel that
    touches inside a step pushes from the touch on, as the simulator's does.
    """
    p, C = prob.params, prob.constraints
    depth_next, dt = _next(depth), ca.repmat(dt_node, 2, 1)
    if prob.settings.wheel_step_law == "path":  # from the touch on (see the law)
        above = depth + gap  # the wheel's height over the ground, 0 where it is down
        mean = path_mean_wheel_spring_force(p, depth, depth_next, above, _next(above), dt)
        C.equal("wheel_law", wheel - mean / prob.bw)  # wheel >= 0: it never pulls
        return depth * above
    rate = (depth_next - depth) / dt
    mean = mean_wheel_spring_force(p, depth, depth_next, rate)
    C.equal("wheel_law", wheel - mean / prob.bw)
    # the law stays non-negative: a wheel leaving the ground is not pulled back
    C.at_least("wheel_law_factor", 1 + p.wheel_damping * rate)
    return depth * (depth + gap)


def _start_on_springs(prob: OllieProblem, q0, depth0) -> None:
    """The skater starts at rest on compliant wheels: their springs carry the
    whole weight, with no net moment about the centre of mass (the board may
    pitch a little for it). Without this the optimiser would start from
    pre-loaded springs, energy a standing skater does not have."""
    p = prob.params
    forces = wheel_spring_force(p, depth0, 0.0)  # (2, 1) [N], at rest
    points = kin.ground_points(q0, p)
    com_x = kin.centre_of_mass(q0, p, rider_only=False)[0]
    weight = p.total_mass * p.gravity
    prob.constraints.equal("start_weight_on_wheels", (forces[0] + forces[1]) / weight - 1.0)
    moment = forces[0] * (points[0][0] - com_x) + forces[1] * (points[1][0] - com_x)
    prob.constraints.equal("start_no_moment", moment / weight)


def _apply_schedule(prob: OllieProblem, schedule: ContactSchedule, h_before, h_after) -> None:
    """Impose a contact schedule through bounds alone.

    The expressions stay those of the full problem, so one NLP (one set of
    derivatives) serves every stage of a solve. Where the schedule says
    contact, the gap at the next node is closed (its ``>= 0`` row becomes an
    equality); elsewhere the force is fixed at zero. The last node is left to
    the end conditions, which already close its gaps (closing them twice would
    make the equality Jacobian rank-deficient). The hard stops carry no force;
    with smooth friction the tanh law's row becomes an equality.
    """
    V, C, N = prob.variables, prob.constraints, prob.settings.nodes
    # rows 0 and 1 of both gap groups are the back and front wheel / foot
    for force, gaps, active in (
        ("wheel", "ground_gap", schedule.wheels),
        ("foot_normal", "foot_gap", schedule.feet),
    ):
        for i in range(2):
            nodes = np.nonzero(active[i, : N - 1])[0]
            C.set_bounds(gaps, i, nodes + 1, upper=0.0)
            V.fix(force, i, ~active[i], 0.0)
            if force == "wheel" and prob.params.compliant_wheels:  # no force, no depth
                V.fix("wheel_depth", i, np.nonzero(~active[i, : N - 1])[0] + 1, 0.0)
    V.fix("stop_out", slice(None), slice(None), 0.0)
    V.fix("stop_in", slice(None), slice(None), 0.0)
    if not schedule.coulomb:
        C.set_bounds("smooth_friction", slice(None), slice(None), lower=0.0, upper=0.0)
    if prob.settings.has_step:
        _fix_step_sides(V, schedule, h_before, h_after)


def _fix_step_sides(V: DecisionVariables, schedule, h_before: float, h_after: float) -> None:
    """Keep each ground point on its scheduled side of the step edge.

    Where the schedule leaves the side open (airborne near a step-up edge),
    the point must clear the higher level instead.
    """
    ahead = schedule.ahead
    either = schedule.either_side if schedule.either_side is not None else np.zeros_like(ahead)
    b_ahead, b_behind = V.blocks["step_ahead"], V.blocks["step_behind"]
    b_ahead.upper[~ahead & ~either] = 0.0
    b_behind.upper[ahead & ~either] = 0.0
    level = np.where(ahead, h_after, h_before)
    level[either] = max(h_before, h_after)
    ground = V.blocks["ground_height"]
    ground.lower[...] = level
    ground.upper[...] = level
    ground.guess[...] = level


def _boundary_conditions(
    prob: OllieProblem, q, dq, gap, along, above, start_speed, start_ground: float
) -> None:
    p, s, C, V = prob.params, prob.settings, prob.constraints, prob.variables
    last = s.nodes - 1
    # start: board level on its wheels, feet on the deck where the skater puts them
    compliant = p.compliant_wheels
    if compliant:  # the wheels rest on their springs: the board's height is free
        C.add("start_wheels_loaded", gap[:2, 0], -WHEEL_DEPTH_MAX, 0.0)
        C.equal("start_wheel_depth", gap[:2, 0] + V["wheel_depth"][:, 0])
        _start_on_springs(prob, q[:, 0], V["wheel_depth"][:, 0])
    if prob.design is None:
        V.fix("q", 0, 0, s.start_back_wheel_x + p.wheelbase / 2)
        if not compliant:
            V.fix("q", 1, 0, start_ground + p.ground_clearance)
    else:  # the start pose depends on the board being designed
        mp = prob.model
        C.equal("start_board_x", q[0, 0] - (s.start_back_wheel_x + mp.wheelbase / 2))
        if not compliant:
            C.equal("start_board_y", q[1, 0] - (start_ground + mp.ground_clearance))
    if not compliant:
        V.fix("q", 2, 0, 0.0)
    C.equal("start_feet_along", along[:, 0], np.array([s.back_foot_start, s.front_foot_start]))
    C.equal("start_feet_on_deck", above[:, 0])
    moving = [0, 3]
    for i in range(NQ):
        if i not in moving:
            V.fix("dq", i, 0, 0.0)
    if s.rolling:
        C.equal("start_speed", dq[moving, 0] - ca.repmat(start_speed, 2, 1))
    else:
        V.fix("dq", moving, 0, 0.0)
        V.fix("start_speed", 0, 0, 0.0)
    # tail pop
    if s.pop_node is not None:
        C.equal("tail_strike", gap[2, s.pop_node])
    # ollie height
    if s.min_wheel_height is not None:
        C.at_least("wheel_height", gap[:2, s.peak_node], s.min_wheel_height)
    if s.objective == "height":
        # the lower wheel's height at the peak node, maximised by the objective
        floor = 0.0 if s.min_wheel_height is None else s.min_wheel_height
        peak = V.add("wheel_peak", 1, 1, floor, 3.0, max(floor, 0.3))
        C.at_least("wheel_peak_below", gap[:2, s.peak_node] - ca.repmat(peak, 2, 1))
        prob.objective_parts["J_H"] = peak
    else:
        prob.objective_parts["J_H"] = ca.MX(0)
    # end: both wheels down, feet over the trucks, rider upright and still
    if compliant:  # on the ground: on its spring (the depth's rows close it)
        C.add("end_wheels_down", gap[:2, last], -WHEEL_DEPTH_MAX, 0.0)
    else:
        C.equal("end_wheels_down", gap[:2, last])
    C.equal("end_feet_over_trucks", along[:, last], np.array([-s.feet_final, s.feet_final]))
    C.equal("end_feet_on_deck", above[:, last])
    for i in range(NQ):
        if i not in moving:
            V.fix("dq", i, last, 0.0)
    if s.rolling:
        C.equal("end_common_speed", dq[0, last] - dq[3, last])
    else:
        V.fix("dq", moving, last, 0.0)
    tol = np.deg2rad(s.final_upright_tolerance_deg)
    C.add("end_upright", q[5, last] + q[6, last] - np.pi / 2, -tol, tol)
    if s.final_back_wheel_x_min is not None:
        back_wheel_x = (
            q[0, last]
            - prob.model.wheelbase / 2 * ca.cos(q[2, last])
            + prob.model.ground_clearance * ca.sin(q[2, last])
        )
        C.at_least("end_distance", back_wheel_x, s.final_back_wheel_x_min)
