"""Euler-Lagrange equations of motion of the board and rider, derived in CasADi.

The Lagrangian is assembled from :mod:`ollie_env.kinematics`; the mass matrix
is the Hessian of the kinetic energy in the velocities and the remaining terms
follow by automatic differentiation, so the eleven equations are one vector
expression, never written out per coordinate.

The residual is written in inverse-dynamics form,
``M(q) ddq + C(q, dq) + dV/dq - Q(q, u, contact forces) = 0``,
so the transcription never inverts ``M``.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from ollie_env import kinematics as kin
from ollie_env.model import NQ, NU, U_DOF, SkaterParams


def energies(q, dq, p: SkaterParams):
    """Kinetic and potential energy [J] of board and rider (symbolic)."""
    frames = kin.body_frames(q, p)
    kinetic, potential = 0, 0
    for pos, ang, m, inertia in zip(
        frames.positions, frames.angles, p.body_masses(), p.body_inertias()
    ):
        v = ca.jtimes(pos, q, dq)
        w = ca.jtimes(ang, q, dq)
        kinetic = kinetic + 0.5 * m * ca.dot(v, v) + 0.5 * inertia * w**2
        potential = potential + m * p.gravity * pos[1]
    return kinetic, potential


def board_generalised_force(q, point, force):
    """Generalised force on the board DOFs of a world force at a world point.

    The point is treated as fixed to the board at its current position, so a
    force pair applied at the same point on two bodies makes no spurious torque.
    """
    rel = point - ca.vertcat(q[0], q[1])
    torque = rel[0] * force[1] - rel[1] * force[0]
    return ca.vertcat(force[0], force[1], torque, ca.SX.zeros(NQ - 3))


def generalised_forces(q, u, wheel_forces, foot_forces, stop_forces, p: SkaterParams):
    """Generalised forces ``Q`` [N or N*m] of actuators and contacts (SI inputs).

    ``u``: efforts in ``U_NAMES`` order [N*m, N]. ``wheel_forces``: vertical
    ground force on the back and front wheel [N]. ``foot_forces``: (2, 2)
    columns (tangential, normal) deck-frame force ON each foot FROM the deck [N];
    the board receives the opposite force at the same point. ``stop_forces``:
    hard-stop force along each prismatic leg, positive extending [N].
    """
    gen = ca.SX.zeros(NQ)
    for k in range(NU):
        gen[U_DOF[k]] += u[k]
    gen[8] += stop_forces[0]
    gen[10] += stop_forces[1]
    for wheel, g in zip(kin.ground_points(q, p)[:2], (wheel_forces[0], wheel_forces[1])):
        gen += board_generalised_force(q, wheel, ca.vertcat(0, g))
    e_s, n_s = kin.deck_axes(q)
    for j, foot in enumerate(kin.feet(q, p)):
        f_world = foot_forces[0, j] * e_s + foot_forces[1, j] * n_s
        gen += ca.mtimes(ca.jacobian(foot, q).T, f_world)
        gen -= board_generalised_force(q, foot, f_world)
    return gen


@lru_cache(maxsize=16)
def eom_functions(p: SkaterParams) -> dict[str, ca.Function]:
    """Named CasADi functions of the dynamics for parameters ``p``.

    - ``mass_matrix(q) -> M`` (NQ, NQ)
    - ``bias(q, dq) -> C dq + dV/dq`` (NQ)
    - ``residual(q, dq, ddq, u, wheel, feet, stops) -> M ddq + bias - Q`` [SI]
    - ``energy(q, dq) -> (T, V)`` [J]
    """
    q, dq, ddq = ca.SX.sym("q", NQ), ca.SX.sym("dq", NQ), ca.SX.sym("ddq", NQ)
    u = ca.SX.sym("u", NU)
    wheel = ca.SX.sym("wheel", 2)
    feet = ca.SX.sym("feet", 2, 2)
    stops = ca.SX.sym("stops", 2)
    kinetic, potential = energies(q, dq, p)
    mass = ca.hessian(kinetic, dq)[0]
    mass = ca.simplify(mass)
    momentum = ca.mtimes(mass, dq)
    bias = ca.mtimes(ca.jacobian(momentum, q), dq) - ca.gradient(kinetic, q)
    bias += ca.gradient(potential, q)
    gen = generalised_forces(q, u, wheel, feet, stops, p)
    residual = ca.mtimes(mass, ddq) + bias - gen
    return {
        "mass_matrix": ca.Function("mass_matrix", [q], [mass], ["q"], ["M"]),
        "bias": ca.Function("bias", [q, dq], [bias], ["q", "dq"], ["bias"]),
        "residual": ca.Function(
            "eom_residual",
            [q, dq, ddq, u, wheel, feet, stops],
            [residual],
            ["q", "dq", "ddq", "u", "wheel", "feet", "stops"],
            ["residual"],
        ),
        "energy": ca.Function("energy", [q, dq], [kinetic, potential], ["q", "dq"], ["T", "V"]),
    }


def forward_dynamics(p: SkaterParams, q, dq, u=None, wheel=None, feet=None, stops=None):
    """Numeric accelerations ``ddq`` for a state and forces (SI), solving ``M ddq = Q - bias``."""
    import numpy as np

    f = eom_functions(p)
    zeros = np.zeros
    u = zeros(NU) if u is None else u
    wheel = zeros(2) if wheel is None else wheel
    feet = zeros((2, 2)) if feet is None else feet
    stops = zeros(2) if stops is None else stops
    mass = np.asarray(f["mass_matrix"](q))
    rhs = -np.asarray(f["residual"](q, dq, zeros(NQ), u, wheel, feet, stops)).ravel()
    return np.linalg.solve(mass, rhs)
