"""Equations of motion of the board and rider from Lagrange's equations, in CasADi.

For rigid bodies with centre-of-mass positions ``p_b(q)`` and angles
``theta_b(q)``, the kinetic energy is
``T = sum_b 1/2 m_b |J_b dq|^2 + 1/2 I_b (Jtheta_b dq)^2`` with the Jacobians
``J_b = dp_b/dq`` and ``Jtheta_b = dtheta_b/dq``, and Lagrange's equations
``d/dt dT/ddq - dT/dq + dV/dq = Q`` become, body by body,

    sum_b J_b^T m_b (J_b ddq + dJ_b dq + g e_y) + Jtheta_b^T I_b (Jtheta_b ddq + dJtheta_b dq) = Q

(the projected Newton-Euler form). The transcription uses this form: it is the
same vector expression as ``M(q) ddq + C(q, dq) + dV/dq - Q`` (a test checks
it against :func:`euler_lagrange_residual`, which differentiates the
Lagrangian itself), but its derivatives are about three times cheaper to
evaluate (SO's per-node Hessian: 4.0k instead of 13.2k instructions), and
IPOPT evaluates the Hessian at every iteration. Both are assembled from
:mod:`ollie_env.kinematics`, so the eleven equations are never written out per
coordinate, and the residual is in inverse-dynamics form, so the transcription
never inverts ``M``.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from ollie_env import kinematics as kin
from ollie_env.model import NQ, NU, U_DOF, SkaterParams
from trajopt.formulation.design import design_inputs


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


def _symbols():
    return (
        ca.SX.sym("q", NQ),
        ca.SX.sym("dq", NQ),
        ca.SX.sym("ddq", NQ),
        ca.SX.sym("u", NU),
        ca.SX.sym("wheel", 2),
        ca.SX.sym("feet", 2, 2),
        ca.SX.sym("stops", 2),
    )


def _newton_euler_terms(q, dq, ddq, p: SkaterParams):
    """``(M ddq + C dq + dV/dq, M)``: Lagrange's equations summed body by body."""
    frames = kin.body_frames(q, p)
    inertial = ca.SX.zeros(NQ)
    mass = ca.SX.zeros(NQ, NQ)
    gravity = ca.vertcat(0, p.gravity)
    for pos, ang, m, inertia in zip(
        frames.positions, frames.angles, p.body_masses(), p.body_inertias()
    ):
        jac = ca.jacobian(pos, q)  # (2, NQ)
        jac_angle = ca.jacobian(ang, q)  # (1, NQ)
        # acceleration of the centre of mass and angular acceleration [m/s^2, rad/s^2]
        acc = ca.mtimes(jac, ddq) + ca.jtimes(ca.mtimes(jac, dq), q, dq)
        alpha = ca.mtimes(jac_angle, ddq) + ca.jtimes(ca.mtimes(jac_angle, dq), q, dq)
        inertial += ca.mtimes(jac.T, m * (acc + gravity)) + ca.mtimes(jac_angle.T, inertia * alpha)
        mass += m * ca.mtimes(jac.T, jac) + inertia * ca.mtimes(jac_angle.T, jac_angle)
    return inertial, mass


def euler_lagrange_residual(p: SkaterParams) -> ca.Function:
    """The residual derived by differentiating the Lagrangian ``T - V`` itself.

    ``M = d2T/ddq2``, ``C dq = d(M dq)/dq dq - dT/dq``; the reference that
    :func:`eom_functions`' body-by-body form is tested against (same inputs).
    """
    q, dq, ddq, u, wheel, feet, stops = _symbols()
    kinetic, potential = energies(q, dq, p)
    mass = ca.hessian(kinetic, dq)[0]
    momentum = ca.mtimes(mass, dq)
    bias = ca.mtimes(ca.jacobian(momentum, q), dq) - ca.gradient(kinetic, q)
    bias += ca.gradient(potential, q)
    residual = ca.mtimes(mass, ddq) + bias - generalised_forces(q, u, wheel, feet, stops, p)
    return ca.Function("euler_lagrange_residual", [q, dq, ddq, u, wheel, feet, stops], [residual])


@lru_cache(maxsize=16)
def eom_functions(p: SkaterParams) -> dict[str, ca.Function]:
    """Named CasADi functions of the dynamics for parameters ``p``.

    - ``mass_matrix(q) -> M`` (NQ, NQ)
    - ``bias(q, dq) -> C dq + dV/dq`` (NQ)
    - ``residual(q, dq, ddq, u, wheel, feet, stops) -> M ddq + bias - Q`` [SI]
    - ``energy(q, dq) -> (T, V)`` [J]
    """
    q, dq, ddq, u, wheel, feet, stops = _symbols()
    inertial, mass = _newton_euler_terms(q, dq, ddq, p)
    bias = ca.substitute(inertial, ddq, ca.SX.zeros(NQ))
    kinetic, potential = energies(q, dq, p)
    residual = inertial - generalised_forces(q, u, wheel, feet, stops, p)
    # a designed board's geometry is a last input of every function
    extra = design_inputs(p)
    names = ["design"] if extra else []
    return {
        "mass_matrix": ca.Function("mass_matrix", [q, *extra], [mass], ["q", *names], ["M"]),
        "bias": ca.Function("bias", [q, dq, *extra], [bias], ["q", "dq", *names], ["bias"]),
        "residual": ca.Function(
            "eom_residual",
            [q, dq, ddq, u, wheel, feet, stops, *extra],
            [residual],
            ["q", "dq", "ddq", "u", "wheel", "feet", "stops", *names],
            ["residual"],
        ),
        "energy": ca.Function(
            "energy", [q, dq, *extra], [kinetic, potential], ["q", "dq", *names], ["T", "V"]
        ),
    }


#: a standing pose, where the mass matrix's diagonal scales the NLP's rows
STANDING_Q = (0.225, 0.09, 0.0, 0.225, 0.84, 0.0, 1.5707963267948966, 0.0, 0.3, 0.0, 0.3)


def mass_scale(p: SkaterParams):
    """Diagonal of the mass matrix at :data:`STANDING_Q` [kg, kg m^2]: a row scale."""
    import numpy as np

    p = getattr(p, "base", p)  # a designed board: the base board's scale
    return np.diag(np.asarray(eom_functions(p)["mass_matrix"](STANDING_Q)))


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


def step_velocity(rule: str, start, end):
    """The velocity a step moves the positions with (``ProblemSettings.position_rule``):
    its end velocity ("euler", semi-implicit) or the mean of its start and end
    ("trapezoid", exact for the step's constant acceleration). Numbers or
    CasADi symbols, columns per step."""
    return (start + end) / 2 if rule == "trapezoid" else end


def eom_state(point: str, q, dq_start, dq):
    """Where each node's equations of motion are evaluated (``ProblemSettings.eom_point``).

    ``q`` and ``dq`` are (NQ, N) node columns, ``dq_start`` (NQ, N) the
    velocity each node's step starts from (``dq`` but after the impact at the
    strike node). "start": the node's own ``(q, dq_start)``. "midpoint": the
    means of each step's two ends, ``((q[n] + q[n+1]) / 2, (dq_start[n] +
    dq[n+1]) / 2)``; the last node, which has no step, keeps its own state.
    Numbers (NumPy, columns per node) or CasADi symbols.
    """
    if point != "midpoint":
        return q, dq_start
    numeric = isinstance(q, np.ndarray)
    cat = (lambda *parts: np.hstack(parts)) if numeric else ca.horzcat
    q_mid = cat((q[:, :-1] + q[:, 1:]) / 2, q[:, -1:] if numeric else q[:, -1])
    dq_mid = cat((dq_start[:, :-1] + dq[:, 1:]) / 2, dq[:, -1:] if numeric else dq[:, -1])
    return q_mid, dq_mid
