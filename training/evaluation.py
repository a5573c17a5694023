"""Run a policy on ``Ollie-v0`` for seeded episodes and summarise how well it ollies."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import gymnasium as gym
import numpy as np

import ollie_env  # noqa: F401  (registers Ollie-v0)

Policy = Callable[[np.ndarray], np.ndarray]


@dataclass
class EpisodeRecord:
    """One episode: its ollie outcome, tracking errors, return and length."""

    seed: int
    success: bool
    peak_wheel_height: float  # m, the lower wheel's peak
    height_ratio: float  # of the reference's peak
    landed: bool
    on_board: bool
    upright: bool
    board_error: float  # m, mean board-centre distance from the reference
    pose_error: float  # mean joint-coordinate RMS from the reference [rad, m]
    episode_return: float
    length: int
    termination: str | None = None
    frames: list[np.ndarray] = field(default_factory=list, repr=False)


def run_episode(
    env: gym.Env, policy: Policy, seed: int, record_frames: bool = False
) -> EpisodeRecord:
    """One episode of ``policy`` (observation -> action) from ``env.reset(seed=seed)``."""
    obs, _ = env.reset(seed=seed)
    frames = [env.render()] if record_frames else []
    total, length, board, pose = 0.0, 0, [], []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += float(reward)
        length += 1
        board.append(info["tracking_error"].get("board", np.nan))
        pose.append(info["tracking_error"].get("pose", np.nan))
        if record_frames:
            frames.append(env.render())
        if terminated or truncated:
            break
    ollie = info["ollie"]
    return EpisodeRecord(
        seed=seed,
        success=bool(ollie["success"]),
        peak_wheel_height=float(ollie["peak_wheel_height"]),
        height_ratio=float(ollie["height_ratio"]),
        landed=bool(ollie["landed"]),
        on_board=bool(ollie["on_board"]),
        upright=bool(ollie["upright"]),
        board_error=float(np.nanmean(board)),
        pose_error=float(np.nanmean(pose)),
        episode_return=total,
        length=length,
        termination=info.get("termination"),
        frames=frames,
    )


def summarise(records: list[EpisodeRecord], reference_peak: float) -> dict[str, float]:
    """Rates and means over episodes (heights in m, errors in m and rad/m)."""

    def mean(name: str) -> float:
        return float(np.mean([getattr(r, name) for r in records]))

    return {
        "episodes": len(records),
        "success_rate": mean("success"),
        "landing_rate": mean("landed"),
        "peak_wheel_height_mean": mean("peak_wheel_height"),
        "reference_peak_wheel_height": float(reference_peak),
        "height_ratio_mean": mean("height_ratio"),
        "board_error_mean": mean("board_error"),
        "pose_error_mean": mean("pose_error"),
        "return_mean": mean("episode_return"),
        "return_std": float(np.std([r.episode_return for r in records])),
        "length_mean": mean("length"),
    }


def record_dict(record: EpisodeRecord) -> dict:
    """An episode record without its frames (for JSON)."""
    out = asdict(record)
    out.pop("frames")
    return out
