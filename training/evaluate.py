"""Evaluate a trained policy: ``python -m training.evaluate runs/so/best_model.zip``.

Runs the deterministic policy for N seeded episodes from the reference's first
node (the run's evaluation settings: no reference-state initialisation, the
run's random push at reset), prints and saves the ollie success rate, the
height reached against the reference's, landing, tracking errors, return and
length, and writes a GIF (or MP4) of the median-return episode with the reference
ghost.
``--baseline`` evaluates the zero action on the same episodes too (PD tracking
of the reference, with its feedforward when the run uses it), so the policy's
gain over plain tracking is visible.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ollie_env.atomic import atomic_path, write_text_atomic

from .artifacts import TrainedPolicy
from .config import env_kwargs
from .evaluation import EpisodeRecord, Policy, record_dict, run_episode, summarise


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m training.evaluate", description="Evaluate a PPO policy on Ollie-v0"
    )
    parser.add_argument("model", type=Path, help="model .zip (its normaliser lies beside it)")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0, help="first episode seed")
    parser.add_argument("--video", type=Path, help="GIF or MP4 of the median-return episode")
    parser.add_argument(
        "--out",
        type=Path,
        help="JSON results (default: MODEL.eval.json beside a run's model; for a shipped "
        "policy, FOLDER_MODEL.eval.json in the current folder)",
    )
    parser.add_argument("--baseline", action="store_true", help="also evaluate the zero action")
    parser.add_argument(
        "--reference",
        type=Path,
        help="evaluate on this reference file (or set) instead of the policy's own; a "
        "many-references policy keeps its parameter bounds",
    )
    return parser.parse_args(argv)


def evaluate_policy(
    policy: Policy, kwargs: dict[str, Any], episodes: int, seed: int
) -> tuple[list[EpisodeRecord], dict[str, float]]:
    env = gym.make("Ollie-v0", **kwargs)
    records = [run_episode(env, policy, seed + i) for i in range(episodes)]
    return records, summarise(records, env.unwrapped.reference_peak)


def format_summary(name: str, s: dict[str, float]) -> str:
    return (
        f"{name:8s} success {s['success_rate']:6.1%}  landed {s['landing_rate']:6.1%}  "
        f"peak wheel {s['peak_wheel_height_mean'] * 100:5.1f} cm "
        f"(ref {s['reference_peak_wheel_height'] * 100:.1f} cm)  "
        f"board err {s['board_error_mean'] * 100:5.1f} cm  pose err {s['pose_error_mean']:.3f}  "
        f"return {s['return_mean']:5.1f} +- {s['return_std']:.1f}  length {s['length_mean']:.1f}"
    )


def check_video_suffix(path: Path) -> str:
    """``.gif`` (always) or ``.mp4`` (needs imageio-ffmpeg); anything else is an error."""
    suffix = path.suffix.lower()
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise ValueError(
                "--video .mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg)"
            ) from None
        return suffix
    if suffix != ".gif":
        raise ValueError(f"--video must end in .gif or .mp4, got {path}")
    return suffix


def write_video(path: Path, policy: Policy, kwargs: dict[str, Any], seed: int) -> None:
    import imageio.v3 as iio

    suffix = check_video_suffix(path)
    env = gym.make("Ollie-v0", render_mode="rgb_array", **kwargs)
    record = run_episode(env, policy, seed, record_frames=True)
    with atomic_path(path) as tmp:
        if suffix == ".gif":
            iio.imwrite(tmp, record.frames, duration=40, loop=0)
        else:
            iio.imwrite(tmp, record.frames, fps=25, codec="libx264", macro_block_size=8)


def default_output(model: Path) -> Path:
    """Where the JSON goes without ``--out``: beside a model in a run folder, but for a
    model shipped inside the installed package, into the current folder."""
    package = Path(__file__).resolve().parent
    model = Path(model)
    if package in model.resolve().parents:
        return Path.cwd() / f"{model.parent.name}_{model.stem}.eval.json"
    return model.with_suffix(".eval.json")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.episodes < 1:
        print("error: --episodes must be at least 1", file=sys.stderr)
        return 2
    try:
        if args.video is not None:
            check_video_suffix(args.video)
        policy = TrainedPolicy(args.model)
    except (FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    kwargs = env_kwargs(policy.config, evaluation=True)
    if args.reference is not None:
        if not args.reference.exists() and not any(c in str(args.reference) for c in "*?["):
            print(f"error: --reference {args.reference} does not exist", file=sys.stderr)
            return 2
        kwargs["reference"] = str(args.reference)
    records, summary = evaluate_policy(policy, kwargs, args.episodes, args.seed)
    print(f"{args.episodes} episodes of {policy.config['manoeuvre']} from seed {args.seed}")
    print(format_summary("policy", summary))
    result: dict[str, Any] = {
        "model": str(args.model),
        "env_kwargs": kwargs,
        "seed": args.seed,
        "policy": summary,
        "episodes": [record_dict(r) for r in records],
    }
    if args.baseline:
        _, base = evaluate_policy(lambda obs: np.zeros(5), kwargs, args.episodes, args.seed)
        print(format_summary("baseline", base))
        result["zero_action_baseline"] = base
    out = args.out or default_output(args.model)
    write_text_atomic(out, json.dumps(result, indent=2))
    print(f"wrote {out}")
    if args.video is not None:
        returns = np.array([r.episode_return for r in records])
        median = records[int(np.argsort(returns)[len(returns) // 2])]
        write_video(args.video, policy, kwargs, median.seed)
        print(f"wrote {args.video} (seed {median.seed}, return {median.episode_return:.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
