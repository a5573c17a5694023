"""Training configuration: ``ppo.yaml`` keyed by manoeuvre, merged over its defaults."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

DEFAULT_CONFIG = Path(__file__).with_name("ppo.yaml")
SECTIONS = ("env", "eval_env", "ppo", "policy", "run")


class ConfigError(ValueError):
    """A training configuration file is missing, malformed or names an unknown section."""


def load_config(
    manoeuvre: str, path: str | Path | None = None, variant: str | None = None
) -> dict[str, Any]:
    """The configuration of ``manoeuvre``: its section merged over ``default``,
    and with a ``variant`` the section ``MANOEUVRE-VARIANT`` merged over that
    (for example ``SO-riders``: SO over a set of riders)."""
    path = Path(path) if path is not None else DEFAULT_CONFIG
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(data, dict) or "default" not in data:
        raise ConfigError(f"{path}: needs a 'default' section")
    key = manoeuvre.upper()
    if key not in data:
        raise ConfigError(f"{path}: no section for manoeuvre {key!r}; it has {sorted(data)}")
    merged = copy.deepcopy(data["default"])
    keys = [key]
    if variant is not None:
        keys.append(f"{key}-{variant}")
        if keys[-1] not in data:
            variants = sorted(k for k in data if k.startswith(f"{key}-"))
            raise ConfigError(f"{path}: no section {keys[-1]!r}; variants of {key}: {variants}")
    for section in keys:
        for name, values in (data[section] or {}).items():
            if name not in SECTIONS:
                raise ConfigError(
                    f"{path}: unknown section {section}.{name}; known: {', '.join(SECTIONS)}"
                )
            merged.setdefault(name, {}).update(values or {})
    for name in merged:
        if name not in SECTIONS:
            raise ConfigError(f"{path}: unknown section default.{name}")
    merged.setdefault("eval_env", {})
    merged["manoeuvre"] = key
    if variant is not None:
        merged["variant"] = variant
    return merged


def env_kwargs(config: dict[str, Any], evaluation: bool = False) -> dict[str, Any]:
    """``gym.make`` keyword arguments for training or (``evaluation``) for evaluation."""
    kwargs = {"manoeuvre": config["manoeuvre"], **config.get("env", {})}
    if evaluation:
        kwargs.update(config.get("eval_env", {}))
    return kwargs


class LinearSchedule:
    """A learning rate falling linearly from ``start`` to ``end`` over the run.

    SB3 calls it with the progress remaining (1 at the first update, 0 at the
    last). A class, not a lambda, so a saved model can be loaded again.
    """

    def __init__(self, start: float, end: float):
        self.start, self.end = float(start), float(end)

    def __call__(self, progress_remaining: float) -> float:
        return self.end + (self.start - self.end) * progress_remaining

    def __repr__(self) -> str:
        return f"LinearSchedule({self.start:g} -> {self.end:g})"


def ppo_kwargs(config: dict[str, Any]) -> dict[str, Any]:
    """``PPO`` keyword arguments from the ``ppo`` section.

    ``learning_rate`` is a number, or ``{linear: [start, end]}`` for a rate
    falling linearly over the run.
    """
    kwargs = dict(config.get("ppo", {}))
    rate = kwargs.get("learning_rate")
    if isinstance(rate, dict):
        values = rate.get("linear")
        if set(rate) != {"linear"} or not isinstance(values, list) or len(values) != 2:
            raise ConfigError(
                f"ppo.learning_rate must be a number or {{linear: [start, end]}}, got {rate!r}"
            )
        start, end = (float(v) for v in values)
        if not (start > 0 and end >= 0):
            raise ConfigError(f"ppo.learning_rate: linear rates must be positive, got {values}")
        kwargs["learning_rate"] = LinearSchedule(start, end)
    return kwargs
