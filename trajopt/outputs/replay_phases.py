"""Where a tracking replay loses its reference: replays started at each phase.

``python -m trajopt check --phases`` replays a reference with the check's
tracking gains from the reference's own state at the start of each phase of
the ollie, and measures each replay as the check does over the nodes from its
start on (:func:`trajopt.outputs.check.evaluate`). A replay from the start
that misses while the one from the node after the tail strike tracks says the
board was lost before or at the strike; one that misses from the peak on says
it is lost in the descent or the landing.

The phases are read off the reference's contacts (a gap under
:data:`ollie_env.replay.CONTACT_TOL` counts as touching):

- ``start``: node 0;
- ``wheel lifts``: the last node before the first wheel leaves the ground;
- ``before strike``: the node before the tail strike (``impact_nodes``);
- ``after strike``: the node after it;
- ``peak``: the node where the lower wheel is highest;
- ``before touchdown``: two nodes before the first wheel touches down after
  the peak.

A phase the reference does not have (no strike, no touchdown) is left out, and
so is one that starts at the same node as an earlier one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ollie_env import metrics
from ollie_env.control import PHYSICS_RATE_GAINS
from ollie_env.reference import ReferenceMotion
from ollie_env.replay import TrackingGains, contact_events, reference_touching, replay
from ollie_env.sim import SimConfig
from trajopt.outputs.check import CheckRow, evaluate, event_cell

#: nodes before the touchdown that the last phase starts
TOUCHDOWN_LEAD = 2


@dataclass(frozen=True)
class PhaseRow:
    """The tracking replay from one phase's first node, measured from there on."""

    phase: str
    node: int
    row: CheckRow


def phase_nodes(ref: ReferenceMotion) -> dict[str, int]:
    """The first node of each phase the reference has, in time order (see the module)."""
    touching = reference_touching(ref)
    wheels = ("back_wheel", "front_wheel")
    phases: dict[str, int] = {"start": 0}
    lifts = [node for w in wheels for node, kind in contact_events(touching[w]) if kind == "leaves"]
    if lifts:
        phases["wheel lifts"] = min(lifts) - 1
    strikes = np.atleast_1d(ref["impact_nodes"]).astype(int) if "impact_nodes" in ref.arrays else []
    if len(strikes):
        phases["before strike"] = int(strikes[0]) - 1
        if strikes[0] + 1 < ref.nodes:
            phases["after strike"] = int(strikes[0]) + 1
    peak = int(np.argmax(np.min(metrics.wheel_gaps(ref), axis=1)))
    phases["peak"] = peak
    downs = [
        node
        for w in wheels
        for node, kind in contact_events(touching[w])
        if kind == "touches" and node > peak
    ]
    if downs:
        phases["before touchdown"] = max(min(downs) - TOUCHDOWN_LEAD, peak)
    kept: dict[str, int] = {}
    for name, node in sorted(phases.items(), key=lambda item: item[1]):
        if 0 <= node < ref.nodes - 1 and node not in kept.values():
            kept[name] = node
    return kept


def phase_replays(
    ref: ReferenceMotion,
    gains: TrackingGains | None = None,
    config: SimConfig | None = None,
    nodes: dict[str, int] | None = None,
) -> list[PhaseRow]:
    """The tracking replay from each phase (``nodes``: name -> first node, by
    default :func:`phase_nodes`), each measured over its own nodes."""
    gains = gains or PHYSICS_RATE_GAINS
    rows = []
    for name, node in (nodes or phase_nodes(ref)).items():
        run = replay(ref, gains, config, start=node)
        rows.append(PhaseRow(name, node, evaluate(ref, run, "tracking", start=node)))
    return rows


def format_phase_rows(rows: list[PhaseRow]) -> str:
    """The table ``check --phases`` prints under a reference's rows."""
    lines = [
        "  tracking replay from each phase (measured from its node on):",
        f"  {'from':17s} {'node':>4s} {'board RMS':>10s} {'board max':>10s} "
        f"{'events':>7s}  ollie  targets  worst event",
    ]
    for r in rows:
        c = r.row
        events = event_cell(c.worst_event)
        lines.append(
            f"  {r.phase:17s} {r.node:4d} {c.board_rms:9.3f}m {c.board_max:9.3f}m "
            f"{events:>7s}  {'yes' if c.success else 'no ':5s}  "
            f"{'met' if c.meets_targets else 'missed':7s}  {c.worst_event_name}"
        )
    return "\n".join(lines)
