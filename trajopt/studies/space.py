"""The points of a parameter study: grids and seeded space-filling samples.

``--grid key=lo:hi:step`` or ``--grid key=v1,v2,...`` (several grids make a
product), ``--samples N --range key=lo:hi`` (a scrambled Sobol sequence from
``scipy.stats.qmc``, seeded, scaled to the ranges). Every key is one that
``solve --set`` takes; each point is checked with :func:`build_settings`
before any solve starts, so a bad value is refused with its key.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from trajopt.formulation.settings import build_settings


@dataclass(frozen=True)
class StudySpace:
    """What a study varies: grids (a product) or ranges (sampled)."""

    grids: dict[str, list[float]] = field(default_factory=dict)
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    samples: int = 0
    seed: int = 0

    @property
    def keys(self) -> list[str]:
        return [*self.grids, *self.ranges]

    def points(self) -> list[dict[str, float]]:
        """Every point, in a fixed order (the same inputs give the same points)."""
        grid = [dict(zip(self.grids, values)) for values in itertools.product(*self.grids.values())]
        if not self.ranges:
            return grid
        from scipy.stats import qmc

        sampler = qmc.Sobol(d=len(self.ranges), scramble=True, seed=self.seed)
        with warnings.catch_warnings():  # any N works; a power of 2 balances best
            warnings.filterwarnings("ignore", message=".*balance properties.*")
            unit = sampler.random(self.samples)
        lo = np.array([r[0] for r in self.ranges.values()])
        hi = np.array([r[1] for r in self.ranges.values()])
        values = qmc.scale(unit, lo, hi) if np.all(hi > lo) else lo + unit * (hi - lo)
        sampled = [
            {k: round(float(v), 6) for k, v in zip(self.ranges, row)} for row in values.tolist()
        ]
        return [{**g, **s} for g in (grid or [{}]) for s in sampled]

    def to_dict(self) -> dict[str, Any]:
        return {
            "grids": self.grids,
            "ranges": {k: list(v) for k, v in self.ranges.items()},
            "samples": self.samples,
            "seed": self.seed,
        }


def _number(key: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{key}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{key}: {text!r} is not finite")
    return value


def _split(spec: str, option: str) -> tuple[str, str]:
    key, sep, values = spec.partition("=")
    if not sep or not key.strip() or not values.strip():
        raise ValueError(f"{option} {spec!r}: expected KEY=VALUES")
    return key.strip(), values.strip()


def parse_grid(spec: str) -> tuple[str, list[float]]:
    """``key=lo:hi:step`` (both ends included) or ``key=v1,v2,...``."""
    key, values = _split(spec, "--grid")
    if ":" in values:
        parts = values.split(":")
        if len(parts) != 3:
            raise ValueError(f"--grid {spec!r}: a range is lo:hi:step")
        lo, hi, step = (_number(key, p) for p in parts)
        if step <= 0:
            raise ValueError(f"--grid {spec!r}: the step must be positive")
        if lo > hi:
            raise ValueError(f"--grid {spec!r}: lo ({lo:g}) is above hi ({hi:g})")
        count = int(math.floor((hi - lo) / step + 1e-9)) + 1
        return key, [round(lo + i * step, 9) for i in range(count)]
    items = [v for v in values.split(",") if v.strip()]
    if not items:
        raise ValueError(f"--grid {spec!r}: no values")
    return key, [_number(key, v) for v in items]


def parse_range(spec: str) -> tuple[str, tuple[float, float]]:
    """``key=lo:hi`` with lo <= hi."""
    key, values = _split(spec, "--range")
    parts = values.split(":")
    if len(parts) != 2:
        raise ValueError(f"--range {spec!r}: expected KEY=LO:HI")
    lo, hi = (_number(key, p) for p in parts)
    if lo > hi:
        raise ValueError(f"--range {spec!r}: lo ({lo:g}) is above hi ({hi:g})")
    return key, (lo, hi)


def build_space(
    manoeuvre: str,
    grids: list[str],
    ranges: list[str],
    samples: int | None,
    seed: int,
    fixed: dict[str, Any],
) -> StudySpace:
    """Parse and check a study's options; every point's settings are validated."""
    parsed_grids = dict(parse_grid(g) for g in grids)
    parsed_ranges = dict(parse_range(r) for r in ranges)
    if len(parsed_grids) != len(grids) or len(parsed_ranges) != len(ranges):
        raise ValueError("a key is given twice in --grid or --range")
    both = set(parsed_grids) & set(parsed_ranges)
    if both:
        raise ValueError(f"{sorted(both)} both gridded and sampled")
    if parsed_ranges and not samples:
        raise ValueError("--range needs --samples N (N >= 1)")
    if samples and not parsed_ranges:
        raise ValueError("--samples needs at least one --range")
    if not parsed_grids and not parsed_ranges:
        raise ValueError("a study needs at least one --grid or --range")
    if samples is not None and samples < 0:
        raise ValueError("--samples must be positive")
    space = StudySpace(parsed_grids, parsed_ranges, samples or 0, seed)
    for point in space.points():
        build_settings(manoeuvre, {**fixed, **point})  # raises naming the key
    return space
