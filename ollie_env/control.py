"""Joint-space PD control around a reference, shared by the replay and the environment."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import U_IS_FORCE


@dataclass(frozen=True)
class TrackingGains:
    """PD gains on the joint coordinates: hinges [N*m/rad, N*m*s/rad], legs [N/m, N*s/m].

    ``rate`` is where the loop runs: "control" evaluates the law once per
    control step and holds the effort; "physics" evaluates it at every physics
    substep against targets interpolated across the step, which tolerates far
    stiffer gains (:data:`PHYSICS_RATE_GAINS`).
    """

    hinge_kp: float = 300.0
    hinge_kd: float = 30.0
    leg_kp: float = 3000.0
    leg_kd: float = 300.0
    rate: str = "control"

    def __post_init__(self) -> None:
        if self.rate not in ("control", "physics"):
            raise ValueError(
                f"TrackingGains.rate must be 'control' or 'physics', got {self.rate!r}"
            )

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(kp, kd) per actuator, in ``U_NAMES`` order."""
        kp = np.array([self.leg_kp if f else self.hinge_kp for f in U_IS_FORCE])
        kd = np.array([self.leg_kd if f else self.hinge_kd for f in U_IS_FORCE])
        return kp, kd


def pd_effort(
    feedforward: np.ndarray,
    q_target: np.ndarray,
    dq_target: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
) -> np.ndarray:
    """``u = u_ff + kp (q* - q) + kd (dq* - dq)`` on the five joint coordinates (SI units).

    ``q``/``dq`` are the joint coordinates (``JOINT_DOFS`` of the model); the
    result is in ``U_NAMES`` order and not yet clipped to the effort bounds.
    """
    return feedforward + kp * (q_target - q) + kd * (dq_target - dq)


#: Stiff gains for a loop at the physics rate: ``trajopt check``'s default.
PHYSICS_RATE_GAINS = TrackingGains(3000.0, 100.0, 30000.0, 1000.0, rate="physics")
