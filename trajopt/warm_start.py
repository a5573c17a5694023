"""Initial guesses from an earlier reference (any node count)."""

from __future__ import annotations

import numpy as np

from ollie_env import kinematics as kin
from ollie_env.model import SkaterParams
from ollie_env.reference import ReferenceMotion

from .settings import ProblemSettings


def guess_from_reference(
    ref: ReferenceMotion, p: SkaterParams, s: ProblemSettings
) -> dict[str, np.ndarray]:
    """Resample a reference onto this problem's nodes as NLP variable blocks.

    Node times are spread evenly over the reference's duration, so a 60-node
    solution seeds an 80-node problem (step factors scale to match, within
    their bounds).
    """
    bw = p.body_weight
    duration = float(ref["t"][-1])
    h = duration / (s.nodes - 1) / s.master_step
    h = float(np.clip(h, s.step_factor_min, s.step_factor_max))
    times = np.linspace(0.0, min(duration, h * s.master_step * (s.nodes - 1)), s.nodes)
    q = ref.interpolate(times, "q")
    dq = ref.interpolate(times, "dq")
    ddq = ref.interpolate(times, "ddq")
    u = ref.interpolate(times, "u") / bw
    force = ref.interpolate(times, "contact_force")
    feet = [ref.contact("back_foot"), ref.contact("front_foot")]
    f_t, f_n = (f / bw for f in kin.deck_components(q[:, 2], force[:, feet]))
    wheels = force[:, [ref.contact("back_wheel"), ref.contact("front_wheel")], 1] / bw
    slip = ref.interpolate(times, "contact_slip")[:, feet]
    guess = {
        "q": q.T,
        "dq": dq.T,
        "acc": ddq.T / p.gravity,
        "h": np.full((1, s.nodes - 1), h),
        "u": u.T,
        "wheel": np.maximum(wheels, 0).T,
        "foot_normal": np.maximum(f_n, 0).T,
        "friction_pos": np.maximum(f_t, 0).T,
        "friction_neg": np.maximum(-f_t, 0).T,
        "slip_pos": np.maximum(slip, 0).T,
        "slip_neg": np.maximum(-slip, 0).T,
        "start_speed": np.array([[dq[0, 0]]]),
    }
    if s.pop_node is not None:
        guess["acc_pop"] = guess["acc"][:, [s.pop_node]]
    if "joint_stop_force" in ref.arrays:
        stops = ref.interpolate(times, "joint_stop_force") / bw
        guess["stop_out"] = np.maximum(stops, 0).T
        guess["stop_in"] = np.maximum(-stops, 0).T
    return guess
