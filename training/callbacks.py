"""Callbacks during training: checkpoints written atomically, and evaluations
that keep the best model by ollie success, then by return."""

from __future__ import annotations

import csv
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

from ollie_env.atomic import atomic_path

from .artifacts import BEST_MODEL, BEST_NORMALISER, EVAL_LOG
from .evaluation import run_episode, summarise

LOG_FIELDS = (
    "timesteps",
    "wall_s",
    "success_rate",
    "landing_rate",
    "height_ratio_mean",
    "board_error_mean",
    "return_mean",
    "length_mean",
)


def save_atomically(model, normaliser, model_path: Path, normaliser_path: Path | None) -> None:
    """Save ``model`` (a zip) and ``normaliser`` (a VecNormalize or None), each atomically.

    The normaliser first: where a model file exists, so does its normaliser.
    A stop mid-write (Ctrl-C) leaves no partial file behind.
    """
    if normaliser is not None and normaliser_path is not None:
        with atomic_path(normaliser_path) as tmp:
            normaliser.save(str(tmp))
    with atomic_path(model_path) as tmp:
        model.save(tmp)


class AtomicCheckpointCallback(CheckpointCallback):
    """SB3's checkpoints (``ppo_N_steps.zip`` and its VecNormalize), written atomically.

    A run stopped while a checkpoint is written keeps its earlier checkpoints,
    and the latest file on disk is always a whole one to ``--resume`` from.
    """

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            normaliser = self.model.get_vec_normalize_env() if self.save_vecnormalize else None
            save_atomically(
                self.model,
                normaliser,
                Path(self._checkpoint_path(extension="zip")),
                Path(self._checkpoint_path("vecnormalize_", extension="pkl")),
            )
        return True


class SuccessEvalCallback(BaseCallback):
    """Every ``eval_freq`` environment steps, run ``episodes`` deterministic episodes.

    The evaluation environment is built from ``env_kwargs`` (normally from the
    first node, no reference-state initialisation) and sees observations
    through the training normaliser's current statistics. The best model so far
    by (success rate, mean return) is saved with its normaliser in ``out``;
    every evaluation is a row of ``eval_log.csv`` and is logged to TensorBoard.
    """

    def __init__(
        self,
        env_kwargs: dict[str, Any],
        out: Path,
        eval_freq: int,
        episodes: int,
        seed: int = 0,
        verbose: int = 1,
    ):
        super().__init__(verbose)
        self.env_kwargs, self.out = env_kwargs, Path(out)
        self.eval_freq, self.episodes, self.seed = int(eval_freq), int(episodes), int(seed)
        self.best: tuple[float, float] | None = None
        self.last_eval = 0
        self.start = time.perf_counter()

    def _init_callback(self) -> None:
        self.env = gym.make("Ollie-v0", **self.env_kwargs)
        self.log_path = self.out / EVAL_LOG
        if not self.log_path.exists():
            with self.log_path.open("w", newline="") as f:
                csv.writer(f).writerow(LOG_FIELDS)
        self.last_eval = self.num_timesteps

    def _on_step(self) -> bool:
        if self.num_timesteps - self.last_eval >= self.eval_freq:
            self.last_eval = self.num_timesteps
            self.evaluate()
        return True

    def evaluate(self) -> dict[str, float]:
        normaliser = self.model.get_vec_normalize_env()

        def policy(obs):
            if normaliser is not None:
                obs = normaliser.normalize_obs(obs)
            return self.model.predict(obs, deterministic=True)[0]

        records = [run_episode(self.env, policy, seed=self.seed + i) for i in range(self.episodes)]
        summary = summarise(records, self.env.unwrapped.reference_peak)
        summary["timesteps"] = self.num_timesteps
        summary["wall_s"] = time.perf_counter() - self.start
        for key in ("success_rate", "landing_rate", "height_ratio_mean", "board_error_mean"):
            self.logger.record(f"eval/{key}", summary[key])
        self.logger.record("eval/return_mean", summary["return_mean"])
        with self.log_path.open("a", newline="") as f:
            row = [str(self.num_timesteps)] + [f"{summary[k]:.6g}" for k in LOG_FIELDS[1:]]
            csv.writer(f).writerow(row)
        score = (summary["success_rate"], summary["return_mean"])
        improved = self.best is None or score > self.best
        if improved:
            self.best = score
            save_atomically(
                self.model, normaliser, self.out / BEST_MODEL, self.out / BEST_NORMALISER
            )
        if self.verbose:
            print(
                f"[eval] {self.num_timesteps:>9d} steps  success {summary['success_rate']:.0%}  "
                f"height {summary['height_ratio_mean']:.0%} of ref  "
                f"board err {summary['board_error_mean'] * 100:.1f} cm  "
                f"return {summary['return_mean']:.1f}" + ("  (best)" if improved else ""),
                flush=True,
            )
        return summary
