"""PPO imitation training on ``Ollie-v0`` (stable-baselines3) and its evaluation."""
