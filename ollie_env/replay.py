"""Replay a reference in the pymunk simulator: open loop or with PD tracking.

Open loop applies the optimiser's efforts alone. Tracking adds a PD law on the
rider's joint coordinates around the reference (torso, hips, leg extensions).
Both start from the reference's first node (or, to find where a replay loses
the reference, from any later node's state) and step node by node with the
reference's own step lengths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kinematics as kin
from .control import TrackingGains, pd_effort
from .model import BODY_NAMES, JOINT_DOFS, SkaterParams
from .reference import ReferenceMotion
from .sim import Ground, OllieSim, SimConfig

CONTACT_TOL = 2e-3  # m: a gap below this counts as touching in the replay


@dataclass
class Replay:
    """What the simulator did, node by node (same nodes as the reference)."""

    q: np.ndarray  # (N, 11)
    body_pos: np.ndarray  # (N, B, 2)
    body_angle: np.ndarray  # (N, B)
    wheel_gap: np.ndarray  # (N, 2)
    tail_gap: np.ndarray  # (N,)
    tail_struck: np.ndarray  # (N,) the tail hit the ground during the step ending at the node
    foot_gap: np.ndarray  # (N, 2) height of each foot above the deck
    u: np.ndarray  # (N, 5) applied efforts


def replay(
    ref: ReferenceMotion,
    gains: TrackingGains | None = None,
    config: SimConfig | None = None,
    start: int = 0,
) -> Replay:
    """Replay ``ref``; ``gains=None`` is open loop (see :class:`TrackingGains` for the rates).

    ``start``: the node whose reference state (every body's position and
    velocity) the simulator starts from. The replay's rows before it are the
    reference's own (``tail_struck`` there is false), so a replay from a later
    node tells what the motion from there on does in the simulator.
    """
    n = ref.nodes
    if not 0 <= start < n:
        raise ValueError(f"start must be a node of the reference (0 to {n - 1}), got {start}")
    p = SkaterParams.from_dict(ref.meta["params"])
    ground = Ground.from_settings(ref.meta.get("settings", {}))
    sim = OllieSim(p, ground, config or SimConfig())
    sim.set_state_from_reference(ref, start)
    order = [ref.body(name) for name in BODY_NAMES]
    q_all = np.array(ref["q"], dtype=float)
    pos = np.array(ref["body_pos"][:, order], dtype=float)
    angle = np.array(ref["body_angle"][:, order], dtype=float)
    struck = np.zeros(n, bool)
    applied = np.array(ref["u"], dtype=float)
    applied[start:] = 0.0  # filled step by step; the last node takes no step
    joints = list(JOINT_DOFS)
    kp, kd = gains.arrays() if gains is not None else (np.zeros(5), np.zeros(5))
    for k in range(start, n):
        q, dq = sim.coordinates()
        state = sim.body_state()
        q_all[k], pos[k], angle[k] = q, state["pos"], state["angle"]
        if k == n - 1:
            break
        duration = ref["t"][k + 1] - ref["t"][k]
        if gains is not None and gains.rate == "physics":
            targets = (
                ref["q"][k, joints],
                ref["q"][k + 1, joints],
                ref["dq"][k, joints],
                ref["dq"][k + 1, joints],
            )
            sim.step_tracking(ref["u"][k], targets, kp, kd, duration)
        else:
            u = pd_effort(
                ref["u"][k],
                ref["q"][k, joints],
                ref["dq"][k, joints],
                q[joints],
                dq[joints],
                kp,
                kd,
            )
            sim.step(u, duration)
        applied[k] = sim.effort
        struck[k + 1] = sim.deck_strikes["tail"]
    geo = kin.evaluate(p, q_all)
    ground_pts = geo["ground"]  # (N, 4, 2)
    gaps = ground_pts[:, :, 1] - ground.height_at(ground_pts[:, :, 0])
    return Replay(
        q_all, pos, angle, gaps[:, :2], gaps[:, 2], struck, geo["feet_deck"][:, :, 1], applied
    )


def contact_events(touching: np.ndarray) -> list[tuple[int, str]]:
    """(node, 'leaves'/'touches') for every change of a boolean contact series."""
    events = []
    for k in range(1, len(touching)):
        if touching[k] != touching[k - 1]:
            events.append((k, "touches" if touching[k] else "leaves"))
    return events


def event_errors(ref_touch: np.ndarray, sim_touch: np.ndarray) -> list[int | None]:
    """For each reference event, how many nodes the replay's matching event is off.

    None where the replay has no event of the same kind.
    """
    sim_events = contact_events(sim_touch)
    out: list[int | None] = []
    for node, kind in contact_events(ref_touch):
        same = [abs(node - k) for k, what in sim_events if what == kind]
        out.append(min(same) if same else None)
    return out


def reference_touching(ref: ReferenceMotion) -> dict[str, np.ndarray]:
    gap = ref["contact_gap"]
    return {
        name: gap[:, ref.contact(name)] < CONTACT_TOL
        for name in ("back_wheel", "front_wheel", "tail", "back_foot", "front_foot")
    }


def replay_gaps(run: Replay) -> dict[str, np.ndarray]:
    """Each contact's gap in the replay [m], (N,): the wheels and the tail over
    the ground, the feet over the deck."""
    return {
        "back_wheel": run.wheel_gap[:, 0],
        "front_wheel": run.wheel_gap[:, 1],
        # the tail's collision circle (sim_build) is centred DECK_RADIUS above
        # the tail point with radius DECK_RADIUS: it meets the ground at the
        # tail point, as the model's tail does
        "tail": run.tail_gap,
        "back_foot": run.foot_gap[:, 0],
        "front_foot": run.foot_gap[:, 1],
    }


def replay_touching(run: Replay) -> dict[str, np.ndarray]:
    touching = {name: gap < CONTACT_TOL for name, gap in replay_gaps(run).items()}
    touching["tail"] |= run.tail_struck  # sub-step strikes, caught by the callback
    return touching


def one_step_defects(ref: ReferenceMotion, config: SimConfig | None = None) -> np.ndarray:
    """Per-node disagreement of one simulator step with the reference [m/s], (N-1,).

    For each node ``k`` the simulator starts from the reference's body state at
    ``k``, applies the reference's efforts for the node's step and is compared
    with node ``k+1``: the largest error of any body's centre-of-mass velocity.
    A reference that the simulator reproduces step by step has small defects
    everywhere; large ones show where the two models' contact semantics differ
    (or where the motion is too violent for its step).

    At a tail strike the reference has two velocities, just before and just
    after the impact (``impact_body_vel``). The step that ends at the strike
    node is compared with the one before, unless the simulator's tail struck
    within that step (its tail met the ground a substep early): its step then
    ends after an impact, and it is compared with whichever of the two it
    ends nearer.
    """
    p = SkaterParams.from_dict(ref.meta["params"])
    ground = Ground.from_settings(ref.meta.get("settings", {}))
    sim = OllieSim(p, ground, config or SimConfig())
    order = [ref.body(name) for name in BODY_NAMES]
    vel = ref["body_vel"][:, order]
    after_impact = {}
    if "impact_body_vel" in ref.arrays:
        for i, node in enumerate(np.atleast_1d(ref["impact_nodes"]).astype(int)):
            after_impact[int(node)] = ref["impact_body_vel"][i, 1][order]
    defects = np.zeros(ref.nodes - 1)
    for k in range(ref.nodes - 1):
        sim.restart()
        sim.set_state_from_reference(ref, k)
        sim.step(ref["u"][k], float(ref["t"][k + 1] - ref["t"][k]))
        end = sim.body_state()["vel"]
        defects[k] = np.linalg.norm(end - vel[k + 1], axis=1).max()
        if k + 1 in after_impact and sim.deck_strikes["tail"]:
            after = np.linalg.norm(end - after_impact[k + 1], axis=1).max()
            defects[k] = min(defects[k], after)
    return defects
