import subprocess
import sys

import pytest

from trajopt.cli import main


def _run(*args):
    return subprocess.run(
        [sys.executable, "-m", "trajopt", *args], capture_output=True, text=True, timeout=120
    )


def test_unknown_manoeuvre_exits_nonzero():
    proc = _run("solve", "KICKFLIP", "--out", "x.npz")
    assert proc.returncode == 2 and "invalid choice" in proc.stderr


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--set", "colour=red"], "colour"),
        (["--set", "deck_mass=-1"], "deck_mass"),
        (["--set", "step_edge_x=9"], "step_edge_x"),
        (["--set", "nodes"], "key=value"),
    ],
)
def test_bad_settings_are_named(tmp_path, capsys, args, needle):
    manoeuvre = "OD" if "step_edge_x" in args[-1] else "SO"
    code = main(["solve", manoeuvre, "--out", str(tmp_path / "r.npz"), "--quiet", *args])
    assert code == 2
    assert needle in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_out_must_be_npz(tmp_path, capsys):
    assert main(["solve", "SO", "--out", str(tmp_path / "r.txt")]) == 2
    assert ".npz" in capsys.readouterr().err


def test_missing_reference_for_report(tmp_path, capsys):
    assert main(["report", str(tmp_path / "none.npz"), "--out", str(tmp_path)]) == 2
    assert "not found" in capsys.readouterr().err


def test_config_file(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[model]\ndeck_mass = -3.0\n")
    assert main(["solve", "SO", "--out", str(tmp_path / "r.npz"), "--config", str(cfg)]) == 2
    assert "deck_mass" in capsys.readouterr().err


def test_later_config_files_override_earlier_ones(tmp_path, monkeypatch):
    """``--config`` is repeatable: every file is read, and where two set the same
    key the later one wins (the earlier deck_mass alone would be an error)."""
    import trajopt.outputs.two_pass as two_pass

    seen = []

    def capture(params, settings, **_):
        seen.append((params, settings))
        raise KeyboardInterrupt  # stop before solving: the settings are what is tested

    monkeypatch.setattr(two_pass, "solve_cold_two_pass", capture)
    first, second = tmp_path / "a.toml", tmp_path / "b.yaml"
    first.write_text("[model]\ndeck_mass = -3.0\n[problem]\npop_node = 18\n")
    second.write_text("deck_mass: 2.5\npeak_node: 31\n")
    out = tmp_path / "r.npz"
    argv = ["solve", "OD", "--out", str(out), "--quiet", "--config", str(first)]
    assert main([*argv, "--config", str(second)]) == 130
    params, settings = seen[0]
    assert params.deck_mass == 2.5
    assert (settings.pop_node, settings.peak_node) == (18, 31)
    assert not out.exists()
    # the earlier file alone is refused for its deck mass
    assert main(argv) == 2 and len(seen) == 1
