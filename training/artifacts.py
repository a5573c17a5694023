"""Where a run keeps its files, and loading a trained policy with its normaliser."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

import ollie_env  # noqa: F401  (registers Ollie-v0)

CONFIG_FILE = "config.yaml"
COMMAND_FILE = "command.txt"
EVAL_LOG = "eval_log.csv"
FINAL_MODEL, FINAL_NORMALISER = "model.zip", "vecnormalize.pkl"
BEST_MODEL, BEST_NORMALISER = "best_model.zip", "best_vecnormalize.pkl"
CHECKPOINTS = "checkpoints"
TRAINING_TIME = "training_time.txt"
TENSORBOARD = "tb"
#: everything a training run writes into its folder (what --overwrite removes)
RUN_FILES = (
    CONFIG_FILE,
    COMMAND_FILE,
    EVAL_LOG,
    FINAL_MODEL,
    FINAL_NORMALISER,
    BEST_MODEL,
    BEST_NORMALISER,
    CHECKPOINTS,
    TRAINING_TIME,
    TENSORBOARD,
)


def normaliser_path_for(model_path: Path) -> Path:
    """The VecNormalize file saved with a model (final, best or checkpoint)."""
    model_path = Path(model_path)
    name = model_path.name
    if name == BEST_MODEL:
        return model_path.with_name(BEST_NORMALISER)
    match = re.fullmatch(r"(.*)_(\d+)_steps\.zip", name)
    if match:  # CheckpointCallback's naming
        return model_path.with_name(f"{match.group(1)}_vecnormalize_{match.group(2)}_steps.pkl")
    return model_path.with_name(FINAL_NORMALISER)


#: the checkout a relative ``env.reference`` of a shipped policy is written against
PROJECT_ROOT = Path(__file__).resolve().parents[1]


def run_config_for(model_path: Path) -> dict[str, Any]:
    """The run configuration stored beside a model (or one folder up, for checkpoints).

    A relative ``env.reference`` that does not exist from the current folder is
    read from the project's root, where the shipped policies' references lie,
    so that a policy evaluates the same from any folder.
    """
    model_path = Path(model_path)
    for folder in (model_path.parent, model_path.parent.parent):
        path = folder / CONFIG_FILE
        if path.is_file():
            config = yaml.safe_load(path.read_text())
            env = config.get("env") or {}
            reference = env.get("reference")
            if isinstance(reference, str) and not Path(reference).is_absolute():
                if not Path(reference).exists() and (PROJECT_ROOT / reference).exists():
                    config["env"] = {**env, "reference": str(PROJECT_ROOT / reference)}
            return config
    raise FileNotFoundError(f"no {CONFIG_FILE} beside {model_path} or in its parent folder")


class TrainedPolicy:
    """A PPO model and its observation normaliser, as ``observation -> action``."""

    def __init__(self, model_path: str | Path, device: str = "cpu"):
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        from .config import env_kwargs

        model_path = Path(model_path)
        if not model_path.is_file():
            raise FileNotFoundError(f"model not found: {model_path}")
        norm_path = normaliser_path_for(model_path)
        if not norm_path.is_file():
            raise FileNotFoundError(f"normaliser not found: {norm_path} (saved with the model)")
        self.config = run_config_for(model_path)
        self.model = PPO.load(model_path, device=device)
        kwargs = env_kwargs(self.config, evaluation=True)
        venv = DummyVecEnv([lambda: gym.make("Ollie-v0", **kwargs)])
        self.normaliser = VecNormalize.load(str(norm_path), venv)
        self.normaliser.training = False
        self.normaliser.norm_reward = False

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        normalised = self.normaliser.normalize_obs(observation)
        action, _ = self.model.predict(normalised, deterministic=True)
        return action
