import numpy as np
import pytest

from ollie_env.reference import ReferenceMotion, shipped_reference_path
from ollie_env.replay import contact_events, event_errors
from tests.helpers import RIGID_REFERENCES
from trajopt.outputs.check import check_reference


def test_contact_events_and_their_timing_errors():
    ref = np.array([1, 1, 0, 0, 0, 1, 1], bool)
    sim = np.array([1, 1, 1, 0, 0, 0, 0], bool)
    assert contact_events(ref) == [(2, "leaves"), (5, "touches")]
    assert event_errors(ref, sim) == [1, None]  # left one node late, never touched down


def test_tracking_follows_the_joints_better_than_open_loop():
    ref = ReferenceMotion.load(shipped_reference_path("SO"))
    open_loop, tracking = check_reference(ref)
    assert open_loop.mode == "open loop" and tracking.mode == "tracking"
    assert tracking.joint_rms < 0.6 * open_loop.joint_rms
    for row in (open_loop, tracking):
        assert np.isfinite(row.board_rms) and row.board_max >= row.board_rms > 0
        assert 0 < row.peak_height_ratio < 2


def test_check_exit_status_reflects_the_targets(capsys):
    from trajopt.cli import main

    code = main(["check", str(shipped_reference_path("SO"))])
    out = capsys.readouterr().out
    assert "tracking" in out and "board RMS" in out
    rows = check_reference(ReferenceMotion.load(shipped_reference_path("SO")))
    assert code == (0 if rows[-1].meets_targets else 1)


@pytest.mark.parametrize("bad", ["missing.npz"])
def test_check_missing_file(tmp_path, capsys, bad):
    from trajopt.cli import main

    assert main(["check", str(tmp_path / bad)]) == 2
    assert "not found" in capsys.readouterr().err


def test_check_video_writes_the_replay_beside_the_reference(tmp_path):
    import imageio.v3 as iio

    from ollie_env.reference import shipped_reference_path
    from trajopt.cli import main

    path = tmp_path / "so.gif"
    main(["check", str(shipped_reference_path("SO")), "--video", str(path)])
    frames = iio.imread(path)
    assert frames.shape[0] == 60  # one frame per node
    assert frames.shape[2] == 2 * frames.shape[1] * 4 // 3  # two 4:3 panels side by side
    assert (
        main(["check", str(shipped_reference_path("SO")), "--video", str(tmp_path / "a.mp4")]) == 2
    )
    assert not (tmp_path / "a.mp4").exists()


def test_one_step_defects_are_small_where_the_models_agree_and_flag_a_wrong_effort():
    """OD (no strike, a gentle motion) steps as the reference says; a wrong effort shows."""
    import dataclasses

    from ollie_env.replay import one_step_defects
    from trajopt.outputs.check import ONE_STEP_MAX, ONE_STEP_P90, one_step_summary

    ref = ReferenceMotion.load(shipped_reference_path("OD"))
    summary = one_step_summary(ref)
    assert summary.defects.shape == (ref.nodes - 1,)
    assert summary.p90 <= ONE_STEP_P90 and summary.away.max() <= ONE_STEP_MAX
    assert summary.meets_targets
    arrays = dict(ref.arrays)
    arrays["u"] = ref["u"].copy()
    arrays["u"][10, 2] += 1500.0  # the back leg's force, about 2 BW off at node 10
    wrong = dataclasses.replace(ref, arrays=arrays)
    defects = one_step_defects(wrong)
    assert defects[10] > summary.defects[10] + 0.5
    assert np.delete(defects, 10) == pytest.approx(np.delete(summary.defects, 10))


def test_a_step_that_ends_in_the_simulators_strike_is_compared_after_the_impact():
    """Where the simulator's tail meets the ground within the step into the
    strike node, its step ends after the impact: it is compared with the
    nearer of the reference's two velocities there, here the post-impact one."""
    import dataclasses

    from ollie_env.model import BODY_NAMES, SkaterParams
    from ollie_env.replay import one_step_defects
    from ollie_env.sim import Ground, OllieSim, SimConfig
    from trajopt.outputs.check import ONE_STEP_MAX

    # the rigid-wheeled SO shipped until 2026-12-24: its strike changes the
    # bodies' velocities by more than the one-step target
    ref = ReferenceMotion.load(RIGID_REFERENCES / "so.npz")
    k = int(ref["impact_nodes"][0])
    order = [ref.body(name) for name in BODY_NAMES]
    before, after = ref["impact_body_vel"][0, 0][order], ref["impact_body_vel"][0, 1][order]
    config = SimConfig()
    arrays = dict(ref.arrays)
    arrays["t"] = ref["t"].copy()
    arrays["t"][k:] += config.physics_dt  # one substep more: the tail strikes within it
    late = dataclasses.replace(ref, arrays=arrays)
    p = SkaterParams.from_dict(ref.meta["params"])
    sim = OllieSim(p, Ground.from_settings(ref.meta["settings"]), config)
    sim.set_state_from_reference(late, k - 1)
    sim.step(late["u"][k - 1], float(late["t"][k] - late["t"][k - 1]))
    assert sim.deck_strikes["tail"]
    vel = sim.body_state()["vel"]
    to_after = np.linalg.norm(vel - after, axis=1).max()
    to_before = np.linalg.norm(vel - before, axis=1).max()
    assert to_after < ONE_STEP_MAX < to_before
    assert one_step_defects(late)[k - 1] == pytest.approx(min(to_after, to_before))
    # on time, the simulator's tail has not struck yet: compared before the impact
    shipped = one_step_defects(ref)[k - 1]
    assert shipped < ONE_STEP_MAX


def test_check_one_step_prints_the_defects(capsys):
    from trajopt.cli import main

    main(["check", "--one-step", str(shipped_reference_path("OD"))])
    out = capsys.readouterr().out
    assert "one step: defect p90" in out and "targets (one step)" in out
    assert "resting contacts: normal speed p90" in out
    assert "the file's step alone" in out


def test_the_resting_contact_line_names_the_worst_contact():
    import dataclasses

    from trajopt.outputs.check import format_one_step, one_step_summary

    ref = ReferenceMotion.load(shipped_reference_path("OD"))
    arrays = dict(ref.arrays)
    arrays["dq"] = ref["dq"].copy()
    arrays["dq"][6, 10] += 0.9  # the front leg extends at node 6: its foot moves off the deck
    ringing = dataclasses.replace(ref, arrays=arrays)
    lines = format_one_step(one_step_summary(ringing)).splitlines()
    (line,) = [text for text in lines if text.startswith("  resting contacts")]
    assert "front foot, node 6" in line


def test_the_integrators_part_of_the_defect_flags_a_wrong_effort_at_its_node_only():
    """The file's own step against the continuous motion under the node's forces:
    small for OD's gentle motion; a wrong effort shows at its node alone."""
    import dataclasses

    from trajopt.outputs.step_error import integration_defects

    ref = ReferenceMotion.load(shipped_reference_path("OD"))
    defects = integration_defects(ref)
    assert defects.shape == (ref.nodes - 1,)
    assert np.percentile(defects, 90) < 0.2
    arrays = dict(ref.arrays)
    arrays["u"] = ref["u"].copy()
    arrays["u"][10, 2] += 1500.0  # the back leg's force, about 2 BW off at node 10
    wrong = integration_defects(dataclasses.replace(ref, arrays=arrays))
    assert wrong[10] > defects[10] + 0.5
    assert np.delete(wrong, 10) == pytest.approx(np.delete(defects, 10))


@pytest.mark.parametrize("manoeuvre", ["SO", "RO", "OD", "OU"])
def test_a_loaded_foot_never_slides_faster_than_the_limit(manoeuvre):
    ref = ReferenceMotion.load(shipped_reference_path(manoeuvre))
    limit = ref.meta["settings"]["loaded_slip_max"]
    feet = [ref.contact("back_foot"), ref.contact("front_foot")]
    normal = np.linalg.norm(ref["contact_force"][:, feet], axis=2)
    # a force at node n acts over the step whose slip node n+1 records
    slip = np.abs(np.vstack([ref["contact_slip"][1:, feet], ref["contact_slip"][-1:, feet]]))
    loaded = normal > 1.0  # N
    assert loaded.any()
    assert slip[loaded].max() <= limit + 1e-3


def test_the_replays_tail_gap_is_the_models_at_rest():
    """The tail's collision circle meets the ground at the tail point, so the
    replay's tail gap is the reference's where the two states agree (node 0)."""
    from ollie_env.model import SkaterParams
    from ollie_env.replay import replay, replay_gaps
    from ollie_env.sim import Ground, OllieSim

    sim = OllieSim(SkaterParams(), Ground())
    for end in sim.deck_ends:  # lowest point on the deck line, in the board's frame
        assert end.offset.y - end.radius == pytest.approx(-sim.config.contact_reach)
    ref = ReferenceMotion.load(shipped_reference_path("SO"))
    gaps = replay_gaps(replay(ref))
    for name in ("tail", "back_wheel", "back_foot"):
        assert gaps[name][0] == pytest.approx(ref["contact_gap"][0, ref.contact(name)], abs=1e-4)


def test_target_measures_judge_the_strike_by_its_own_defect():
    """A wrong effort in the tail-strike step shows in ``one_step_strike`` and
    fails ``one_step_meets``, while the defects away from the strike stay."""
    import dataclasses

    from trajopt.outputs.check import ONE_STEP_MAX, target_measures

    ref = ReferenceMotion.load(shipped_reference_path("SO"))
    good = target_measures(ref)
    assert good["one_step_meets"] and good["one_step_strike"] <= ONE_STEP_MAX
    strike = int(ref["impact_nodes"][0])
    arrays = dict(ref.arrays)
    arrays["u"] = ref["u"].copy()
    arrays["u"][strike, 2] += 1500.0  # the back leg's force, about 2 BW off in the strike step
    wrong = target_measures(dataclasses.replace(ref, arrays=arrays))
    assert wrong["one_step_strike"] > ONE_STEP_MAX
    assert not wrong["one_step_meets"]
    assert wrong["one_step_max"] == pytest.approx(good["one_step_max"])
    no_strike = ReferenceMotion.load(RIGID_REFERENCES / "od.npz")  # the roll-off OD
    assert target_measures(no_strike)["one_step_strike"] is None
