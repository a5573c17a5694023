"""The tail strike as one rigid-body impact of the whole skater and board.

At the strike instant (configuration ``q``, velocity ``dq-``) every contact
that is closed takes part in one impact:

    M(q) (dq+ - dq-) = sum_c J_c(q)^T L_c

with Newton restitution ``e`` at the striking tail (its normal velocity after
is ``-e`` times before), inelastic contacts (``e = 0``) everywhere else, each
normal impulse pushing only and complementary to its contact's post-impact
separation velocity, and the feet's friction impulses inside the Coulomb cone
and opposing the post-impact slip (the foot-deck law of the smooth steps,
applied to impulses). The wheels and the tail are frictionless, as in the
smooth steps.

The contacts' rows, in :data:`IMPACT_CONTACTS` order, are the normal
velocities of the back and front wheel and the tail (world ``y``, the ground
is level where they touch it) and of the back and front foot relative to the
deck (the rate of their height above the deck); the two tangential rows are
the feet's slip along the deck. Their transposes map impulses to generalised
impulses exactly as :func:`trajopt.formulation.dynamics.generalised_forces` maps forces:
a foot-deck impulse acts on the foot and, opposite, on the board at the
foot's own point.

This module holds the rows as a CasADi function (the optimiser's constraints,
the audit) and :func:`solve_impact`, an exact solver of the small LCP by
enumeration of its contact modes (tests, the audit's re-computation).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ollie_env import kinematics as kin
from ollie_env.model import NQ, SkaterParams
from trajopt.formulation.design import design_inputs

#: normal rows of the impact, in this order; the last two also have a slip row
IMPACT_CONTACTS = ("back_wheel", "front_wheel", "tail", "back_foot", "front_foot")
TAIL_ROW = 2
FOOT_ROWS = (3, 4)


@lru_cache(maxsize=16)
def contact_rows(p: SkaterParams) -> ca.Function:
    """``q -> (height (5,), J_n (5, NQ), J_t (2, NQ))`` of the impact's contacts.

    ``height``: world height of the wheels' and tail's contact points and the
    feet's height above the deck [m] (subtract the ground under a ground
    point to get its gap). ``J_n`` maps ``dq`` to the normal velocities,
    ``J_t`` to the feet's slip along the deck [m/s].
    """
    q = ca.SX.sym("q", NQ)
    points = kin.ground_points(q, p)
    deck = [kin.to_deck_frame(q, foot) for foot in kin.feet(q, p)]
    height = ca.vertcat(points[0][1], points[1][1], points[2][1], deck[0][1], deck[1][1])
    along = ca.vertcat(deck[0][0], deck[1][0])
    extra = design_inputs(p)  # a designed board's geometry, a last input
    return ca.Function(
        "impact_rows",
        [q, *extra],
        [height, ca.jacobian(height, q), ca.jacobian(along, q)],
        ["q", *(["design"] if extra else [])],
        ["height", "J_n", "J_t"],
    )


def restitutions(p: SkaterParams) -> np.ndarray:
    """Newton restitution of each of :data:`IMPACT_CONTACTS`: the tail's, zero elsewhere."""
    e = np.zeros(len(IMPACT_CONTACTS))
    e[TAIL_ROW] = p.tail_restitution
    return e


@dataclass(frozen=True)
class ImpactSolution:
    """An exact impact: post-impact velocity and the impulses that make it."""

    dq_after: np.ndarray  # (NQ,)
    normal: np.ndarray  # (5,) normal impulses [N s], IMPACT_CONTACTS order
    tangential: np.ndarray  # (2,) feet's friction impulses along the deck, on the foot [N s]
    modes: tuple[str, ...]  # per contact: "open", "separates", "active", "stick", "slide"


def solve_impact(
    mass: np.ndarray,
    jn: np.ndarray,
    jt: np.ndarray,
    dq_before: np.ndarray,
    closed: np.ndarray,
    restitution: np.ndarray,
    mu: float,
    tol: float = 1e-9,
) -> ImpactSolution:
    """Solve the impact LCP exactly by enumerating contact modes.

    ``mass`` (n, n), ``jn`` (c, n) normal rows, ``jt`` (f, n) tangential rows
    of the last ``f`` normal rows (the feet), ``closed`` (c,) which contacts
    take part, ``restitution`` (c,). A closed contact either separates (no
    impulse, normal velocity after at least ``-e`` times before) or is active
    (velocity after exactly ``-e`` times before, impulse >= 0); an active foot
    sticks (no slip after, friction inside the cone) or slides (friction on
    the cone, opposing the slip after). Among the consistent mode
    combinations the one with the least kinetic energy after is returned.
    """
    lcp = _ImpactLcp.of(mass, jn, jt, dq_before, closed, restitution, mu, tol)
    best: ImpactSolution | None = None
    best_energy = np.inf
    closed_idx = [i for i in range(lcp.jn.shape[0]) if closed[i]]
    for pattern in itertools.product((False, True), repeat=len(closed_idx)):
        active = [i for i, on in zip(closed_idx, pattern) if on]
        feet = [i for i in active if i >= lcp.first_foot]
        for friction in itertools.product(("stick", 1.0, -1.0), repeat=len(feet)):
            modes = _Modes(active, dict(zip(feet, friction)))
            sol = lcp.solve(modes)
            if sol is None or not lcp.consistent(sol, modes):
                continue
            energy = 0.5 * sol.dq_after @ lcp.mass @ sol.dq_after
            if energy < best_energy - tol:
                best, best_energy = sol, energy
    if best is None:
        raise ValueError("the impact has no consistent solution")
    return best


@dataclass(frozen=True)
class _Modes:
    """One guess of the contact modes: the active contacts, and each active foot's
    friction: "stick", or the sign of its slip after the impact (+1.0 or -1.0)."""

    active: list[int]
    friction: dict[int, str | float]

    def name(self, i: int, closed: bool) -> str:
        if not closed:
            return "open"
        if i not in self.active:
            return "separates"
        if i in self.friction:
            return "stick" if self.friction[i] == "stick" else "slide"
        return "active"


@dataclass(frozen=True)
class _ImpactLcp:
    """The impact's data: rows, velocity before, target normal velocities after."""

    mass: np.ndarray
    m_inv: np.ndarray
    jn: np.ndarray
    jt: np.ndarray
    v0: np.ndarray
    target: np.ndarray  # normal velocity after where active: -e times before
    closed: np.ndarray
    mu: float
    tol: float

    @classmethod
    def of(cls, mass, jn, jt, dq_before, closed, restitution, mu, tol) -> _ImpactLcp:
        mass, jn, jt = (np.atleast_2d(np.asarray(a, float)) for a in (mass, jn, jt))
        v0 = np.asarray(dq_before, float)
        target = -np.asarray(restitution, float) * (jn @ v0)
        return cls(mass, np.linalg.inv(mass), jn, jt, v0, target, np.asarray(closed), mu, tol)

    @property
    def first_foot(self) -> int:
        return self.jn.shape[0] - self.jt.shape[0]

    def solve(self, modes: _Modes) -> ImpactSolution | None:
        """The impulses of one mode combination from its equalities (None: singular)."""
        jn, jt, f0 = self.jn, self.jt, self.first_foot
        sticking = [i for i, fr in modes.friction.items() if fr == "stick"]
        rows, columns, rhs = [], [], []
        # unknown impulses: the active normals, then the sticking feet's friction
        for i in modes.active:
            direction = jn[i].copy()
            sign = modes.friction.get(i, "stick")
            if sign != "stick":  # friction -sign(slip) mu L_n rides on the normal impulse
                direction = direction - sign * self.mu * jt[i - f0]
            columns.append(direction)
            rows.append(jn[i])
            rhs.append(self.target[i] - jn[i] @ self.v0)
        for i in sticking:
            columns.append(jt[i - f0])
            rows.append(jt[i - f0])
            rhs.append(-jt[i - f0] @ self.v0)
        normal, tangential = np.zeros(jn.shape[0]), np.zeros(jt.shape[0])
        names = tuple(modes.name(i, bool(self.closed[i])) for i in range(jn.shape[0]))
        if not rows:
            return ImpactSolution(self.v0.copy(), normal, tangential, names)
        a, b = np.array(rows), np.array(columns)  # velocity rows, impulse directions
        try:
            impulses = np.linalg.solve(a @ self.m_inv @ b.T, np.array(rhs))
        except np.linalg.LinAlgError:
            return None
        for value, i in zip(impulses, modes.active):
            normal[i] = value
            sign = modes.friction.get(i, "stick")
            if sign != "stick":
                tangential[i - f0] = -sign * self.mu * value
        for value, i in zip(impulses[len(modes.active) :], sticking):
            tangential[i - f0] = value
        dq_after = self.v0 + self.m_inv @ b.T @ impulses
        return ImpactSolution(dq_after, normal, tangential, names)

    def consistent(self, sol: ImpactSolution, modes: _Modes) -> bool:
        """Does a mode combination's solution satisfy its inequalities?"""
        vn = self.jn @ sol.dq_after
        slack = self.tol * (1.0 + np.abs(self.target).max(initial=0.0))
        for i in range(self.jn.shape[0]):
            if not self.closed[i]:
                continue
            if i in modes.active:
                if sol.normal[i] < -slack:
                    return False
            elif vn[i] < self.target[i] - slack:
                return False
        for i, fr in modes.friction.items():
            j = i - self.first_foot
            if fr == "stick":
                if abs(sol.tangential[j]) > self.mu * sol.normal[i] + slack:
                    return False
            elif fr * (self.jt[j] @ sol.dq_after) < -slack:  # sliding the assumed way
                return False
        return True


def inelastic_rows(p: SkaterParams) -> list[int]:
    """The normal rows that may take an inelastic impulse at the strike: the
    feet, and the wheels unless they are compliant (a spring carries no
    impulse; it acts through its force over the step)."""
    first = 2 if p.compliant_wheels else 0
    return [i for i in range(first, len(IMPACT_CONTACTS)) if i != TAIL_ROW]


def model_impact(
    p: SkaterParams,
    q: np.ndarray,
    dq_before: np.ndarray,
    ground_height: np.ndarray | None = None,
    closed_tol: float = 1e-4,
) -> ImpactSolution:
    """The whole-system impact of the model at ``q`` with velocity ``dq_before``.

    Contacts whose gap is below ``closed_tol`` [m] take part; ``ground_height``
    (3,) is the ground under the wheels and the tail (default level ground at 0).
    """
    from trajopt.formulation.dynamics import eom_functions

    height, jn, jt = (np.asarray(v) for v in contact_rows(p)(q))
    gap = height.ravel().copy()
    gap[:3] -= np.zeros(3) if ground_height is None else np.asarray(ground_height)
    mass = np.asarray(eom_functions(p)["mass_matrix"](q))
    closed = gap < closed_tol
    if p.compliant_wheels:
        closed[:2] = False
    closed[TAIL_ROW] = True  # the striking contact
    return solve_impact(mass, jn, jt, dq_before, closed, restitutions(p), p.foot_friction)


def impact_errors(
    p: SkaterParams,
    q: np.ndarray,
    dq_before: np.ndarray,
    dq_after: np.ndarray,
    normal: np.ndarray,
    tangential: np.ndarray,
    gaps: np.ndarray,
    dt: float,
) -> dict[str, float]:
    """How far an impact is from the whole-system law (0 where it holds exactly).

    ``normal`` (5,) and ``tangential`` (2,) impulses [N s], ``gaps`` (5,) of
    the contacts at the strike [m], ``dt`` the impact node's step [s]. Returns
    the momentum balance's residual per coordinate [m/s or rad/s, scaled by the
    mass matrix's diagonal], the tail's restitution error [m/s], the kinetic
    energy gained [J] (0 when it is lost, as it must be), and the largest
    violation of the contact rules [N s, m/s or N s m/s].
    """
    from trajopt.formulation.dynamics import eom_functions, mass_scale

    _, jn, jt = (np.asarray(v) for v in contact_rows(p)(q))
    mass = np.asarray(eom_functions(p)["mass_matrix"](q))
    momentum = mass @ (dq_after - dq_before) - jn.T @ normal - jt.T @ tangential
    vn_before, vn_after = jn @ dq_before, jn @ dq_after
    e = restitutions(p)
    energy = 0.5 * dq_after @ mass @ dq_after - 0.5 * dq_before @ mass @ dq_before
    inelastic = inelastic_rows(p)
    separation = vn_after[inelastic] + gaps[inelastic] / dt
    feet = list(FOOT_ROWS)
    slip = jt @ dq_after
    rules = [
        max(0.0, -normal.min()),  # impulses push
        max(0.0, -separation.min()),  # no contact driven in
        float(np.abs(normal[inelastic] * gaps[inelastic]).max()),  # only closed contacts
        float(np.abs(normal[inelastic] * separation).max()),  # impulses leave contacts closed
        float(max(0.0, (np.abs(tangential) - p.foot_friction * normal[feet]).max())),  # cone
        float(max(0.0, (tangential * slip).max())),  # friction opposes the slip after
        float(np.abs((p.foot_friction * normal[feet] - np.abs(tangential)) * slip).max()),
    ]
    return {
        "impact": float(np.abs(momentum / mass_scale(p)).max()),
        "impact_restitution": float(abs(vn_after[TAIL_ROW] + e[TAIL_ROW] * vn_before[TAIL_ROW])),
        "impact_energy": float(max(0.0, energy)),
        "impact_rules": float(max(rules)),
    }
