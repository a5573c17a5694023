"""Environment speed: Ollie-v0 against Gymnasium's Hopper-v5 (MuJoCo), same run.

    python benchmarks/env_bench.py --steps 20000 --repeats 5

Random actions, resets on episode end, through ``gym.make`` (so both carry
Gymnasium's standard wrappers). Two ways of drawing the actions, both timed:

- ``sampled``: ``env.action_space.sample()`` inside the timed loop (what a
  random-action rollout costs in all);
- ``pre-drawn``: the same sampler's actions drawn before the clock starts (what
  the environment itself costs: ``step`` and ``reset``).

The environments take turns, repeat after repeat, so that a change in the
machine's load reaches all of them alike; every turn replays the same seeded
actions, and each row reports the best and the median turn. Hopper-v5 needs
``pip install mujoco``; it is reported as missing otherwise. ``--profile``
prints where Ollie-v0's time goes.
"""

from __future__ import annotations

import argparse
import cProfile
import platform
import pstats
import statistics
import time

import gymnasium as gym

import ollie_env  # noqa: F401  (registers Ollie-v0)

CANDIDATES = (
    ("Ollie-v0", {}),
    ("Ollie-v0", {"action_mode": "effort"}),
    ("Hopper-v5", {}),
)


def timed_run(env: gym.Env, steps: int, seed: int, predrawn: bool) -> float:
    """Steps per second over ``steps`` random-action steps from ``reset(seed=seed)``."""
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)] if predrawn else None
    env.reset(seed=seed)
    start = time.perf_counter()
    for i in range(steps):
        action = actions[i] if actions is not None else env.action_space.sample()
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=5, help="turns per environment")
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()
    if args.steps < 1 or args.repeats < 1:
        parser.error("--steps and --repeats must be at least 1")
    print(f"{platform.processor() or platform.machine()}, python {platform.python_version()}")
    envs = {}
    for env_id, kwargs in CANDIDATES:
        label = env_id + (f" {kwargs}" if kwargs else "")
        try:
            envs[label] = gym.make(env_id, **kwargs)
        except (gym.error.DependencyNotInstalled, ImportError) as exc:
            print(f"{env_id}: not run ({exc})")
    rates: dict[tuple[str, str], list[float]] = {}
    for _ in range(args.repeats):
        for label, env in envs.items():
            for mode in ("sampled", "pre-drawn"):
                rate = timed_run(env, args.steps, seed=0, predrawn=mode == "pre-drawn")
                rates.setdefault((label, mode), []).append(rate)
    print(f"steps/s, {args.repeats} turns of {args.steps} steps each (best / median)")
    print(f"{'environment':40s} {'sampled':>17s} {'pre-drawn':>17s}")
    for label in envs:
        cells = [
            f"{max(rates[label, m]):8.0f} / {statistics.median(rates[label, m]):6.0f}"
            for m in ("sampled", "pre-drawn")
        ]
        print(f"{label:40s} {cells[0]:>17s} {cells[1]:>17s}")
    if "Hopper-v5" in envs:
        for mode in ("sampled", "pre-drawn"):
            best = max(rates["Ollie-v0", mode]) / max(rates["Hopper-v5", mode])
            median = statistics.median(rates["Ollie-v0", mode]) / statistics.median(
                rates["Hopper-v5", mode]
            )
            print(
                f"Ollie-v0 / Hopper-v5, {mode:9s}: {best:.2f} best, {median:.2f} median "
                "(target >= 1)"
            )
    for env in envs.values():
        env.close()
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
