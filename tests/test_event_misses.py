"""`trajopt check --events`: the contact events a replay misses, with their context."""

import numpy as np
import pytest

from ollie_env.reference import ReferenceMotion, shipped_reference_path
from ollie_env.replay import replay
from trajopt.outputs.check import PHYSICS_RATE_GAINS
from trajopt.outputs.event_misses import event_misses, format_event_misses


@pytest.fixture(scope="module")
def so_and_run():
    ref = ReferenceMotion.load(shipped_reference_path("SO"))
    return ref, replay(ref, PHYSICS_RATE_GAINS)


def with_front_foot_hover(ref: ReferenceMotion, node: int) -> ReferenceMotion:
    """``ref`` with its front foot 5 mm over the deck at ``node`` alone, unloaded."""
    arrays = {k: v.copy() for k, v in ref.arrays.items()}
    c = ref.contact("front_foot")
    arrays["contact_gap"][node, c] = 0.005
    arrays["contact_force"][node - 1, c] = 0.0
    return ReferenceMotion(arrays, ref.meta)


def test_a_reference_the_replay_follows_has_no_miss(so_and_run):
    ref, run = so_and_run
    assert event_misses(ref, run, target=2) == []
    assert "every contact event within the target" in format_event_misses([])


def test_a_one_node_hover_is_two_misses_with_its_gap_and_load(so_and_run):
    ref, run = so_and_run
    ref_gap = ref["contact_gap"][:, ref.contact("front_foot")]
    sim_gap = run.foot_gap[:, 1]
    # a node where the front foot rests on the deck, in the reference and the replay
    node = next(
        k
        for k in range(10, ref.nodes - 6)
        if max(ref_gap[k - 5 : k + 6].max(), sim_gap[k - 5 : k + 6].max()) < 1e-3
    )
    hover = with_front_foot_hover(ref, node)
    misses = event_misses(hover, run, target=2)
    assert [(m.contact, m.node, m.kind) for m in misses] == [
        ("front_foot", node, "leaves"),
        ("front_foot", node + 1, "touches"),
    ]
    assert all(m.off is None or m.off > 5 for m in misses)  # the replay's foot stayed down
    lift = misses[0]
    at = list(lift.nodes).index(node)
    assert lift.ref_gap[at] == pytest.approx(0.005) and lift.ref_gap[at - 1] < 1e-3
    assert lift.ref_force[at - 1] == 0.0 and lift.ref_force[at - 2] > 0.0
    assert np.all(lift.replay_gap < 1e-3)
    text = format_event_misses(misses)
    assert f"front_foot leaves at node {node}" in text and "5.0" in text
    # within a looser target the misses are still misses: the replay has no such event near
    assert len(event_misses(hover, run, target=5)) == 2


def test_check_events_prints_the_misses(capsys):
    from trajopt.cli import main

    main(["check", "--events", str(shipped_reference_path("SO"))])
    out = capsys.readouterr().out
    assert "events the tracking replay misses" in out
