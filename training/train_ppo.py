"""Train PPO to track a reference ollie: ``python -m training.train_ppo --manoeuvre SO``.

The run folder receives the resolved configuration (``config.yaml``), the
command line, TensorBoard logs (``tb/``), periodic checkpoints with their
normalisers (``checkpoints/``), the evaluation log (``eval_log.csv``), the
best model by ollie success (``best_model.zip`` + ``best_vecnormalize.pkl``)
and the final model (``model.zip`` + ``vecnormalize.pkl``).
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from ollie_env.reference import MANOEUVRES

from .artifacts import (
    CHECKPOINTS,
    COMMAND_FILE,
    CONFIG_FILE,
    FINAL_MODEL,
    FINAL_NORMALISER,
    RUN_FILES,
    TENSORBOARD,
    TRAINING_TIME,
    normaliser_path_for,
)
from .config import ConfigError, env_kwargs, load_config, ppo_kwargs


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m training.train_ppo", description="PPO imitation training on Ollie-v0"
    )
    parser.add_argument("--manoeuvre", default="SO", type=str.upper, choices=MANOEUVRES)
    parser.add_argument(
        "--variant",
        help="a variant section of the config, MANOEUVRE-VARIANT (e.g. riders, no-feedforward)",
    )
    parser.add_argument("--out", type=Path, required=True, help="run folder")
    parser.add_argument("--timesteps", type=float, help="total env steps (default: config)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--config", type=Path, help="hyperparameter YAML (default: ppo.yaml)")
    parser.add_argument(
        "--resume", type=Path, help="checkpoint .zip to continue from (up to --timesteps in all)"
    )
    parser.add_argument("--n-envs", type=int, help="parallel environments (default: config)")
    parser.add_argument("--eval-freq", type=int, help="env steps between evaluations")
    parser.add_argument("--eval-episodes", type=int, help="episodes per evaluation")
    parser.add_argument("--dummy-vec", action="store_true", help="no subprocesses (debugging)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--overwrite", action="store_true", help="reuse a non-empty run folder")
    return parser.parse_args(argv)


def resolve_config(args: argparse.Namespace) -> dict[str, Any]:
    config = load_config(args.manoeuvre, args.config, args.variant)
    run = config["run"]
    for key, value in (
        ("timesteps", args.timesteps),
        ("n_envs", args.n_envs),
        ("eval_freq", args.eval_freq),
        ("eval_episodes", args.eval_episodes),
    ):
        if value is not None:
            run[key] = int(value)
    for key in ("timesteps", "n_envs", "eval_freq", "eval_episodes", "checkpoint_freq"):
        if int(run[key]) < 1:
            raise ConfigError(f"run.{key} must be a positive integer, got {run[key]}")
    run["seed"] = args.seed
    ppo_kwargs(config)  # a malformed learning-rate schedule fails before anything is written
    return config


def make_training_env(config: dict[str, Any], seed: int, dummy: bool):
    """The vectorised, normalised training environment."""
    import gymnasium as gym
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    import ollie_env  # noqa: F401

    kwargs = env_kwargs(config)
    n_envs = int(config["run"]["n_envs"])
    vec_cls = DummyVecEnv if dummy or n_envs == 1 else SubprocVecEnv
    return make_vec_env(
        lambda: gym.make("ollie_env:Ollie-v0", **kwargs),
        n_envs=n_envs,
        seed=seed,
        vec_env_cls=vec_cls,
    )


def train(args: argparse.Namespace) -> Path:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecNormalize

    from .callbacks import AtomicCheckpointCallback, SuccessEvalCallback, save_atomically

    config = resolve_config(args)
    out: Path = args.out
    if args.resume is None and out.exists() and any(out.iterdir()) and not args.overwrite:
        raise FileExistsError(
            f"run folder {out} is not empty; pass --resume CHECKPOINT to continue it, "
            "--overwrite to reuse it, or choose another --out"
        )
    if args.resume is not None and not args.resume.is_file():
        raise FileNotFoundError(f"checkpoint not found: {args.resume}")
    if args.resume is not None:
        # --timesteps is the total to reach: check it before anything is written
        done = _checkpoint_steps(args.resume)
        if done >= int(config["run"]["timesteps"]):
            raise ValueError(
                f"the checkpoint is already at {done} steps and --timesteps (or the config's "
                f"run.timesteps) is the total to reach, {config['run']['timesteps']}: "
                "ask for more"
            )
    if args.overwrite and args.resume is None and out.is_dir():
        removed = clear_run_folder(out)
        if removed:
            print(f"--overwrite: removed the earlier run's {', '.join(removed)} from {out}")
    out.mkdir(parents=True, exist_ok=True)
    (out / CONFIG_FILE).write_text(yaml.safe_dump(config, sort_keys=False))
    with (out / COMMAND_FILE).open("a") as f:
        f.write(shlex.join([sys.executable, "-m", "training.train_ppo", *sys.argv[1:]]) + "\n")

    torch.set_num_threads(1)  # the cores go to the environment workers
    run = config["run"]
    venv = make_training_env(config, args.seed, args.dummy_vec)
    if args.resume is not None:
        venv = VecNormalize.load(str(normaliser_path_for(args.resume)), venv)
        model = PPO.load(args.resume, env=venv, device="cpu")
        print(f"resuming from {args.resume} at {model.num_timesteps} steps", flush=True)
    else:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=bool(run["norm_reward"]))
        model = PPO(
            "MlpPolicy",
            venv,
            policy_kwargs=config["policy"],
            seed=args.seed,
            device="cpu",
            tensorboard_log=str(out / TENSORBOARD),
            verbose=0,
            **ppo_kwargs(config),
        )
    n_envs = int(run["n_envs"])
    callbacks = CallbackList(
        [
            AtomicCheckpointCallback(
                save_freq=max(1, int(run["checkpoint_freq"]) // n_envs),
                save_path=str(out / CHECKPOINTS),
                name_prefix="ppo",
                save_vecnormalize=True,
            ),
            SuccessEvalCallback(
                env_kwargs(config, evaluation=True),
                out,
                eval_freq=int(run["eval_freq"]),
                episodes=int(run["eval_episodes"]),
                seed=10_000 + args.seed,
            ),
        ]
    )
    start = time.perf_counter()
    print(
        f"training PPO on Ollie-v0 ({config['manoeuvre']}) for {run['timesteps']} steps "
        f"with {n_envs} envs; run folder {out}",
        flush=True,
    )
    try:
        model.learn(
            # SB3 counts a resumed run's steps on top of the checkpoint's
            total_timesteps=int(run["timesteps"]) - model.num_timesteps,
            callback=callbacks,
            progress_bar=not args.no_progress,
            reset_num_timesteps=args.resume is None,
            tb_log_name="ppo",
        )
    except KeyboardInterrupt:
        venv.close()
        last = latest_checkpoint(out)
        resume = f"; continue with --resume {last}" if last else ""
        print(
            f"\ninterrupted at {model.num_timesteps} steps; the run's checkpoints are in "
            f"{out / CHECKPOINTS}{resume}",
            file=sys.stderr,
        )
        raise
    save_atomically(model, venv, out / FINAL_MODEL, out / FINAL_NORMALISER)
    venv.close()
    wall = time.perf_counter() - start
    with (out / TRAINING_TIME).open("a") as f:
        f.write(f"{model.num_timesteps} steps in {wall:.0f} s\n")
    print(f"done: {model.num_timesteps} steps in {wall / 60:.1f} min; wrote {out}", flush=True)
    return out


def _checkpoint_steps(path: Path) -> int:
    """The environment steps a saved PPO model was trained for (read off its zip)."""
    from stable_baselines3.common.save_util import load_from_zip_file

    data, _, _ = load_from_zip_file(path, load_data=True, device="cpu")
    return int(data["num_timesteps"])


def clear_run_folder(out: Path) -> list[str]:
    """Remove what an earlier run wrote into ``out`` (its own files only); their names."""
    import shutil

    removed = []
    for name in RUN_FILES:
        path = out / name
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()
        else:
            continue
        removed.append(name)
    return removed


def latest_checkpoint(out: Path) -> Path | None:
    """The run's checkpoint with the most steps, if any."""
    found = sorted(
        (out / CHECKPOINTS).glob("*_steps.zip"),
        key=lambda p: int(p.stem.rsplit("_", 2)[-2]),
    )
    return found[-1] if found else None


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        train(args)
    except (ConfigError, FileExistsError, FileNotFoundError, KeyError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
