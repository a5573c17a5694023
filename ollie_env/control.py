"""Joint-space PD control around a reference, shared by the replay and the environment."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import U_IS_FORCE


@dataclass(frozen=True)
class TrackingGains:
    """PD gains on the joint coordinates: hinges [N*m/rad, N*m*s/rad], legs [N/m, N*s/m]."""

    hinge_kp: float = 300.0
    hinge_kd: float = 30.0
    leg_kp: float = 3000.0
    leg_kd: float = 300.0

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
