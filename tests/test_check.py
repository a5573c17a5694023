import numpy as np
import pytest

from ollie_env.reference import ReferenceMotion, shipped_reference_path
from ollie_env.replay import contact_events, event_errors
from trajopt.check import check_reference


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
