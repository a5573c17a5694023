"""The ollie NLP's objective terms and its complementarity penalty.

Every term is an integral over the nodes' steps (the step lengths ``dt`` [s]),
with forces in body weights (BW) and velocities in m/s; each is stored in
``prob.objective_parts`` under its name, so a solve reports it:

- ``J_F``, ``J_tau``: the legs' forces and the joints' torques squared (the
  paper's effort);
- ``J_R``: the efforts' rates of change squared (``effort_rate_weight``);
- ``J_C``: contact forces squared (``contact_force_weight``,
  ``wheel_force_weight``): a slam concentrates them in one step;
- ``J_S``: resting contacts. A loaded wheel or foot that ends its step moving
  off or into its surface (``contact_rest_weight``), and a wheel or foot at a
  closed gap that ends its step moving into its surface, loaded or not
  (``graze_weight``, the gap closed within ``graze_reach``; the feet alone
  with compliant wheels). Under the
  trapezoid rule a closed contact can ring: its gap stays zero at every node
  while its normal velocity flips sign node to node, and an unloaded one does
  so where no load term sees it (docs/physical_fidelity.md, "The back wheel's
  graze");
- ``J_P``: the complementarity products, and ``penalty``, their weighted sum.
"""

from __future__ import annotations

import casadi as ca

from ollie_env.model import NU
from trajopt.formulation.ollie_problem import OllieProblem

#: smoothing of min(rate, 0) in the graze term [m/s]: below it an approach costs as a square
APPROACH_SMOOTHING = 0.01


def approach_speed(rate):
    """``min(rate, 0)`` smoothed over :data:`APPROACH_SMOOTHING`: a contact's
    speed into its surface (negative), about zero for one that rests or leaves."""
    return 0.5 * (rate - ca.sqrt(rate**2 + APPROACH_SMOOTHING**2))


def graze_term(gap_after, rate_after, reach: float):
    """Per contact and step, a closed contact's approach speed squared [(m/s)^2].

    ``gap_after`` and ``rate_after`` are each contact's gap [m] and normal
    velocity [m/s] at its step's end; the weight ``exp(-gap / reach)`` is 1 at
    a closed gap and negligible a few ``reach`` off it. Below a zero gap (an
    iterate's penetration, a compliant wheel's sinking) it continues as the
    exponential's second-order Taylor polynomial, smooth (C2) through zero and
    without the exponential's overflow.
    """
    g = gap_after / reach
    closeness = ca.if_else(g >= 0, ca.exp(-ca.fmax(g, 0)), 1 - g + g**2 / 2)
    return closeness * approach_speed(rate_after) ** 2


def add_objective(
    prob: OllieProblem,
    u,
    wheel,
    normal,
    gap_after,
    rate_after,
    dt,
    dt_node,
    compliant_wheels: bool = False,
) -> None:
    """Set every term of ``prob.objective_parts`` (module docstring).

    ``wheel`` and ``normal`` are the wheels' and feet's loads [BW] (2, N);
    ``gap_after`` and ``rate_after`` (4, N-1) each wheel's and foot's gap [m]
    and normal velocity [m/s] at the end of the step its load acts over; ``dt``
    (1, N-1) the steps [s] and ``dt_node`` (1, N) each node's effort weight;
    ``compliant_wheels``: the wheels sink into the ground on springs.
    """
    s = prob.settings
    parts = prob.objective_parts
    forces = u[[2, 4], :]
    torques = u[[0, 1, 3], :]
    parts["J_F"] = ca.sum2(ca.sum1(forces**2) * dt_node)
    parts["J_tau"] = ca.sum2(ca.sum1(torques**2) * dt_node)
    rates = (u[:, 1:] - u[:, :-1]) / ca.repmat(dt, NU, 1)  # [BW/s, BW m/s]
    parts["J_R"] = s.effort_rate_weight * ca.sum2(ca.sum1(rates**2) * dt)
    contact = (s.contact_force_weight + s.wheel_force_weight) * ca.sum1(wheel**2)
    contact += s.contact_force_weight * ca.sum1(normal**2)
    parts["J_C"] = ca.sum2(contact * dt_node)
    ringing = ca.vertcat(wheel, normal)[:, :-1] * rate_after**2
    parts["J_S"] = s.contact_rest_weight * ca.sum2(ca.sum1(ringing) * dt)
    if s.graze_weight > 0:
        # a compliant wheel sinks into the ground as it loads: its approach is
        # the spring's travel, not a graze, so only the feet are charged then
        rows = slice(2, 4) if compliant_wheels else slice(0, 4)
        grazing = graze_term(gap_after[rows, :], rate_after[rows, :], s.graze_reach)
        parts["J_S"] += s.graze_weight * ca.sum2(ca.sum1(grazing) * dt)
    total_products = 0
    weighted = 0
    for name, expr in prob.products.items():
        part = ca.sum1(ca.sum2(expr))
        total_products += part
        gain = s.ground_penalty_gain if name in ("wheel_ground", "step") else 1.0
        # friction and the impact's modes are complementarity in every
        # stage that penalises (a smooth stage penalises nothing, or under
        # smooth_impact_modes the impact's alone); a schedule fixes the rest
        if name not in ("foot_friction", "impact"):
            gain = gain * prob.parameters["unscheduled_contacts"]
        if name == "foot_friction":  # the smooth law replaces its products
            gain = gain * (1 - prob.parameters["smooth_friction"])
        weighted += gain * part
    parts["J_P"] = total_products
    parts["penalty"] = prob.parameters["penalty_scale"] * s.alpha * weighted
