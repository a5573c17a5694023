"""Rows that bound how the rider moves: human limits (leg power, rate of
force development, touchdown speed, the rider's rise, the feet's approach to
the deck), the legs' hard stops along each step's path, and the board's way
past a step's corner.

Each function adds its constraint rows to an
:class:`~trajopt.formulation.ollie_problem.OllieProblem` being transcribed
(:func:`trajopt.formulation.problem.transcribe`). Efforts ``u`` are in BW and
BW m, velocities in m/s and rad/s, steps ``dt`` in s.
"""

from __future__ import annotations

import casadi as ca

from ollie_env import kinematics as kin
from ollie_env.model import LEG_EXTENSIONS, LEG_FORCES
from trajopt.formulation.ollie_problem import OllieProblem

LEGS, LEG_EFFORTS = list(LEG_EXTENSIONS), list(LEG_FORCES)  # CasADi indexes by lists


def add_human_limits(prob: OllieProblem, u, q, dq, wheel_heights, dt) -> None:
    """The optional human limits of ``prob.settings``: leg power, the legs'
    rate of force development, the wheels' fastest descent and the rider's
    least rise.

    ``wheel_heights`` (2, N) are the wheels' world heights [m]; ``dt`` (1, N-1).
    """
    s, C = prob.settings, prob.constraints
    if s.leg_power_max is not None:
        # a person's legs deliver limited power: |F_leg v_extension| <= P_max,
        # the force of node n over the step whose velocity is node n+1's
        nxt = ca.horzcat(dq[LEGS, 1:], dq[LEGS, -1])
        power = u[LEG_EFFORTS, :] * nxt * (prob.bw / s.leg_power_max)
        C.add("leg_power", power, -1.0, 1.0)
    if s.leg_force_rate_max is not None:
        # a person's leg builds up and lets go of its force at a limited rate
        change = (u[LEG_EFFORTS, 1:] - u[LEG_EFFORTS, :-1]) * prob.bw
        C.add("leg_force_rate", change / (ca.repmat(dt, 2, 1) * s.leg_force_rate_max), -1.0, 1.0)
    if s.wheel_descent_max is not None:
        # the legs may not drive the board into the ground faster than this
        descent = (
            wheel_heights[:, 1:] - wheel_heights[:, :-1] + ca.repmat(dt, 2, 1) * s.wheel_descent_max
        )
        C.at_least("wheel_descent", descent)
    if s.rider_rise_min is not None:
        # the rider jumps: the centre of mass, world frame, rises with the board
        rise = rider_height(q[:, s.peak_node], prob) - rider_height(q[:, 0], prob)
        C.at_least("rider_rise", rise - s.rider_rise_min)


def add_foot_approach(prob: OllieProblem, feet_gap_rate, feet_gap) -> None:
    """Bound how fast each foot comes down onto the deck (``foot_approach_max``).

    ``feet_gap_rate`` (2, N-1) is each foot's velocity along the deck's normal
    relative to the deck [m/s] at the end of each step (positive: leaving),
    ``feet_gap`` (2, N-1) its height above the deck there [m].
    A skater sets a foot down on the deck; one that stamps onto it from a
    few centimetres strikes the 2 kg board with its 7.3 kg lower leg, and a
    tracker a few millimetres off makes a different strike. With
    ``foot_approach_time`` = T the bound grows with the gap, ``-v <= v_max +
    gap / T``: a foot high above the deck may come down fast, and it slows
    as it nears the deck, to arrive at ``v_max`` at most.
    """
    s = prob.settings
    if s.foot_approach_max is None:
        return
    margin = feet_gap_rate + s.foot_approach_max
    if s.foot_approach_time is not None:
        margin = margin + feet_gap / s.foot_approach_time
    prob.constraints.at_least("foot_approach", margin)


def rider_height(q_node, prob: OllieProblem):
    """World height [m] of the rider's centre of mass (the board left out) at one node."""
    return kin.centre_of_mass(q_node, prob.params, rider_only=True)[1]


def stop_path_points(q, dq_start, dt):
    """(2, N-1) middle control point of each step's path of the legs' extensions [m].

    Over a step the node's forces are constant, so under the trapezoidal
    position rule each coordinate follows a parabola from ``q[n]`` with
    velocity ``dq_start[n]`` (after the impact at the strike node) to
    ``q[n+1]``. In Bernstein form its control points are ``q[n]``,
    ``q[n] + dt dq_start[n] / 2`` and ``q[n+1]``, and the parabola lies in
    their convex hull: with all three inside the hard stops, so is the whole
    step's path, not only its ends.
    """
    legs = q[LEGS, :-1]
    return legs + ca.repmat(dt, 2, 1) * dq_start[LEGS, :-1] / 2


def add_stop_path(prob: OllieProblem, q, dq_start, dt) -> None:
    """Keep every step's path of both legs inside their hard stops
    (``settings.stop_path``, trapezoidal rule only: under Euler the path is
    a straight line between nodes that already satisfy them).

    Without it the ends of a step may sit inside the stops while the leg
    passes one between them: the simulator's stop then catches a leg that the
    reference lets pass, and the two part (docs/physical_fidelity.md, "The
    legs' hard stops within a step").
    """
    if not prob.settings.stop_path or prob.settings.position_rule != "trapezoid":
        return
    points = stop_path_points(q, dq_start, dt)
    prob.constraints.add("stop_path", points, 0.0, prob.params.leg_extension_max)


def add_step_corner_clearance(prob: OllieProblem, gx, gy) -> None:
    """Keep the board's ground points ``step_corner_clearance`` from the step's corner.

    ``gx``, ``gy`` (4, N) are the world positions [m] of the wheels' lowest
    points and the deck's ends (:func:`ollie_env.kinematics.ground_points`).
    The transcription sees the ground under these points at the nodes only: a
    deck end that passes the edge between two nodes is over the top at one
    and over the ground below at the next, and may cross the corner by
    millimetres there, where a simulator's tail catches on it. Each point
    keeps the clearance from the corner (``step_edge_x``, the top's height) at
    every node and at the midpoint of each step's chord.
    """
    s, C = prob.settings, prob.constraints
    corner_x, corner_y = s.step_edge_x, max(s.ground_levels())
    r2 = s.step_corner_clearance**2
    mid_x, mid_y = (gx[:, :-1] + gx[:, 1:]) / 2, (gy[:, :-1] + gy[:, 1:]) / 2
    for name, x, y in (("step_corner", gx, gy), ("step_corner_midpoint", mid_x, mid_y)):
        C.at_least(name, ((x - corner_x) ** 2 + (y - corner_y) ** 2) / r2 - 1.0)
