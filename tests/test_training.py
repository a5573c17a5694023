"""PPO training and evaluation scripts: a smoke run that saves, reloads and evaluates."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

import gymnasium as gym  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402

import ollie_env  # noqa: E402, F401  (registers Ollie-v0)
from training import evaluate, train_ppo  # noqa: E402
from training.artifacts import (  # noqa: E402
    FINAL_MODEL,  # noqa: E402
    TrainedPolicy,
    normaliser_path_for,
)
from training.config import ConfigError, env_kwargs, load_config  # noqa: E402

TINY = {
    "default": {
        "env": {"init_noise": 0.1},
        "eval_env": {"reference_state_init": False},
        "ppo": {"n_steps": 64, "batch_size": 32, "n_epochs": 2},
        "policy": {"net_arch": [16, 16], "log_std_init": -1.5},
        "run": {
            "n_envs": 2,
            "timesteps": 256,
            "eval_freq": 128,
            "eval_episodes": 1,
            "checkpoint_freq": 128,
            "norm_reward": True,
        },
    },
    "SO": {},
}


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("train")
    config = folder / "tiny.yaml"
    config.write_text(yaml.safe_dump(TINY))
    out = folder / "run"
    code = train_ppo.main(
        ["--manoeuvre", "SO", "--config", str(config), "--out", str(out), "--no-progress"]
    )
    assert code == 0
    return out


def test_smoke_run_writes_a_reproducible_run_folder(trained_run):
    for name in (
        "config.yaml",
        "command.txt",
        "model.zip",
        "vecnormalize.pkl",
        "best_model.zip",
        "best_vecnormalize.pkl",
        "eval_log.csv",
        "training_time.txt",
    ):
        assert (trained_run / name).is_file(), name
    saved = yaml.safe_load((trained_run / "config.yaml").read_text())
    assert saved["manoeuvre"] == "SO" and saved["ppo"]["n_steps"] == 64
    rows = (trained_run / "eval_log.csv").read_text().strip().splitlines()
    assert rows[0].startswith("timesteps,") and len(rows) >= 2
    checkpoints = sorted((trained_run / "checkpoints").glob("ppo_*_steps.zip"))
    assert checkpoints and all(normaliser_path_for(c).is_file() for c in checkpoints)


def test_model_and_normaliser_reload_and_act(trained_run):
    policy = TrainedPolicy(trained_run / "model.zip")
    assert policy.normaliser.training is False
    obs = np.zeros(50, np.float32)
    action = policy(obs)
    assert action.shape == (5,) and np.all(np.abs(action) <= 1.0 + 1e-6)
    np.testing.assert_array_equal(action, policy(obs))  # deterministic


def test_evaluate_writes_results_and_a_gif(trained_run, tmp_path):
    out, video = tmp_path / "eval.json", tmp_path / "episode.gif"
    code = evaluate.main(
        [
            str(trained_run / "best_model.zip"),
            "--episodes",
            "2",
            "--out",
            str(out),
            "--video",
            str(video),
            "--baseline",
        ]
    )
    assert code == 0
    result = json.loads(out.read_text())
    assert result["policy"]["episodes"] == 2 and len(result["episodes"]) == 2
    assert 0.0 <= result["policy"]["success_rate"] <= 1.0
    assert "zero_action_baseline" in result
    assert video.stat().st_size > 1000


def test_resume_continues_from_a_checkpoint(trained_run, tmp_path):
    checkpoint = trained_run / "checkpoints" / "ppo_256_steps.zip"
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "resumed"
    code = train_ppo.main(
        [
            "--config",
            str(config),
            "--out",
            str(out),
            "--resume",
            str(checkpoint),
            "--timesteps",
            "384",
            "--no-progress",
        ]
    )
    assert code == 0
    # --timesteps is the total: the 256-step checkpoint goes on to 384 (one 128-step rollout)
    assert PPO.load(out / "model.zip", device="cpu").num_timesteps == 384


def test_resume_past_the_total_is_refused_before_anything_is_written(trained_run, tmp_path, capsys):
    checkpoint = trained_run / "checkpoints" / "ppo_256_steps.zip"
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "resumed"
    argv = ["--config", str(config), "--out", str(out), "--resume", str(checkpoint)]
    assert train_ppo.main([*argv, "--timesteps", "256", "--no-progress"]) == 2
    assert "already at 256 steps" in capsys.readouterr().err
    assert not out.exists()


def test_a_non_empty_run_folder_is_not_overwritten(trained_run, capsys):
    before = (trained_run / "model.zip").read_bytes()
    assert train_ppo.main(["--out", str(trained_run), "--no-progress"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (trained_run / "model.zip").read_bytes() == before


def test_bad_config_and_missing_model_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"default": {}, "SO": {"rewards": {}}}))
    with pytest.raises(ConfigError, match="unknown section SO.rewards"):
        load_config("SO", bad)
    assert train_ppo.main(["--config", str(bad), "--out", str(tmp_path / "r")]) == 2
    assert evaluate.main([str(tmp_path / "missing.zip")]) == 2
    assert "model not found" in capsys.readouterr().err


def test_default_config_has_every_manoeuvre():
    for manoeuvre in ("SO", "RO", "OD", "OU"):
        config = load_config(manoeuvre)
        assert config["manoeuvre"] == manoeuvre
        assert config["run"]["n_envs"] >= 1 and config["ppo"]["gamma"] < 1


def test_a_variant_merges_over_its_manoeuvre_and_names_its_siblings(tmp_path):
    config = load_config("SO", variant="riders")
    assert config["variant"] == "riders" and config["manoeuvre"] == "SO"
    assert config["env"]["param_bounds"] == {"rider_mass": [55.0, 95.0]}
    assert config["env"]["init_noise"] == load_config("SO")["env"]["init_noise"]
    assert load_config("RO", variant="no-feedforward")["env"]["feedforward"] is False
    with pytest.raises(ConfigError, match="SO-riders"):
        load_config("SO", variant="ridres")
    # the riders set the variant trains on is shipped, and it is a set of riders
    env = gym.make("Ollie-v0", **env_kwargs(config))
    assert env.unwrapped.feature_names == ["rider_mass"] and len(env.unwrapped.envs) == 9


def test_evaluate_refuses_a_missing_reference(trained_run, capsys):
    model = trained_run / FINAL_MODEL
    assert evaluate.main([str(model), "--episodes", "1", "--reference", "nowhere.npz"]) == 2
    assert "nowhere.npz" in capsys.readouterr().err


def test_a_linear_learning_rate_schedule_from_the_yaml():
    from training.config import ConfigError, LinearSchedule, ppo_kwargs

    kwargs = ppo_kwargs({"ppo": {"learning_rate": {"linear": [3e-4, 3e-5]}, "gamma": 0.95}})
    rate = kwargs["learning_rate"]
    assert isinstance(rate, LinearSchedule) and kwargs["gamma"] == 0.95
    assert rate(1.0) == pytest.approx(3e-4) and rate(0.0) == pytest.approx(3e-5)
    assert rate(0.5) == pytest.approx(1.65e-4)
    assert ppo_kwargs({"ppo": {"learning_rate": 1e-4}})["learning_rate"] == 1e-4
    for bad in ({"linear": [3e-4]}, {"cosine": [1, 0]}, {"linear": [-1, 0]}):
        with pytest.raises(ConfigError, match="learning_rate"):
            ppo_kwargs({"ppo": {"learning_rate": bad}})


def test_a_save_stopped_midway_leaves_no_partial_file_and_keeps_the_last_whole_one(tmp_path):
    from training.callbacks import save_atomically

    class Normaliser:
        def save(self, path):
            Path(path).write_bytes(b"stats")

    class Model:
        def __init__(self, stop: bool):
            self.stop = stop

        def save(self, path):
            Path(path).write_bytes(b"PK half a zip")
            if self.stop:  # Ctrl-C while the zip is written
                raise KeyboardInterrupt

    model_path, stats_path = tmp_path / "ppo_128_steps.zip", tmp_path / "ppo_vn_128_steps.pkl"
    save_atomically(Model(stop=False), Normaliser(), model_path, stats_path)
    assert model_path.read_bytes() == b"PK half a zip" and stats_path.read_bytes() == b"stats"
    later = tmp_path / "ppo_256_steps.zip"
    with pytest.raises(KeyboardInterrupt):
        save_atomically(Model(stop=True), None, later, None)
    assert sorted(p.name for p in tmp_path.iterdir()) == [model_path.name, stats_path.name]
    with pytest.raises(KeyboardInterrupt):  # over an existing file: the old one stays
        save_atomically(Model(stop=True), None, model_path, None)
    assert model_path.read_bytes() == b"PK half a zip"


def test_checkpoints_are_whole_zips_with_their_normalisers(trained_run):
    checkpoints = sorted((trained_run / "checkpoints").glob("*_steps.zip"))
    assert checkpoints
    for path in checkpoints:
        assert PPO.load(path, device="cpu").num_timesteps > 0
        assert normaliser_path_for(path).is_file()
    assert not [p for p in (trained_run / "checkpoints").iterdir() if p.name.startswith(".")]
