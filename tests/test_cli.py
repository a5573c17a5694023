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
