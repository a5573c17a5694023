"""The contact events a replay misses, with what the reference did around each.

``python -m trajopt check --events`` prints these after the check's rows: for
every reference contact event whose nearest replay event of the same kind is
more than the check's target away (or missing), the reference's gap [mm] and
contact-force magnitude [N] at the nodes around it, beside the replay's gap.
A miss then reads as what it is, for example a foot that touches the deck for
one node with the touch load, or hovers 5 mm over it where the replay's foot
stays down.

Gaps: contact point above its surface (the deck for the feet, the ground for
the wheels and the tail), m in the arrays, mm in the table. The force at node
n is the one that acts over the step to n+1 (it pairs with the gap at n+1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ollie_env.reference import ReferenceMotion
from ollie_env.replay import (
    Replay,
    contact_events,
    event_errors,
    reference_touching,
    replay_gaps,
    replay_touching,
)
from trajopt.outputs.check import EVENT_TARGET

#: nodes shown either side of a missed event
CONTEXT_NODES = 3


@dataclass(frozen=True)
class EventMiss:
    """One reference event the replay does not reproduce within ``target`` nodes."""

    contact: str  # e.g. "front_foot"
    node: int  # the reference's event node
    kind: str  # "touches" or "leaves"
    off: int | None  # nodes to the replay's nearest event of the same kind; None: none
    nodes: np.ndarray  # (W,) the nodes shown
    ref_gap: np.ndarray  # (W,) m
    ref_force: np.ndarray  # (W,) N, magnitude of the contact force over the step from the node
    replay_gap: np.ndarray  # (W,) m


def event_misses(ref: ReferenceMotion, run: Replay, target: int = EVENT_TARGET) -> list[EventMiss]:
    """The reference's contact events that ``run`` misses by more than ``target`` nodes."""
    ref_touch, sim_touch = reference_touching(ref), replay_touching(run)
    sim_gap = replay_gaps(run)
    misses = []
    for name, touching in ref_touch.items():
        c = ref.contact(name)
        errors = event_errors(touching, sim_touch[name])
        for (node, kind), off in zip(contact_events(touching), errors):
            if off is not None and off <= target:
                continue
            nodes = np.arange(max(0, node - CONTEXT_NODES), min(ref.nodes, node + CONTEXT_NODES))
            misses.append(
                EventMiss(
                    contact=name,
                    node=node,
                    kind=kind,
                    off=off,
                    nodes=nodes,
                    ref_gap=ref["contact_gap"][nodes, c],
                    ref_force=np.linalg.norm(ref["contact_force"][nodes, c], axis=1),
                    replay_gap=sim_gap[name][nodes],
                )
            )
    return misses


def format_event_misses(misses: list[EventMiss]) -> str:
    """A block per miss: the event, then node, reference gap and force, replay gap."""
    if not misses:
        return "  every contact event within the target"
    lines = []
    for m in misses:
        off = "no such event in the replay" if m.off is None else f"replay's nearest {m.off} off"
        lines.append(f"  {m.contact} {m.kind} at node {m.node}: {off}")
        lines.append("    node            " + "".join(f"{k:>8d}" for k in m.nodes))
        lines.append("    reference gap mm" + "".join(f"{g * 1e3:8.1f}" for g in m.ref_gap))
        lines.append("    reference |F| N " + "".join(f"{f:8.0f}" for f in m.ref_force))
        lines.append("    replay gap mm   " + "".join(f"{g * 1e3:8.1f}" for g in m.replay_gap))
    return "\n".join(lines)
