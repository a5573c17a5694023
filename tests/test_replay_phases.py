"""`trajopt check --phases`: replays started from a reference's later nodes."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ollie_env.reference import ReferenceMotion, shipped_reference_path
from ollie_env.replay import replay
from tests.helpers import RIGID_REFERENCES
from trajopt.cli import main
from trajopt.outputs.check import PHYSICS_RATE_GAINS, check_replays, evaluate
from trajopt.outputs.replay_phases import format_phase_rows, phase_nodes, phase_replays


@pytest.fixture(scope="module")
def so() -> ReferenceMotion:
    return ReferenceMotion.load(shipped_reference_path("SO"))


def test_a_replay_from_a_node_starts_at_the_reference_state_there(so):
    start = 30
    run = replay(so, PHYSICS_RATE_GAINS, start=start)
    np.testing.assert_array_equal(run.q[:start], so["q"][:start])
    np.testing.assert_allclose(run.q[start], so["q"][start], atol=1e-9)
    # the simulator moved on from there: the next nodes are its own
    assert not np.allclose(run.q[start + 1 :], so["q"][start + 1 :], atol=1e-9)
    assert not run.tail_struck[:start].any()


def test_a_replay_from_node_zero_is_the_checks_tracking_replay(so):
    rows, _ = check_replays(so)
    first = phase_replays(so, nodes={"start": 0})[0].row
    assert first.board_rms == pytest.approx(rows[-1].board_rms, rel=1e-12)
    assert first.worst_event == rows[-1].worst_event


def test_errors_before_the_start_do_not_count(so):
    start = 40
    run = replay(so, PHYSICS_RATE_GAINS, start=start)
    moved = dataclasses.replace(run, body_pos=run.body_pos.copy())
    moved.body_pos[:start] += 0.5  # half a metre off, before the replay's start
    assert evaluate(so, moved, "tracking", start=start).board_rms == pytest.approx(
        evaluate(so, run, "tracking", start=start).board_rms
    )
    assert evaluate(so, moved, "tracking").board_rms > 0.3


def test_the_phases_follow_the_reference_contacts(so):
    nodes = phase_nodes(so)
    strike = int(np.atleast_1d(so["impact_nodes"])[0])
    assert nodes["before strike"] == strike - 1 and nodes["after strike"] == strike + 1
    lower_wheel = np.min(
        so["contact_gap"][:, [so.contact("back_wheel"), so.contact("front_wheel")]], 1
    )
    assert nodes["peak"] == int(np.argmax(lower_wheel))
    assert list(nodes.values()) == sorted(nodes.values())
    assert nodes["start"] == 0 and nodes["wheel lifts"] < nodes["before strike"]
    assert nodes["peak"] < nodes["before touchdown"] < so.nodes - 1


def test_od_has_no_strike_phase_and_holds_from_every_phase():
    od = ReferenceMotion.load(RIGID_REFERENCES / "od.npz")  # the roll-off OD
    rows = phase_replays(od)
    assert "before strike" not in [r.phase for r in rows]
    assert all(r.row.meets_targets for r in rows), format_phase_rows(rows)


@pytest.mark.parametrize("manoeuvre", ["SO", "RO", "OD", "OU"])
def test_the_tail_strikes_once_from_every_node_around_the_strike(manoeuvre):
    """A replay started next to the strike strikes in one control step, as the model does.

    The shipped OD, replayed from the node before its strike, ended the strike
    within the collision slop and Chipmunk pushed the leaving tail again in
    the next step (a second strike), losing the board by 7 cm.
    """
    ref = ReferenceMotion.load(shipped_reference_path(manoeuvre))
    strike = int(np.atleast_1d(ref["impact_nodes"])[0])
    for start in range(strike - 3, strike + 1):
        run = replay(ref, PHYSICS_RATE_GAINS, start=start)
        struck = np.flatnonzero(run.tail_struck[: strike + 4])
        assert len(struck) == 1, (start, struck)
        if start == strike - 1:  # the check's "before strike" phase
            assert evaluate(ref, run, "tracking", start=start).meets_targets


def test_a_start_outside_the_reference_is_refused(so, capsys):
    with pytest.raises(ValueError, match="start must be a node"):
        replay(so, PHYSICS_RATE_GAINS, start=so.nodes)
    path = str(shipped_reference_path("SO"))
    assert main(["check", path, "--from-node", str(so.nodes - 1)]) == 2
    out = capsys.readouterr()
    assert "--from-node must be a node" in out.err
    assert "tracking" not in out.out  # refused before any replay


def test_the_cli_prints_one_row_per_phase_and_each_extra_node(so, capsys):
    path = str(shipped_reference_path("SO"))
    main(["check", path, "--phases", "--from-node", "7"])
    out = capsys.readouterr().out
    assert "tracking replay from each phase" in out
    for name in [*phase_nodes(so), "node 7"]:
        assert f"\n  {name:17s}" in out


def test_the_benchmark_table_groups_files_and_marks_met_phases(tmp_path):
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "replay_phases.py"
    spec = importlib.util.spec_from_file_location("replay_phases_bench", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    od = str(RIGID_REFERENCES / "od.npz")  # the roll-off OD: no strike
    groups = bench.parse_groups([od, "--group", "again", od])
    assert list(groups) == ["files", "again"] and len(groups["again"]) == 1
    out = tmp_path / "phases.md"
    assert bench.main([od, "--out", str(out)]) == 0
    text = out.read_text()
    # OD holds from every phase it has and has no strike
    assert "| files | 1 | 1/1 (" in text and "| - | - |" in text
    assert bench.main(["--group", "empty"]) == 2
    assert bench.main([str(tmp_path / "missing.npz"), "--out", str(tmp_path / "x.md")]) == 2
    assert not (tmp_path / "x.md").exists()
