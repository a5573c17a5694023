"""Initial guesses from an earlier reference (any node count)."""

from __future__ import annotations

import numpy as np

from ollie_env import kinematics as kin
from ollie_env.model import SkaterParams
from ollie_env.reference import ReferenceMotion
from trajopt.formulation.impact_nlp import impact_guess
from trajopt.formulation.schedule import SOLUTION_LOADS
from trajopt.formulation.settings import ProblemSettings


def guess_from_reference(
    ref: ReferenceMotion, p: SkaterParams, s: ProblemSettings
) -> dict[str, np.ndarray]:
    """Resample a reference onto this problem's nodes as NLP variable blocks.

    The reference's phase nodes (tail pop, flight peak) land on this problem's:
    node ``n`` takes the reference's state at a time found by piecewise-linear
    interpolation of the node index between the phase nodes, so a 60-node
    solution seeds an 80-node problem whose pop is still scheduled where the
    reference pops. The step factors follow that time map within their bounds;
    where a bound clips them, the velocities are rescaled by the same factor
    (the motion runs faster or slower there, not out of step with its nodes).
    """
    bw = p.body_weight
    times, h = _phase_aligned_times(ref, s)
    rate = np.ones(s.nodes)  # reference seconds per problem second, per node
    rate[1:] = np.diff(times) / (h * s.master_step)
    q = ref.interpolate(times, "q")
    dq = ref.interpolate(times, "dq") * rate[:, None]
    u = ref.interpolate(times, "u") / bw
    force = ref.interpolate(times, "contact_force")
    feet = [ref.contact("back_foot"), ref.contact("front_foot")]
    f_t, f_n = (f / bw for f in kin.deck_components(q[:, 2], force[:, feet]))
    wheels = force[:, [ref.contact("back_wheel"), ref.contact("front_wheel")], 1] / bw
    slip = ref.interpolate(times, "contact_slip")[:, feet]
    guess = {
        "q": q.T,
        "dq": dq.T,
        "h": h[None, :],
        "u": u.T,
        "wheel": np.maximum(wheels, 0).T,
        "foot_normal": np.maximum(f_n, 0).T,
        "friction_pos": np.maximum(f_t, 0).T,
        "friction_neg": np.maximum(-f_t, 0).T,
        "slip_pos": np.maximum(slip, 0).T,
        "slip_neg": np.maximum(-slip, 0).T,
        "start_speed": np.array([[dq[0, 0]]]),
    }
    # the contacts' loads [N], to read the scheduled stages' contacts off
    guess[SOLUTION_LOADS] = np.vstack([guess["wheel"], guess["foot_normal"]]) * bw
    if s.pop_node is not None:
        k = s.pop_node
        guess.update(impact_guess(s, p, q[k], dq[k]))
        if s.impact == "paper":
            ddq = ref.interpolate(times[k : k + 1], "ddq") * rate[k] ** 2
            guess["acc_pop"] = ddq.T / p.gravity
    if "joint_stop_force" in ref.arrays:
        stops = ref.interpolate(times, "joint_stop_force") / bw
        guess["stop_out"] = np.maximum(stops, 0).T
        guess["stop_in"] = np.maximum(-stops, 0).T
    return guess


def _phase_aligned_times(ref: ReferenceMotion, s: ProblemSettings) -> tuple[np.ndarray, np.ndarray]:
    """Reference times [s] for this problem's nodes, and the step factors (N-1,).

    Knots: first node, pop node, peak node, last node (those both problems
    have, in order); between them the node index maps linearly.
    """
    t_ref = np.asarray(ref["t"], dtype=float)
    n_ref = t_ref.size
    theirs, ours = [0.0], [0.0]
    for key in ("pop_node", "peak_node"):
        k_ref, k_new = ref.meta.get("settings", {}).get(key), getattr(s, key)
        if (
            k_ref is not None
            and k_new is not None
            and theirs[-1] < k_ref < n_ref - 1
            and ours[-1] < k_new < s.nodes - 1
        ):
            theirs.append(float(k_ref))
            ours.append(float(k_new))
    theirs.append(n_ref - 1.0)
    ours.append(s.nodes - 1.0)
    index = np.interp(np.arange(s.nodes), ours, theirs)
    times = np.interp(index, np.arange(n_ref), t_ref)
    h = np.clip(np.diff(times) / s.master_step, s.step_factor_min, s.step_factor_max)
    return times, h
