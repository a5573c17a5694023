"""The ground: flat at y = 0, or a step (ollie down / ollie up).

One definition of "the ground under a point", shared by the optimiser's
export, its stages and the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Ground:
    """Flat ground at y = 0, or a step of ``height`` with its edge at ``edge_x``."""

    height: float = 0.0
    edge_x: float = 1.2
    step_down: bool = True

    @classmethod
    def from_settings(cls, settings: dict) -> Ground:
        return cls(
            float(settings.get("step_height", 0.0)),
            float(settings.get("step_edge_x", 1.2)),
            bool(settings.get("step_down", True)),
        )

    def levels(self) -> tuple[float, float]:
        if self.height <= 0:
            return 0.0, 0.0
        return (self.height, 0.0) if self.step_down else (0.0, self.height)

    def height_at(self, x: np.ndarray) -> np.ndarray:
        """Ground height [m] under each x [m]."""
        before, after = self.levels()
        return np.where(np.asarray(x) < self.edge_x, before, after)

    def __post_init__(self) -> None:
        # the two levels, kept for level_at (it runs several times a simulator step)
        object.__setattr__(self, "_levels", self.levels())

    def level_at(self, x: float) -> float:
        """Ground height [m] under one x [m] (the scalar form of :meth:`height_at`)."""
        return self._levels[0] if x < self.edge_x else self._levels[1]
