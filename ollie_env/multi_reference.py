"""Ollie-v0 over a set of references: one episode, one reference drawn from the set.

``gym.make("Ollie-v0", reference=...)`` takes one file, or a set: a list of
files, a glob (``"refs/so_*.npz"``) or a folder (a ``trajopt sweep`` study's
``refs/`` is used when the folder has one). Each episode draws one reference
uniformly with the episode's seed; the simulator's rider and board are that
reference's ``params``. The observation is :class:`~ollie_env.env.OllieEnv`'s
50 entries followed by the model parameters that vary across the set, each
mapped to [-1, 1] over its bounds (``(2 v - lo - hi) / (hi - lo)``) and
clipped to [-2, 2]:

| parameter | unit |
|---|---|
| ``rider_mass`` (the rider's links scaled together) | kg |
| any other ``SkaterParams`` field except the four link masses | SI |

in :data:`PARAMETER_FEATURES` order. The bounds are the set's own range,
unless ``param_bounds={"rider_mass": (55, 95), ...}`` fixes them (and the
features): pass the training set's bounds to evaluate a policy on a
reference it was not trained on (a single reference with ``param_bounds``
is a set of one). ``info["reference"]`` names the episode's reference;
``reset(options={"reference": i})`` picks one.
"""

from __future__ import annotations

import glob
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .env import RESET_OPTIONS, OllieEnv
from .model import SkaterParams
from .reference import ReferenceMotion

_LINK_MASSES = ("torso_mass", "pelvis_mass", "upper_leg_mass", "lower_leg_mass")
#: the parameters an observation may carry, in this order
PARAMETER_FEATURES: tuple[str, ...] = ("rider_mass",) + tuple(
    name for name in SkaterParams.field_names() if name not in _LINK_MASSES
)
FEATURE_CLIP = 2.0


def resolve_references(reference: Any) -> list[Any]:
    """The reference(s) that ``reference`` names: [None] (the manoeuvre's
    shipped one), a ReferenceMotion, or paths from a file, list, glob or folder."""
    if reference is None or isinstance(reference, ReferenceMotion):
        return [reference]
    if isinstance(reference, (str, os.PathLike)):
        text = os.fspath(reference)
        if any(ch in text for ch in "*?["):
            found = sorted(glob.glob(text))
            if not found:
                raise FileNotFoundError(f"reference glob {text!r} matches no file")
            return [Path(f) for f in found]
        path = Path(text)
        if path.is_dir():
            folder = path / "refs" if (path / "refs").is_dir() else path
            found = sorted(folder.glob("*.npz"))
            if not found:
                raise FileNotFoundError(f"reference folder {folder} holds no .npz file")
            return found
        return [path]
    if isinstance(reference, Sequence) and not isinstance(reference, (bytes, bytearray)):
        items = [r if isinstance(r, ReferenceMotion) else Path(r) for r in reference]
        if not items:
            raise ValueError("reference: an empty list of references")
        return items
    raise TypeError(
        f"reference must be a path, a list of paths or a ReferenceMotion, got {reference!r}"
    )


def make_ollie_env(
    reference: Any = None, param_bounds: Mapping[str, Sequence[float]] | None = None, **kwargs
) -> gym.Env:
    """Ollie-v0's entry point: one reference gives :class:`OllieEnv`, a set
    (or ``param_bounds``) :class:`MultiReferenceOllieEnv`."""
    refs = resolve_references(reference)
    if len(refs) == 1 and param_bounds is None:
        return OllieEnv(reference=refs[0], **kwargs)
    return MultiReferenceOllieEnv(refs, param_bounds=param_bounds, **kwargs)


def parameter_values(p: SkaterParams) -> dict[str, float]:
    """Every :data:`PARAMETER_FEATURES` value of ``p``."""
    return {name: float(getattr(p, name)) for name in PARAMETER_FEATURES}


class MultiReferenceOllieEnv(gym.Env):
    """Ollie-v0 over several references (see the module docstring)."""

    metadata = OllieEnv.metadata

    def __init__(
        self,
        references: Sequence[Any],
        param_bounds: Mapping[str, Sequence[float]] | None = None,
        render_mode: str | None = None,
        **kwargs: Any,
    ):
        self.envs = [OllieEnv(reference=r, render_mode=render_mode, **kwargs) for r in references]
        self.names = [Path(e.reference.source).name for e in self.envs]
        values = [parameter_values(e.params) for e in self.envs]
        self.feature_names, self.bounds = _feature_bounds(values, param_bounds)
        self._values = [np.array([v[k] for k in self.feature_names], dtype=float) for v in values]
        lo = np.array([self.bounds[k][0] for k in self.feature_names])
        hi = np.array([self.bounds[k][1] for k in self.feature_names])
        self._mid, self._half = (lo + hi) / 2, (hi - lo) / 2
        first = self.envs[0]
        self.action_space = first.action_space
        extra = np.full(len(self.feature_names), FEATURE_CLIP, dtype=np.float32)
        self.observation_space = spaces.Box(
            np.concatenate([first.observation_space.low, -extra]),
            np.concatenate([first.observation_space.high, extra]),
            dtype=np.float32,
        )
        self.render_mode = render_mode
        self.index = 0

    @property
    def current(self) -> OllieEnv:
        return self.envs[self.index]

    @property
    def reference_peak(self) -> float:
        """The current reference's peak wheel height [m]."""
        return self.current.reference_peak

    def features(self, index: int) -> np.ndarray:
        """Reference ``index``'s normalised parameters (the observation's tail)."""
        scaled = (self._values[index] - self._mid) / self._half
        return np.clip(scaled, -FEATURE_CLIP, FEATURE_CLIP)

    def _observe(self, observation: np.ndarray) -> np.ndarray:
        tail = self.features(self.index).astype(np.float32)
        return np.concatenate([observation, tail]).astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw a reference (``options={"reference": i}`` picks it) and reset on it."""
        options = dict(options or {})
        unknown = set(options) - RESET_OPTIONS - {"reference"}
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {sorted(unknown)}; "
                f"known: {sorted(RESET_OPTIONS | {'reference'})}"
            )
        super().reset(seed=seed)
        if "reference" in options:
            index = int(options.pop("reference"))
            if not 0 <= index < len(self.envs):
                raise ValueError(f"options['reference'] must lie in [0, {len(self.envs) - 1}]")
        else:
            index = int(self.np_random.integers(len(self.envs)))
        self.index = index
        sub_seed = int(self.np_random.integers(2**31 - 1))
        observation, info = self.current.reset(seed=sub_seed, options=options or None)
        info["reference"] = self.names[index]
        return self._observe(observation), info

    def step(self, action):
        observation, reward, terminated, truncated, info = self.current.step(action)
        info["reference"] = self.names[self.index]
        return self._observe(observation), reward, terminated, truncated, info

    def render(self):
        return self.current.render()

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _feature_bounds(
    values: list[dict[str, float]], param_bounds: Mapping[str, Sequence[float]] | None
) -> tuple[list[str], dict[str, tuple[float, float]]]:
    """The observed parameters and their bounds: given, or where the set varies."""
    if param_bounds is not None:
        bounds = {}
        for key, pair in param_bounds.items():
            if key not in PARAMETER_FEATURES:
                raise KeyError(
                    f"param_bounds key {key!r} is not an observable parameter; "
                    f"known: {', '.join(PARAMETER_FEATURES)}"
                )
            lo, hi = (float(v) for v in pair)
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ValueError(f"param_bounds[{key!r}] must be finite with lo < hi, got {pair}")
            bounds[key] = (lo, hi)
        return [k for k in PARAMETER_FEATURES if k in bounds], bounds
    names, bounds = [], {}
    for key in PARAMETER_FEATURES:
        column = [v[key] for v in values]
        lo, hi = min(column), max(column)
        if hi - lo > 1e-9 * max(1.0, abs(hi)):
            names.append(key)
            bounds[key] = (lo, hi)
    return names, bounds
