"""How much of a reference's one-step defect is its own integrator's.

The simulator's one-step defect (:func:`ollie_env.replay.one_step_defects`)
mixes two causes: contacts that the two models treat differently, and the
transcription's step itself, which approximates the continuous motion. This
module measures the second alone, from the file and the model's equations of
motion only: from each node's state (after the impact at the strike node) it
integrates the continuous motion over the node's step with the node's efforts
and contact forces held (RK4, fine substeps) and compares every body's
velocity with the file's next node. A reference whose defects are mostly this
part is limited by its time step and integration rule, not by its contacts.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from ollie_env import kinematics as kin
from ollie_env.model import NQ, NU, SkaterParams
from ollie_env.reference import ReferenceMotion
from trajopt.formulation.dynamics import eom_functions
from trajopt.outputs.audit import eom_inputs

SUBSTEPS = 20  # RK4 steps per node step: far finer than the error it measures


@lru_cache(maxsize=8)
def _held_step(p: SkaterParams) -> ca.Function:
    """``(q, dq, dt, u, wheel, feet, stops) -> (q_end, dq_end)``: the continuous
    motion over ``dt`` [s] with the efforts and contact forces held (SI)."""
    f = eom_functions(p)
    q, dq = ca.MX.sym("q", NQ), ca.MX.sym("dq", NQ)
    dt, u = ca.MX.sym("dt"), ca.MX.sym("u", NU)
    wheel, feet, stops = ca.MX.sym("wheel", 2), ca.MX.sym("feet", 2, 2), ca.MX.sym("stops", 2)

    def acc(x, v):
        rhs = -f["residual"](x, v, ca.MX.zeros(NQ), u, wheel, feet, stops)
        return ca.solve(f["mass_matrix"](x), rhs)

    h = dt / SUBSTEPS
    x, v = q, dq
    for _ in range(SUBSTEPS):
        k1x, k1v = v, acc(x, v)
        k2x, k2v = v + h / 2 * k1v, acc(x + h / 2 * k1x, v + h / 2 * k1v)
        k3x, k3v = v + h / 2 * k2v, acc(x + h / 2 * k2x, v + h / 2 * k2v)
        k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v)
        x = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return ca.Function("held_step", [q, dq, dt, u, wheel, feet, stops], [x, v])


def integration_defects(ref: ReferenceMotion) -> np.ndarray:
    """Per-node velocity error of the file's own step against the continuous
    motion under the same forces [m/s], (N-1,): the largest over the bodies.

    The foot forces are held in the deck's frame of the node where the file's
    equations hold (``eom_point``), the wheels' vertical; the smooth step of
    the strike node starts from the velocity after the impact.
    """
    p = SkaterParams.from_dict(ref.meta["params"])
    n = ref.nodes
    inputs = eom_inputs(ref)
    q_end, dq_end = _held_step(p).map(n - 1)(
        ref["q"][:-1].T,
        inputs.step_start[:-1].T,
        np.diff(ref["t"])[None, :],
        ref["u"][:-1].T,
        inputs.wheels[:-1].T,
        inputs.feet_blocks(n - 1),
        inputs.stops[:-1].T,
    )
    continuous = kin.evaluate(p, np.asarray(q_end).T, np.asarray(dq_end).T)["vel"]
    return np.linalg.norm(continuous - ref["body_vel"][1:], axis=2).max(axis=1)
