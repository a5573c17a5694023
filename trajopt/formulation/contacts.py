"""Complementarity building blocks for the ollie's contacts, each written once.

Every block returns the complementarity *products* (pairs of non-negative
factors whose product must vanish); the transcription adds them to the
objective as the penalty J_P, weighted by alpha, as in the paper. The
non-negativity of the factors is imposed by the caller through variable
bounds or ``>= 0`` constraints. All arguments may be (rows, nodes) matrices;
operations are element-wise.
"""

from __future__ import annotations

import casadi as ca


def unilateral_contact(gap_next, force):
    """Inelastic contact: the force at node n acts only if the gap closes at n+1.

    Paper eqs. 12-15: ``gap[n+1] * force[n] = 0``, both >= 0.
    """
    return [gap_next * force]


def coulomb_friction(mu, normal, friction_pos, friction_neg, slip_pos, slip_neg):
    """Coulomb friction with the force and slip split into non-negative parts.

    Paper eqs. 16-20. ``friction = friction_pos - friction_neg`` is the force
    ON the owner along the surface tangent; ``slip = slip_pos - slip_neg`` is the
    owner's velocity relative to the surface. While slipping the friction sits
    on the cone and opposes the slip (positive slip meets negative friction);
    while sticking it lies anywhere inside the cone. The caller imposes the
    cone ``mu * normal - friction_pos - friction_neg >= 0``.
    """
    cone = mu * normal - friction_pos - friction_neg
    return [
        cone * (slip_pos + slip_neg),
        slip_pos * friction_pos,
        slip_neg * friction_neg,
    ]


def friction_cone(mu, normal, friction_pos, friction_neg):
    """The cone margin ``mu N - |F_t|`` that must stay non-negative."""
    return mu * normal - friction_pos - friction_neg


def touch_or_clear(gap_next, normal, clearance, load):
    """A foot either presses or keeps clear: the margin that must stay >= 0.

    ``gap_next / clearance + normal / load - 1``: with the contact's own
    complementarity (``gap_next * normal = 0``) a foot at node n either
    carries at least ``load`` or is at least ``clearance`` off the deck at
    n+1, never resting on it with no load. ``gap_next`` and ``clearance`` in
    m, ``normal`` and ``load`` in one force unit (the NLP's BW).
    """
    return gap_next / clearance + normal / load - 1


def hard_stop(extension_next, lower, upper, push_out, push_in):
    """Prismatic hard stops (paper eqs. 21-22).

    ``push_out`` >= 0 extends the joint and acts only at the lower stop;
    ``push_in`` >= 0 retracts it and acts only at the upper stop.
    """
    return [push_out * (extension_next - lower), push_in * (upper - extension_next)]


def step_ground(x, edge_x, height_before, height_after, ahead, behind, ground):
    """Height of a step-shaped ground under a point, by complementarity (eqs. 8-11).

    ``x - edge_x = ahead - behind`` with ``ahead, behind >= 0``; ``ground`` is a
    variable bounded between the two heights. Before the edge (``behind > 0``)
    it must equal ``height_before``; past it (``ahead > 0``) ``height_after``.
    A third product ``(ground - low)(high - ground)`` makes the edge itself
    unambiguous: a point exactly above the edge sees one of the two levels,
    never a height in between. Returns (equality residual, products).
    """
    low, high = min(height_before, height_after), max(height_before, height_after)
    split = x - edge_x - ahead + behind

    def distance(level):
        return (ground - low) if level == low else (high - ground)

    products = [
        distance(height_before) * behind,
        distance(height_after) * ahead,
        (ground - low) * (high - ground),
    ]
    return split, products


def restitution_impulse(mass_matrix, normal_jacobian, velocity_before, restitution):
    """Velocity jump of a frictionless impact with Newton restitution.

    Solves ``M (v+ - v-) = J^T L``, ``J v+ = -e J v-`` for the impulse ``L``
    (``J`` is the contact's normal-velocity row). Returns ``(v+, L)``. ``L >= 0``
    exactly when the contact point approaches (``J v- <= 0``).
    """
    m_inv_jt = ca.solve(mass_matrix, normal_jacobian.T)
    approach = ca.mtimes(normal_jacobian, velocity_before)
    effective = ca.mtimes(normal_jacobian, m_inv_jt)
    impulse = -(1 + restitution) * approach / effective
    return velocity_before + m_inv_jt * impulse, impulse
