"""Environment speed: Ollie-v0 against Gymnasium's Hopper-v5 (MuJoCo), same run.

    python benchmarks/env_bench.py --steps 20000

Random actions, resets on episode end, through ``gym.make`` (so both carry
Gymnasium's standard wrappers). Hopper-v5 needs ``pip install mujoco``; it is
reported as missing otherwise. ``--profile`` prints where Ollie-v0's time goes.
"""

from __future__ import annotations

import argparse
import cProfile
import platform
import pstats
import time

import gymnasium as gym

import ollie_env  # noqa: F401  (registers Ollie-v0)


def steps_per_second(env_id: str, steps: int, seed: int = 0, **kwargs) -> float:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()
    print(f"{platform.processor() or platform.machine()}, python {platform.python_version()}")
    rows = []
    for env_id, kwargs in (
        ("Ollie-v0", {}),
        ("Ollie-v0", {"action_mode": "effort"}),
        ("Hopper-v5", {}),
    ):
        try:
            rate = max(steps_per_second(env_id, args.steps, **kwargs) for _ in range(args.repeats))
        except (gym.error.DependencyNotInstalled, ImportError) as exc:
            print(f"{env_id}: not run ({exc})")
            continue
        label = env_id + (f" {kwargs}" if kwargs else "")
        rows.append((label, rate))
        print(f"{label:40s} {rate:9.0f} steps/s", flush=True)
    hopper = dict(rows).get("Hopper-v5")
    if hopper:
        ollie = dict(rows)["Ollie-v0"]
        print(f"Ollie-v0 / Hopper-v5 = {ollie / hopper:.2f} (target >= 1)")
    if args.profile:
        env = gym.make("Ollie-v0")
        env.reset(seed=0)
        profile = cProfile.Profile()
        profile.enable()
        for _ in range(args.steps // 4):
            if any(env.step(env.action_space.sample())[2:4]):
                env.reset()
        profile.disable()
        pstats.Stats(profile).sort_stats("tottime").print_stats(12)


if __name__ == "__main__":
    main()
