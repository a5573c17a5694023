"""The physical model of the skater and skateboard: one source of truth.

Every number of the model lives in :class:`SkaterParams`. Quantities that follow
from others (inertias, body weight, total mass) are properties, never stored
defaults, so they cannot go stale when a primary quantity is overridden.

Conventions: SI units, world frame with x forward (direction of travel) and
y up, angles in radians, counter-clockwise positive.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

#: Generalised coordinates (paper eq. 1). Board pose, pelvis pose, torso angle
#: relative to the pelvis line, back hip angle, back leg extension, front hip
#: angle, front leg extension.
Q_NAMES: tuple[str, ...] = (
    "x_s",
    "y_s",
    "th_s",
    "x_p",
    "y_p",
    "th_p",
    "th_t",
    "th_b",
    "r_b",
    "th_f",
    "r_f",
)
NQ = len(Q_NAMES)
#: Indices of the board coordinates and of the rider coordinates in ``q``.
BOARD_DOFS = (0, 1, 2)
RIDER_DOFS = tuple(range(3, NQ))
#: Rider joint coordinates (what a joint-space controller acts on).
JOINT_DOFS = (6, 7, 8, 9, 10)

#: Actuator efforts: torso-pelvis torque, back hip torque, back leg force,
#: front hip torque, front leg force. Units N*m and N.
U_NAMES: tuple[str, ...] = ("tau_t", "tau_b", "F_b", "tau_f", "F_f")
NU = len(U_NAMES)
#: The coordinate each actuator drives (index into ``q``).
U_DOF: tuple[int, ...] = (6, 7, 8, 9, 10)
#: Which actuators are prismatic forces (the others are hinge torques).
U_IS_FORCE: tuple[bool, ...] = (False, False, True, False, True)
#: The prismatic legs (back, front): their extensions' rows of ``q`` and their
#: forces' rows of ``u``.
LEG_EXTENSIONS: tuple[int, ...] = (Q_NAMES.index("r_b"), Q_NAMES.index("r_f"))
LEG_FORCES: tuple[int, ...] = (U_NAMES.index("F_b"), U_NAMES.index("F_f"))

#: Rigid bodies, in the order used by reference files.
BODY_NAMES: tuple[str, ...] = (
    "board",
    "torso",
    "pelvis",
    "back_upper_leg",
    "back_lower_leg",
    "front_upper_leg",
    "front_lower_leg",
)

#: Points of the board that touch the ground, and the feet that touch the deck.
GROUND_POINTS: tuple[str, ...] = ("back_wheel", "front_wheel", "tail", "nose")
FEET: tuple[str, ...] = ("back_foot", "front_foot")


#: SkaterParams fields that may be zero (the others must be positive)
ZERO_ALLOWED = ("tail_restitution", "truck_mass", "wheel_stiffness", "wheel_damping")
#: the value of each parameter added after the first references were written,
#: in a stored mapping that lacks it (``SkaterParams.from_dict``): before it
#: existed, every file had it at this value (the wheels were rigid until
#: their springs became the default, 2026-12-24)
ABSENT_PARAMS = {"truck_mass": 0.0, "wheel_stiffness": 0.0, "wheel_damping": 0.0}


def wheel_spring_force(params: SkaterParams, depth, rate):
    """Ground force [N] on a compliant wheel, pushing it up (Hunt-Crossley).

    ``depth`` [m] is how far the wheel's contact point is below the ground,
    ``rate`` [m/s] how fast that grows. The force is ``k depth (1 + d rate)``:
    zero at first touch, so a landing has no force jump, and it loses energy
    in proportion to the depth. Valid for ``depth >= 0`` (the caller keeps a
    separating wheel's force non-negative). Plain arithmetic, so the
    simulator (floats) and the optimiser (CasADi symbols) share this one law.
    """
    return params.wheel_stiffness * depth * (1 + params.wheel_damping * rate)


def mean_wheel_spring_force(params: SkaterParams, depth, depth_next, rate):
    """The spring force [N] over a step whose depth goes from ``depth`` to
    ``depth_next`` [m] at ``rate`` [m/s], (depth_next - depth) / dt: the mean
    of the law at the step's two ends (the trapezoidal rule). It is the force
    of the optimiser's step and what ``trajopt audit`` checks a file's
    forces against."""
    return (
        wheel_spring_force(params, depth, rate) + wheel_spring_force(params, depth_next, rate)
    ) / 2


#: [m] keeps the path mean's depth defined (0/0) where a wheel touches the ground
#: at both ends of a step with no depth; it shifts a resting wheel's force by 1e-4
PATH_DEPTH_EPS = 1e-6


def path_mean_wheel_spring_force(params: SkaterParams, depth, depth_next, above, above_next, dt):
    """The spring force [N] over a step, averaged along the wheel's path.

    The wheel's height above the ground is taken to move in a straight line
    over the step from ``above - depth`` to ``above_next - depth_next`` [m]
    (each node has a ``depth`` below the ground or a height ``above`` it, the
    other 0; ``dt`` [s] is the step). The spring pushes only over the part of
    the step the wheel spends below the ground, at the path's constant rate:
    the mean depth is ``(d0 + d1)^2 / (2 (d0 + d1 + a0 + a1))``, which is
    ``(d0 + d1) / 2`` when the wheel is down at both ends and, for a wheel that
    touches inside the step, its final depth times half the share of the step
    it spends down. The mean of the law at the two ends
    (:func:`mean_wheel_spring_force`) counts the whole step from the touch,
    at the depth's rate rather than the wheel's speed. Plain arithmetic, for
    floats and CasADi symbols alike.
    """
    total = depth + depth_next
    mean_depth = total * total / (2 * (total + above + above_next) + PATH_DEPTH_EPS)
    rate = (depth_next - above_next - depth + above) / dt
    return params.wheel_stiffness * mean_depth * (1 + params.wheel_damping * rate)


def path_mean_wheel_spring_force_from_heights(params: SkaterParams, height, height_next, dt):
    """:func:`path_mean_wheel_spring_force` from the wheel's signed heights over the
    ground [m] at the step's two ends (negative: its depth), as a file stores them."""
    return path_mean_wheel_spring_force(
        params,
        np.maximum(-height, 0.0),
        np.maximum(-height_next, 0.0),
        np.maximum(height, 0.0),
        np.maximum(height_next, 0.0),
        dt,
    )


@dataclass(frozen=True)
class SkaterParams:
    """Primary physical quantities of the skateboard and rider (SI units).

    Board: a rigid deck of zero thickness with massless wheels. The deck runs
    from the tail (``-deck_length/2`` along the deck) to the nose
    (``+deck_length/2``); the wheels' ground-contact points sit at
    ``+-wheelbase/2`` along the deck and ``ground_clearance`` below the deck line.

    Rider: an open chain. The torso hinges at the pelvis centre; the hips are
    at the two ends of the pelvis; each leg is an upper link and a lower link
    that slides along the upper link's axis, with extension ``r`` in
    ``[0, leg_extension_max]``. The foot is the far end of the lower link.
    Every link is a slender rod: inertia ``m l^2 / 12`` about its centre.
    """

    # --- skateboard ---
    deck_mass: float = 2.0  # kg
    deck_length: float = 0.80  # m
    wheelbase: float = 0.45  # m
    ground_clearance: float = 0.09  # m, wheel contact point below the deck line
    tail_restitution: float = 0.6  # maple on concrete
    #: each truck with its wheels, a point mass on the deck line at its wheel's
    #: station [kg]; 0: the paper's board, the deck carries all the mass
    truck_mass: float = 0.0
    #: vertical stiffness of each wheel's contact with the ground [N/m]
    #: (urethane, bushings and deck flex lumped); 0: rigid wheels, the paper's
    wheel_stiffness: float = 1e5
    #: Hunt-Crossley damping of that contact [s/m]: the force is
    #: ``k d (1 + wheel_damping * rate)``, d the penetration [m], rate its rate [m/s]
    wheel_damping: float = 0.5
    # --- rider ---
    torso_mass: float = 36.5  # kg
    torso_length: float = 0.80  # m
    pelvis_mass: float = 7.3  # kg
    pelvis_length: float = 0.40  # m
    upper_leg_mass: float = 7.3  # kg, each leg
    upper_leg_length: float = 0.45  # m
    lower_leg_mass: float = 7.3  # kg, each leg
    lower_leg_length: float = 0.45  # m
    leg_extension_max: float = 0.45  # m, prismatic travel (min is 0)
    foot_friction: float = 0.78  # rubber sole on grip tape
    # --- actuation bounds, in body weights (BW) and BW*m ---
    leg_force_max_bw: float = 3.0
    torque_max_bwm: float = 1.0
    # --- environment ---
    gravity: float = 9.81  # m/s^2

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise TypeError(f"SkaterParams.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"SkaterParams.{f.name} must be finite, got {value}")
            if value <= 0 and f.name not in ZERO_ALLOWED:
                raise ValueError(f"SkaterParams.{f.name} must be positive, got {value}")
            if value < 0:
                raise ValueError(f"SkaterParams.{f.name} must not be negative, got {value}")
        if not 0.0 <= self.tail_restitution <= 1.0:
            raise ValueError(
                f"SkaterParams.tail_restitution must lie in [0, 1], got {self.tail_restitution}"
            )
        if self.wheelbase >= self.deck_length:
            raise ValueError(
                f"SkaterParams.wheelbase ({self.wheelbase}) must be shorter than "
                f"deck_length ({self.deck_length})"
            )

    # --- derived quantities (never stored) ---
    @property
    def compliant_wheels(self) -> bool:
        """Whether the wheels meet the ground through a spring (else rigidly)."""
        return self.wheel_stiffness > 0

    @property
    def rider_mass(self) -> float:
        """Rider mass [kg] (the board excluded)."""
        return self.torso_mass + self.pelvis_mass + 2 * (self.upper_leg_mass + self.lower_leg_mass)

    @property
    def total_mass(self) -> float:
        """Rider plus board [kg]."""
        return self.rider_mass + self.board_mass

    @property
    def body_weight(self) -> float:
        """BW: rider mass times gravity [N]. Forces are reported in BW."""
        return self.rider_mass * self.gravity

    @property
    def board_mass(self) -> float:
        """The board: deck plus two trucks with their wheels [kg]."""
        return self.deck_mass + 2 * self.truck_mass

    @property
    def deck_inertia(self) -> float:
        """The deck's own inertia about its centre [kg m^2] (thin rod)."""
        return self.deck_mass * self.deck_length**2 / 12.0

    @property
    def board_inertia(self) -> float:
        """The board's inertia about the deck centre [kg m^2]: the deck a thin
        rod, each truck a point mass at half the wheelbase."""
        return self.deck_inertia + 2 * self.truck_mass * (0.5 * self.wheelbase) ** 2

    @property
    def leg_force_max(self) -> float:
        """Prismatic actuator bound [N]."""
        return self.leg_force_max_bw * self.body_weight

    @property
    def torque_max(self) -> float:
        """Hinge torque bound [N*m]."""
        return self.torque_max_bwm * self.body_weight

    def effort_bounds(self) -> tuple[list[float], list[float]]:
        """Lower and upper bounds of ``u`` in SI units, in ``U_NAMES`` order."""
        hi = [self.leg_force_max if is_f else self.torque_max for is_f in U_IS_FORCE]
        return [-v for v in hi], hi

    def body_masses(self) -> list[float]:
        """Masses [kg] in ``BODY_NAMES`` order."""
        return [
            self.board_mass,
            self.torso_mass,
            self.pelvis_mass,
            self.upper_leg_mass,
            self.lower_leg_mass,
            self.upper_leg_mass,
            self.lower_leg_mass,
        ]

    def body_lengths(self) -> list[float]:
        """Lengths [m] in ``BODY_NAMES`` order."""
        return [
            self.deck_length,
            self.torso_length,
            self.pelvis_length,
            self.upper_leg_length,
            self.lower_leg_length,
            self.upper_leg_length,
            self.lower_leg_length,
        ]

    def body_inertias(self) -> list[float]:
        """Inertias about each body's centre [kg m^2]: the board's
        (:attr:`board_inertia`), then the rider's links as slender rods."""
        rods = zip(self.body_masses()[1:], self.body_lengths()[1:])
        return [self.board_inertia] + [m * length**2 / 12.0 for m, length in rods]

    # --- construction helpers ---
    def replace(self, **changes: Any) -> SkaterParams:
        """A copy with some fields changed (validated like a new instance)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> SkaterParams:
        """Build from a stored mapping (a reference's ``meta.params``); unknown
        keys are an error naming the key. A key the mapping lacks takes the
        value it had before the key existed (:data:`ABSENT_PARAMS`), not
        today's default: a file written before the wheels had springs has
        rigid wheels."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise KeyError(f"unknown SkaterParams key(s): {', '.join(unknown)}")
        return cls(**{k: float(v) for k, v in {**ABSENT_PARAMS, **values}.items()})

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))
