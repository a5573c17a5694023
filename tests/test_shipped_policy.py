"""The shipped policies load, run, and reproduce their published evaluations."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import pytest

pytest.importorskip("stable_baselines3")

from training.artifacts import TrainedPolicy  # noqa: E402
from training.config import env_kwargs  # noqa: E402
from training.evaluation import run_episode  # noqa: E402

POLICIES = Path(__file__).resolve().parents[1] / "training" / "policies"
SHIPPED = ("so", "ro", "od", "ou", "so_noff", "ro_noff", "so_riders")


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_policy_files_are_there(name):
    for file in ("model.zip", "vecnormalize.pkl", "config.yaml", "evaluation.json", "README.md"):
        assert (POLICIES / name / file).is_file(), file


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_policy_reproduces_its_evaluation_episodes(name):
    policy = TrainedPolicy(POLICIES / name / "model.zip")
    assert policy.config["manoeuvre"] == name.split("_")[0].upper()
    published = json.loads((POLICIES / name / "evaluation.json").read_text())
    env = gym.make("Ollie-v0", **env_kwargs(policy.config, evaluation=True))
    for episode in published["episodes"][:3]:
        record = run_episode(env, policy, seed=episode["seed"])
        assert record.length == episode["length"]
        assert record.success == episode["success"]
        assert record.episode_return == pytest.approx(episode["episode_return"], rel=1e-6)


def test_a_policy_pinned_to_an_older_reference_reads_it_from_any_folder(tmp_path, monkeypatch):
    """``env.reference`` in a shipped policy's config is relative to the project
    root: evaluated from another folder, the policy still gets that file, and
    it is not the shipped reference of today."""
    import numpy as np

    from ollie_env.reference import ReferenceMotion, shipped_reference_path
    from training.artifacts import run_config_for

    monkeypatch.chdir(tmp_path)
    config = run_config_for(POLICIES / "so_noff" / "model.zip")
    pinned = Path(config["env"]["reference"])
    assert pinned.is_absolute() and pinned.is_file()
    today = ReferenceMotion.load(shipped_reference_path("SO"))
    assert not np.array_equal(ReferenceMotion.load(pinned)["q"], today["q"])
