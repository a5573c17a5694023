"""Joint-space PD control around a reference, shared by the replay and the environment."""

from __future__ import annotations

from collections.abc import Mapping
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


def pd_reach(
    pd_range: str | Mapping[str, float] | None,
    kp: np.ndarray,
    effort_high: np.ndarray,
    default: tuple[float, float],
) -> np.ndarray:
    """How far an action of +-1 moves each PD target, in ``U_NAMES`` order [rad, m].

    ``pd_range`` is ``None`` (``default``, a (hinge rad, leg m) pair), a mapping
    with the keys ``"hinge"`` [rad] and/or ``"leg"`` [m] (the rest from
    ``default``), or ``"effort"``: ``effort_high / kp`` per actuator, so that at
    zero tracking error the action alone spans each actuator's effort bounds.
    Without feedforward that is the reach a PD-only policy needs to hold the
    rider's weight and push the ollie at all (see ``docs/training.md``).
    """
    if pd_range is None:
        hinge, leg = default
    elif isinstance(pd_range, str):
        if pd_range != "effort":
            raise ValueError(f"pd_range must be 'effort', a mapping or None, got {pd_range!r}")
        return np.asarray(effort_high, dtype=float) / np.asarray(kp, dtype=float)
    elif isinstance(pd_range, Mapping):
        unknown = set(pd_range) - {"hinge", "leg"}
        if unknown:
            raise ValueError(f"pd_range keys are 'hinge' and 'leg', got {sorted(unknown)}")
        hinge, leg = (float(pd_range.get(k, d)) for k, d in zip(("hinge", "leg"), default))
    else:
        raise TypeError(f"pd_range must be 'effort', a mapping or None, got {pd_range!r}")
    for name, value in (("hinge", hinge), ("leg", leg)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"pd_range[{name!r}] must be a positive number, got {value!r}")
    return np.array([leg if f else hinge for f in U_IS_FORCE])
