"""Fault injection: interrupts, damaged files, absurd settings, unwritable outputs.

The command line is the subject, so most tests run it as a user would, in a
subprocess, and assert the exit status, the time it took, what it printed and
what it left on disk.
"""

from __future__ import annotations

import io
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ollie_env  # noqa: F401
from ollie_env.reference import ReferenceError, ReferenceMotion, shipped_reference_path

ROOT = Path(__file__).resolve().parents[1]
OLD_OUTPUT = b"an earlier reference, which an interrupted solve must leave alone"


def run_cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "trajopt", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _default_sigint() -> None:
    """In a child before exec: SIGINT back to its default disposition."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def interrupt_solve(tmp_path: Path, wait_for: str | None, signum: int = signal.SIGINT):
    """Start a solve over an existing --out, signal it once ``wait_for`` is printed
    (None: right away, during setup); return (exit code, seconds to exit, output)."""
    out = tmp_path / "so.npz"
    out.write_bytes(OLD_OUTPUT)
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "trajopt", "solve", "SO", "--out", str(out)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    seen = []
    if wait_for is None:
        time.sleep(0.5)
    else:
        deadline = time.monotonic() + 240
        for line in proc.stdout:
            seen.append(line)
            if wait_for in line or time.monotonic() > deadline:
                break
    sent = time.monotonic()
    proc.send_signal(signum)
    rest, _ = proc.communicate(timeout=60)
    elapsed = time.monotonic() - sent
    return proc.returncode, elapsed, "".join(seen) + rest, out


@pytest.mark.parametrize(
    "wait_for",
    [None, "stage 2 (scheduled", "stage 7 (unscheduled) iter"],
    ids=["setup", "scheduled stage", "unscheduled stage"],
)
def test_sigint_stops_a_solve_soon_and_leaves_the_old_output(tmp_path, wait_for):
    code, elapsed, output, out = interrupt_solve(tmp_path, wait_for)
    assert code == 130, output
    assert elapsed < 3.0
    assert "interrupted by SIGINT" in output or "interrupted" in output
    assert "SOLVED" not in output and "Traceback" not in output
    assert out.read_bytes() == OLD_OUTPUT
    assert sorted(p.name for p in tmp_path.iterdir()) == ["so.npz"]  # no temporary file


#: run ``python -m trajopt solve SO`` with a SIGINT sent from inside numpy's import of
#: its C extension (where it asks for ``datetime``), the moment a Ctrl-C right after
#: the command starts can land
_SIGINT_IN_NUMPY_IMPORT = """
import builtins, os, runpy, signal, sys
real = builtins.__import__
def hook(name, *args, **kwargs):
    if name == "datetime" and "numpy" in sys.modules and "datetime" not in sys.modules:
        builtins.__import__ = real
        print("SIGINT sent", file=sys.stderr, flush=True)
        os.kill(os.getpid(), signal.SIGINT)
    return real(name, *args, **kwargs)
builtins.__import__ = hook
sys.argv = ["trajopt", "solve", "SO", "--out", sys.argv[1]]
runpy.run_module("trajopt", run_name="__main__", alter_sys=True)
"""


def test_sigint_while_numpy_imports_exits_130_not_with_an_import_error(tmp_path):
    out = tmp_path / "so.npz"
    out.write_bytes(OLD_OUTPUT)
    proc = subprocess.run(
        [sys.executable, "-c", _SIGINT_IN_NUMPY_IMPORT, str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        preexec_fn=_default_sigint,
    )
    assert "SIGINT sent" in proc.stderr  # the signal did arrive during numpy's import
    assert proc.returncode == 130, proc.stderr
    assert "ImportError" not in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stderr.strip().endswith("interrupted")
    assert out.read_bytes() == OLD_OUTPUT


def test_sigterm_stops_a_solve_with_143(tmp_path):
    code, elapsed, output, out = interrupt_solve(tmp_path, "stage 1 (scheduled", signal.SIGTERM)
    assert code == 143, output
    assert elapsed < 3.0 and "interrupted by SIGTERM" in output
    assert out.read_bytes() == OLD_OUTPUT


# ---------------------------------------------------------------- damaged files
def _npz_bytes(**arrays) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def damaged_files(folder: Path) -> dict[str, Path]:
    good = shipped_reference_path("SO").read_bytes()
    ref = ReferenceMotion.load(shipped_reference_path("SO"))
    files = {
        "empty": b"",
        "truncated": good[: len(good) // 2],
        "text": b"this is not a reference\n",
        "pickled": _npz_bytes(meta=np.array([{"a": 1}], dtype=object)),
        "no meta": _npz_bytes(q=np.zeros((3, 11))),
    }
    nan = dict(ref.arrays)
    nan["impact_dq"] = np.full_like(ref["impact_dq"], np.nan)
    shape = dict(ref.arrays)
    shape["impact_impulse"] = np.zeros((1, 3, 2))
    for name, arrays in (("nan optional", nan), ("optional shape", shape)):
        path = folder / f"{name}.npz"
        with zipfile.ZipFile(path, "w") as archive:  # written as a foreign tool would
            for key, value in arrays.items():
                buffer = io.BytesIO()
                np.save(buffer, value)
                archive.writestr(f"{key}.npy", buffer.getvalue())
            meta = io.BytesIO()
            np.save(meta, np.array(__import__("json").dumps(ref.meta)))
            archive.writestr("meta.npy", meta.getvalue())
        files[name] = path.read_bytes()
    paths = {}
    for name, content in files.items():
        path = folder / f"{name.replace(' ', '_')}.npz"
        path.write_bytes(content)
        paths[name] = path
    return paths


@pytest.fixture(scope="module")
def damaged(tmp_path_factory):
    return damaged_files(tmp_path_factory.mktemp("damaged"))


@pytest.mark.parametrize(
    "kind", ["empty", "truncated", "text", "pickled", "no meta", "nan optional", "optional shape"]
)
def test_every_reader_turns_a_damaged_file_into_a_reference_error(damaged, kind, tmp_path):
    path = damaged[kind]
    with pytest.raises(ReferenceError, match=str(path.name).replace(".", r"\.")) as info:
        ReferenceMotion.load(path)
    assert "allow_pickle" not in str(info.value)
    with pytest.raises(ReferenceError):
        gym.make("Ollie-v0", reference=path)
    commands = [
        ["audit", str(path)],
        ["check", str(path)],
        ["report", str(path), "--out", str(tmp_path / "report")],
        ["solve", "SO", "--warm-start", str(path), "--out", str(tmp_path / "x.npz")],
    ]
    for command in commands:
        result = run_cli(*command)
        assert result.returncode == 2, (command, result.stderr)
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
        assert path.name in lines[0]
        assert "Traceback" not in result.stderr and "pickle=" not in result.stderr
    assert not (tmp_path / "x.npz").exists() and not (tmp_path / "report").exists()


# ------------------------------------------------------------ absurd settings
@pytest.mark.parametrize(
    "args,says",
    [
        (["--nodes", "100000"], "nodes must lie in"),
        (["--set", "master_step=1"], "master_step"),
        (["--set", "rider_mass=-5"], "rider_mass"),
        (["--set", "foot_friction=nan"], "foot_friction"),
        (["--set", "tail_restitution=1.5"], "tail_restitution"),
        (["--set", "step_factor_max=50"], "step_factor_max"),
        (["--set", "loaded_slip_max=0"], "loaded_slip_max"),
        (["--set", "wheel_descent_max=-3"], "wheel_descent_max"),
        (["--set", "leg_force_rate_max=0"], "leg_force_rate_max"),
        (["--set", "wheel_force_weight=-1"], "wheel_force_weight"),
        (["--set", "final_upright_tolerance_deg=0"], "final_upright_tolerance_deg"),
        (["--set", "min_wheel_height=-1"], "min_wheel_height"),
        (["--set", "pop_node=70"], "pop_node"),
        (["--set", "foot_clearance=0"], "foot_clearance"),
        (["--set", "polish_foot_clearance=-0.01"], "polish_foot_clearance"),
        (["--set", "contact_rest_weight=-1"], "contact_rest_weight"),
    ],
)
def test_absurd_settings_are_refused_at_once(tmp_path, args, says):
    start = time.monotonic()
    result = run_cli("solve", "SO", *args, "--out", str(tmp_path / "x.npz"))
    assert time.monotonic() - start < 5.0
    assert result.returncode == 2 and says in result.stderr
    assert "Traceback" not in result.stderr and not list(tmp_path.iterdir())


def test_an_output_under_a_file_is_refused_before_the_solve(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    for args in (
        ["--out", str(blocker / "so.npz")],
        ["--out", str(tmp_path / "so.npz"), "--figures", str(blocker / "figs")],
    ):
        start = time.monotonic()
        result = run_cli("solve", "SO", *args)
        assert time.monotonic() - start < 5.0
        assert result.returncode == 2 and "is a file" in result.stderr, result.stderr
    result = run_cli("report", str(shipped_reference_path("OD")), "--out", str(blocker / "r"))
    assert result.returncode == 2 and "is a file" in result.stderr


@pytest.mark.parametrize(
    "name,text,says",
    [
        ("bad.toml", "nodes = 60\n[problem]\nalpah = 3\n", "line 3: unknown key 'alpah'"),
        ("table.toml", "nodes = 60\n[gear]\nx = 3\n", "line 2: unknown table [gear]"),
        ("broken.toml", "nodes = 60\n[problem\n", "not valid TOML"),
        ("broken.yaml", "a: [1,\n b: 2\n", "not valid YAML at line"),
        ("key.yaml", "model:\n  deck_mass: 2.5\n  wheelbas: 0.4\n", "line 3: unknown key"),
    ],
)
def test_config_file_errors_name_the_file_line_and_key(tmp_path, name, text, says):
    config = tmp_path / name
    config.write_text(text)
    result = run_cli("solve", "SO", "--config", str(config), "--out", str(tmp_path / "x.npz"))
    assert result.returncode == 2
    assert str(config) in result.stderr and says in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_evaluating_a_shipped_policy_writes_into_the_current_folder(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    from training.evaluate import default_output

    shipped = ROOT / "training" / "policies" / "so" / "model.zip"
    monkeypatch.chdir(tmp_path)
    assert default_output(shipped) == tmp_path / "so_model.eval.json"
    run_model = tmp_path / "runs" / "so" / "best_model.zip"
    assert default_output(run_model) == run_model.with_suffix(".eval.json")


def test_overwrite_clears_the_earlier_runs_own_files(tmp_path):
    pytest.importorskip("stable_baselines3")
    from training.train_ppo import clear_run_folder

    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / "ppo_100_steps.zip").write_bytes(b"x")
    for name in ("eval_log.csv", "command.txt", "best_model.zip", "notes_of_mine.txt"):
        (run / name).write_text("old")
    removed = clear_run_folder(run)
    assert set(removed) == {"checkpoints", "eval_log.csv", "command.txt", "best_model.zip"}
    assert sorted(p.name for p in run.iterdir()) == ["notes_of_mine.txt"]  # not ours: kept


def test_sigint_during_training_keeps_a_loadable_checkpoint_that_resume_continues(tmp_path):
    """Ctrl-C mid-run: exit 130, a message naming the checkpoint, and --resume goes on."""
    pytest.importorskip("stable_baselines3")
    config = tmp_path / "tiny.yaml"
    config.write_text(
        "default:\n"
        "  env: {action_mode: pd, init_noise: 0.0}\n"
        "  ppo: {n_steps: 64, batch_size: 64, n_epochs: 1}\n"
        "  policy: {net_arch: [16]}\n"
        "  run: {n_envs: 1, timesteps: 1000000, eval_freq: 1000000, eval_episodes: 1,\n"
        "        checkpoint_freq: 128, norm_reward: true}\n"
        "SO: {}\n"
    )
    run = tmp_path / "run"
    command = [sys.executable, "-m", "training.train_ppo", "--manoeuvre", "SO", "--out", str(run)]
    command += ["--config", str(config), "--dummy-vec", "--no-progress"]
    # Ctrl-C as in a terminal: a shell's background job (pytest under nohup or
    # "&") passes SIGINT on as ignored, and Python then installs no handler
    proc = subprocess.Popen(
        command, cwd=ROOT, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint
    )
    deadline = time.monotonic() + 120
    while not list((run / "checkpoints").glob("*_steps.zip")) and time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.2)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err
    checkpoints = sorted(
        (run / "checkpoints").glob("*_steps.zip"), key=lambda p: int(p.stem.split("_")[-2])
    )
    from stable_baselines3 import PPO

    last = checkpoints[-1]
    done = PPO.load(last, device="cpu").num_timesteps
    resumed = subprocess.run(
        command[:-2] + ["--resume", str(last), "--timesteps", str(done + 128), "--dummy-vec"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert PPO.load(run / "model.zip", device="cpu").num_timesteps >= done + 128
