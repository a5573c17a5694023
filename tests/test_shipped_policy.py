"""The shipped SO policy loads, runs, and reproduces its published evaluation."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import pytest

pytest.importorskip("stable_baselines3")

from training.artifacts import TrainedPolicy  # noqa: E402
from training.config import env_kwargs  # noqa: E402
from training.evaluation import run_episode  # noqa: E402

POLICY = Path(__file__).resolve().parents[1] / "training" / "policies" / "so"


def test_shipped_policy_files_are_there():
    for name in ("model.zip", "vecnormalize.pkl", "config.yaml", "evaluation.json"):
        assert (POLICY / name).is_file(), name


def test_shipped_policy_reproduces_its_evaluation_episodes():
    policy = TrainedPolicy(POLICY / "model.zip")
    published = json.loads((POLICY / "evaluation.json").read_text())
    env = gym.make("Ollie-v0", **env_kwargs(policy.config, evaluation=True))
    for episode in published["episodes"][:3]:
        record = run_episode(env, policy, seed=episode["seed"])
        assert record.length == episode["length"]
        assert record.success == episode["success"]
        assert record.episode_return == pytest.approx(episode["episode_return"], rel=1e-6)
