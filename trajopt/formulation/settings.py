"""Problem settings: every number of the transcription and of each manoeuvre.

A manoeuvre is data: ``MANOEUVRE_DEFAULTS``
(:mod:`trajopt.formulation.manoeuvre_defaults`) lists what differs from the
base :class:`ProblemSettings` for SO, RO, OD and OU. Users change any value
with ``--set key=value`` or a TOML/YAML config file; model parameters
(:class:`ollie_env.model.SkaterParams`) are set the same way, through the same
key namespace, so ``--set step_height=0.25 --set rider_mass=60`` works.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ollie_env.ground import Ground
from ollie_env.model import NQ, SkaterParams
from ollie_env.reference import MANOEUVRES
from trajopt.formulation.design import parse_design
from trajopt.formulation.manoeuvre_defaults import MANOEUVRE_DEFAULTS

NODES_MAX = 2000  # the most nodes a problem may have
LINEAR_DOFS = (0, 1, 3, 4, 8, 10)  # coordinates in metres (the rest in radians)
IMPACT_MAPS = ("system", "board", "paper")
#: earlier names of the impact maps, still accepted
IMPACT_ALIASES = {"consistent": "board"}
#: what a solve minimises: the paper's effort, or minus the ollie's height
OBJECTIVES = ("effort", "height")
POSITION_RULES = ("euler", "trapezoid")
#: where a node's equations of motion are evaluated (ProblemSettings.eom_point)
EOM_POINTS = ("start", "midpoint")
#: settings that must be positive numbers
POSITIVE_SETTINGS = ("master_step", "step_factor_min", "speed_max", "spin_max")
POSITIVE_SETTINGS += ("contact_force_max_bw", "feet_final", "foot_touch_load")
#: how a step's compliant-wheel force is averaged (ProblemSettings.wheel_step_law)
WHEEL_STEP_LAWS = ("ends", "path")
#: how a contact schedule is read off a guess (trajopt.formulation.schedule)
SCHEDULE_READINGS = ("gaps", "wheel loads", "loads")


@dataclass(frozen=True)
class ProblemSettings:
    """Transcription and task settings (SI units; node indices start at 0)."""

    manoeuvre: str = "SO"
    nodes: int = 60
    master_step: float = 0.01  # s
    step_factor_min: float = 0.8
    step_factor_max: float = 1.2
    alpha: float = 1000.0  # weight of the complementarity penalty J_P
    ground_penalty_gain: float = 100.0  # extra weight on wheel-ground products
    impact: str = "system"  # tail impact map: "system", "board" or "paper"
    pop_node: int | None = 20  # tail strikes between this node and the next
    peak_node: int | None = 33  # node where both wheels must clear min_wheel_height
    #: nodes after peak_node at which the initial guess's sketch peaks (the ladder's
    #: shifts add to it); the problem is unchanged (docs/formulation.md, "OD's sketch peak")
    sketch_peak_shift: int = 0
    #: the sketch lands no sooner than wheel_descent_max allows (False: at 2 peak - pop)
    sketch_lands_in_time: bool = False
    min_wheel_height: float | None = 0.5  # m above the ground beneath each wheel
    step_height: float = 0.0  # m; 0 means flat ground
    step_down: bool = True  # True: high ground before the edge (ollie down)
    step_edge_x: float = 1.2  # m
    #: least distance [m] of the deck's ends and the wheels' lowest points from the
    #: step's corner, at every node and every step's chord midpoint (None: no bound)
    step_corner_clearance: float | None = None
    start_back_wheel_x: float = 0.0  # m
    initial_speed_max: float = 0.0  # m/s; 0: start at rest
    final_back_wheel_x_min: float | None = None  # m
    back_foot_start: float = -0.33  # m along the deck, at the first node
    front_foot_start: float = 0.05  # m along the deck
    feet_final: float = 0.225  # m, |along-deck| position of both feet at the end
    final_upright_tolerance_deg: float = 15.0  # torso from vertical at the end
    speed_max: float = 8.0  # m/s, bound on linear velocities
    spin_max: float = 40.0  # rad/s, bound on angular velocities
    contact_force_max_bw: float = 10.0  # bound on every contact force, BW
    #: most power one leg's prismatic actuator delivers or absorbs [W] (None: no
    #: limit); countermovement jumps peak near 25 W/kg of body mass per leg
    leg_power_max: float | None = None
    #: fastest change of one leg's force [N/s], rising or falling (None: no
    #: limit): the rate of force development of a person's leg
    leg_force_rate_max: float | None = None
    #: fastest extension or retraction of a prismatic leg [m/s] (None: speed_max)
    leg_extension_rate_max: float | None = None
    #: how a step moves the positions: "euler" (semi-implicit, with the
    #: step's end velocity) or "trapezoid" (the mean of its two ends: exact
    #: for the constant acceleration a node's forces give; the default: Euler
    #: lets a fast leg pass its hard stop within a step, docs/physical_fidelity.md)
    position_rule: str = "trapezoid"
    #: where a node's equations of motion hold over its step: at its "start"
    #: (the node's own configuration and velocity, first order) or at its
    #: "midpoint" (the means of the step's two ends: with the trapezoidal
    #: positions, the implicit midpoint rule, second order, the default;
    #: docs/physical_fidelity.md). The paper's impact map needs "start"
    eom_point: str = "midpoint"
    #: a compliant wheel's step force: the law's mean at the step's "ends" or along its "path"
    wheel_step_law: str = "ends"
    #: keep each step's whole path of the legs' extensions inside their hard
    #: stops, not only its ends (trapezoidal rule: a Bernstein bound on the
    #: step's parabola; trajopt.formulation.limits.add_stop_path)
    stop_path: bool = True
    #: weight of J_C, the contact forces' squares integrated over time [BW^2 s]
    contact_force_weight: float = 0.0
    #: weight of J_R, the efforts' rates squared over time [per BW^2/s]
    effort_rate_weight: float = 1e-5
    #: weight of J_C's wheel part alone [per BW^2 s]: a landing cost that
    #: leaves the feet's load on the deck free
    wheel_force_weight: float = 0.0
    #: fastest descent [m/s] of either wheel over a step, world frame (None:
    #: speed_max); free fall from 0.5 m reaches 3.1 m/s
    wheel_descent_max: float | None = 4.0
    #: least rise [m] of the rider's centre of mass at peak_node above its
    #: height at the first node (None: no bound): a rider who jumps, and whose
    #: flight gives the board the time to fall
    rider_rise_min: float | None = None
    #: fastest slip [m/s] of a foot that carries load (None: no limit); a
    #: skater's front foot drags up the grip tape at about 1 m/s
    loaded_slip_max: float | None = 2.0
    #: a tighter limit [m/s] on that slip from peak_node on (at every node without one)
    landing_slip_max: float | None = 1.0
    #: fastest approach [m/s] of a foot to the deck, along the deck's normal
    #: (None: speed_max): a foot set down rather than stamped; with
    #: foot_approach_time [s] it may add its gap over that time (it slows as it nears)
    foot_approach_max: float | None = None
    foot_approach_time: float | None = None
    #: nodes before pop_node whose back-wheel force the scheduled stages fix at zero,
    #: under every schedule reading (0: closed where the guess has it on the ground): the
    #: spinning board lifts the unloaded wheel, which a closed schedule makes ring
    back_wheel_open_before_pop: int = 0
    #: nodes either side of pop_node ([pop_node - n, pop_node + n)) whose front-foot force
    #: the scheduled stages fix at zero, under every schedule reading (0: the foot follows
    #: the reading): a strike of the board and tail alone, no foot resting through it
    front_foot_open_at_pop: int = 0
    #: least load [N] a foot must carry over the step into the tail strike to
    #: take part in its impact (None: any foot closed at the strike does); a
    #: foot resting on the deck with less must leave it on its own
    impact_foot_preload: float | None = None
    #: a foot that carries less than ``foot_touch_load`` [N] over a step is at
    #: least this far [m] off the deck at its end (None: a foot may graze the
    #: deck with no load, a contact no simulator resolves the same way)
    foot_clearance: float | None = None
    foot_touch_load: float = 60.0
    #: least distance [m] of each foot's centre of pressure from the deck's end on its side: a
    #: foot on the very end has half its sole over the edge, and slides off at the first drift
    foot_end_margin: float = 0.03
    #: a solved solve is solved again from its solution with ``foot_clearance``
    #: set to this [m] (None: one pass); the second pass is the one returned
    #: when it solves (trajopt.outputs.two_pass; the CLI, studies and benchmarks)
    polish_foot_clearance: float | None = 0.005
    #: the schedule reading the second pass tries first; the others follow in
    #: SCHEDULE_READINGS' order ("loads": the feet closed only where the first
    #: pass loads them with foot_touch_load, so the rest must clear the deck)
    polish_first_reading: str = "loads"
    #: the second pass starts with the smooth-friction stages; False: with the exact-friction
    #: stage, from the first pass's solution (complementary already), IPOPT warm-started
    polish_smooth: bool = True
    #: the smooth-friction stages keep the tail strike's contact modes (its complementarity
    #: penalty); False: left free (True is faster, tracked less often: docs/benchmarks.md)
    smooth_impact_modes: bool = False
    #: should no unscheduled stage converge, solve the scheduled problem again under the
    #: contacts of the best complementary, feasible iterate they passed, kept if its objective
    #: is lower (OD's and OU's default: physical_fidelity.md, "Harvesting on the defaults of
    #: 2026-12-25")
    polish_harvest: bool = False
    #: weight of J_S, each wheel's and foot's load times its normal velocity squared at the
    #: end of the load's step, over time [per BW (m/s)^2 s]: under the trapezoid rule a
    #: closed contact can ring (gap 0, its normal velocity flipping node to node)
    contact_rest_weight: float = 100.0
    #: weight of J_S's graze term: a wheel or foot at a closed gap that ends its step moving
    #: into its surface, loaded or not, its speed squared over time [per (m/s)^2 s]: an
    #: unloaded wheel grazing the ground rings where the load term does not see it
    graze_weight: float = 0.0
    #: the gap [m] over which the graze term's weight, exp(-gap / graze_reach), falls off
    graze_reach: float = 0.001
    #: "effort": the paper's J_F + J_tau with min_wheel_height a constraint;
    #: "height": maximise the lower wheel's height at peak_node [m], the effort
    #: terms weighted by height_effort_weight (Heinen et al. 2024)
    objective: str = "effort"
    #: weight of J_F + J_tau + J_C + J_R under the height objective [m per BW^2 s]
    height_effort_weight: float = 0.05
    #: board geometry the optimiser chooses, comma-separated keys of
    #: trajopt.formulation.design.DESIGN_BOUNDS ("": the board is given)
    design: str = ""

    def __post_init__(self) -> None:
        if self.manoeuvre not in MANOEUVRES:
            raise ValueError(f"manoeuvre must be one of {MANOEUVRES}, got {self.manoeuvre!r}")
        if self.impact in IMPACT_ALIASES:
            object.__setattr__(self, "impact", IMPACT_ALIASES[self.impact])
        for name, allowed in (
            ("impact", IMPACT_MAPS),
            ("position_rule", POSITION_RULES),
            ("eom_point", EOM_POINTS),
            ("wheel_step_law", WHEEL_STEP_LAWS),
            ("objective", OBJECTIVES),
            ("polish_first_reading", SCHEDULE_READINGS),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        if self.eom_point == "midpoint" and self.impact == "paper":
            # the paper's map acts after the step, so no step starts after the impact
            raise ValueError("eom_point=midpoint needs the system or board impact map")
        if self.objective == "height" and self.peak_node is None:
            raise ValueError("the height objective needs a peak_node (OD has none)")
        parse_design(self.design)  # a key that is not board geometry is an error
        if not 10 <= self.nodes <= NODES_MAX:
            raise ValueError(f"nodes must lie in [10, {NODES_MAX}], got {self.nodes}")
        if not 0 < self.master_step <= 0.05:
            raise ValueError(f"master_step must lie in (0, 0.05] s, got {self.master_step}")
        if not self.step_factor_max <= 3.0:
            raise ValueError(f"step_factor_max must be at most 3, got {self.step_factor_max}")
        for name in POSITIVE_SETTINGS:
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        for name, unit in (
            ("leg_power_max", "W"),
            ("leg_extension_rate_max", "m/s"),
            ("leg_force_rate_max", "N/s"),
            ("wheel_descent_max", "m/s"),
            ("rider_rise_min", "m"),
            ("loaded_slip_max", "m/s"),
            ("landing_slip_max", "m/s"),
            ("foot_approach_max", "m/s"),
            ("foot_approach_time", "s"),
            ("impact_foot_preload", "N"),
            ("foot_clearance", "m"),
            ("polish_foot_clearance", "m"),
        ):  # optional limits: None, or a positive number
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"{name} must be positive [{unit}], got {value}")
        if self.foot_approach_time is not None and self.foot_approach_max is None:
            raise ValueError("foot_approach_time needs foot_approach_max (a foot's arrival speed)")
        if not (math.isfinite(self.foot_end_margin) and self.foot_end_margin >= 0):
            raise ValueError(
                f"foot_end_margin must be a distance >= 0 [m], got {self.foot_end_margin}"
            )
        if not (math.isfinite(self.graze_reach) and self.graze_reach > 0):
            raise ValueError(f"graze_reach must be a positive distance [m], got {self.graze_reach}")
        if not self.step_factor_min <= self.step_factor_max:
            raise ValueError("step_factor_min must not exceed step_factor_max")
        for name in (
            "alpha",
            "ground_penalty_gain",
            "step_height",
            "initial_speed_max",
            "contact_force_weight",
            "wheel_force_weight",
            "effort_rate_weight",
            "contact_rest_weight",
            "graze_weight",
            "height_effort_weight",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)}")
        open_nodes = self.back_wheel_open_before_pop
        if open_nodes < 0:
            raise ValueError(f"back_wheel_open_before_pop must be >= 0 nodes, got {open_nodes}")
        if self.pop_node is not None and open_nodes >= self.pop_node:
            raise ValueError(
                f"back_wheel_open_before_pop ({open_nodes}) must be less than pop_node "
                f"({self.pop_node}); without a pop_node it has no effect"
            )
        open_front = self.front_foot_open_at_pop
        if open_front < 0:
            raise ValueError(f"front_foot_open_at_pop must be >= 0 nodes, got {open_front}")
        if self.pop_node is not None and not open_front <= min(
            self.pop_node, self.nodes - self.pop_node
        ):
            raise ValueError(
                f"front_foot_open_at_pop ({open_front}) must leave the window [pop_node - n, "
                f"pop_node + n) inside the {self.nodes} nodes (pop_node {self.pop_node})"
            )
        for name in ("pop_node", "peak_node"):
            node = getattr(self, name)
            if node is not None and not 1 <= node <= self.nodes - 3:
                raise ValueError(f"{name} must lie in [1, {self.nodes - 3}], got {node}")
        if not 0 < self.final_upright_tolerance_deg <= 90:
            raise ValueError(
                "final_upright_tolerance_deg must lie in (0, 90], got "
                f"{self.final_upright_tolerance_deg}"
            )
        if self.min_wheel_height is not None and not 0 <= self.min_wheel_height <= 3:
            raise ValueError(f"min_wheel_height must lie in [0, 3] m, got {self.min_wheel_height}")
        if self.sketch_peak_shift and self.pop_node is None:
            raise ValueError("sketch_peak_shift needs a pop_node (a sketch with a peak)")
        corner = self.step_corner_clearance
        if corner is not None and not (self.has_step and self.pop_node is not None and corner > 0):
            raise ValueError(
                f"step_corner_clearance must be > 0 m, on a step, with a pop_node; got {corner}"
            )
        for name in ("min_wheel_height", "rider_rise_min"):
            if getattr(self, name) is not None and self.peak_node is None:
                raise ValueError(f"{name} needs a peak_node")
        if not -0.4 <= self.back_foot_start <= 0.0:
            raise ValueError("back_foot_start must lie on the rear half of the deck [-0.4, 0]")
        if not 0.0 <= self.front_foot_start <= 0.4:
            raise ValueError("front_foot_start must lie on the front half of the deck [0, 0.4]")

    @property
    def has_step(self) -> bool:
        return self.step_height > 0

    @property
    def rolling(self) -> bool:
        return self.initial_speed_max > 0

    def velocity_bounds(self) -> np.ndarray:
        """Bound on each generalised velocity [m/s, rad/s]: ``speed_max`` on the
        coordinates in metres, ``spin_max`` on the angles, and the legs'
        extension rate where ``leg_extension_rate_max`` is set."""
        v_hi = np.array([self.speed_max if i in LINEAR_DOFS else self.spin_max for i in range(NQ)])
        if self.leg_extension_rate_max is not None:
            v_hi[[8, 10]] = np.minimum(v_hi[[8, 10]], self.leg_extension_rate_max)
        return v_hi

    def ground_levels(self) -> tuple[float, float]:
        """Ground height before and after the step edge [m]."""
        return Ground.from_settings(self.to_dict()).levels()

    def replace(self, **changes: Any) -> ProblemSettings:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _parse_value(key: str, text: Any, kind: Any) -> Any:
    """Convert a ``--set`` string to the field's type, with a message naming the key."""
    if not isinstance(text, str):
        return text
    raw = text.strip()
    optional = "None" in str(kind)
    if optional and raw.lower() in ("none", "null", "off"):
        return None
    try:
        if "bool" in str(kind):
            if raw.lower() in ("1", "true", "yes", "on"):
                return True
            if raw.lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError(raw)
        if "int" in str(kind):
            return int(raw)
        if "float" in str(kind):
            value = float(raw)
            if not math.isfinite(value):
                raise ValueError(raw)
            return value
        return raw
    except ValueError:
        raise ValueError(f"{key}: cannot read {text!r} as {kind}") from None


def parse_overrides(items: list[str]) -> dict[str, str]:
    """``["key=value", ...]`` (the CLI's ``--set``) as a dict of strings."""
    out = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"--set expects key=value, got {item!r}")
        key, value = item.split("=", 1)
        out[key.strip()] = value.strip()
    return out


def build_settings(
    manoeuvre: str, overrides: Mapping[str, Any] | None = None
) -> tuple[SkaterParams, ProblemSettings]:
    """Model parameters and problem settings for a manoeuvre plus user overrides.

    ``rider_mass`` is accepted as a key: it scales every rider link's mass so
    the total becomes that value. Unknown keys and invalid values raise
    ``ValueError``/``KeyError`` naming the key.
    """
    manoeuvre = manoeuvre.upper()
    if manoeuvre not in MANOEUVRES:
        raise ValueError(f"unknown manoeuvre {manoeuvre!r}; choose one of {', '.join(MANOEUVRES)}")
    overrides = dict(overrides or {})
    model_types = {f.name: f.type for f in fields(SkaterParams)}
    problem_types = {f.name: f.type for f in fields(ProblemSettings)}
    model_kw: dict[str, Any] = {}
    problem_kw: dict[str, Any] = dict(MANOEUVRE_DEFAULTS[manoeuvre])
    problem_kw["manoeuvre"] = manoeuvre
    rider_mass = None
    for key, value in overrides.items():
        if key == "rider_mass":
            rider_mass = _parse_value(key, value, "float")
        elif key in model_types:
            model_kw[key] = _parse_value(key, value, "float")
        elif key in problem_types and key != "manoeuvre":
            problem_kw[key] = _parse_value(key, value, problem_types[key])
        else:
            known = sorted(set(model_types) | set(problem_types) | {"rider_mass"})
            raise KeyError(f"unknown setting {key!r}; known settings: {', '.join(known)}")
    if problem_kw.get("impact") == "paper" and "eom_point" not in overrides:
        # the paper's map acts after the step, so its steps hold at their start
        problem_kw["eom_point"] = "start"
    try:
        params = SkaterParams(**model_kw)
        if rider_mass is not None:
            if rider_mass <= 0:
                raise ValueError(f"rider_mass must be positive, got {rider_mass}")
            params = scale_rider_mass(params, rider_mass)
        settings = ProblemSettings(**problem_kw)
    except TypeError as exc:
        raise ValueError(str(exc)) from None
    check_course(params, settings)
    return params, settings


def estimated_memory_gb(s: ProblemSettings) -> float:
    """Rough peak memory of a solve [GB]: building the NLP takes about 1.2 MB a
    node (measured at 60 and 180 nodes); IPOPT and MUMPS about as much again."""
    return 0.15 + 0.003 * s.nodes


def scale_rider_mass(params: SkaterParams, rider_mass: float) -> SkaterParams:
    """Scale every rider link's mass so the rider weighs ``rider_mass`` [kg]."""
    k = rider_mass / params.rider_mass
    return params.replace(
        torso_mass=params.torso_mass * k,
        pelvis_mass=params.pelvis_mass * k,
        upper_leg_mass=params.upper_leg_mass * k,
        lower_leg_mass=params.lower_leg_mass * k,
    )


def check_course(params: SkaterParams, s: ProblemSettings) -> None:
    """Reject geometry that cannot make sense (step edge outside the course, ...)."""
    half = params.deck_length / 2
    start_centre = s.start_back_wheel_x + params.wheelbase / 2
    if s.has_step:
        if s.final_back_wheel_x_min is None:
            raise ValueError("a step needs final_back_wheel_x_min (the board must cross the edge)")
        nose_start = start_centre + half
        tail_end = s.final_back_wheel_x_min + params.wheelbase / 2 - half
        if not nose_start < s.step_edge_x < tail_end:
            raise ValueError(
                f"step_edge_x = {s.step_edge_x} m lies outside the course: it must be past "
                f"the nose at the start ({nose_start:.3f} m) and before the tail at the "
                f"end ({tail_end:.3f} m)"
            )
    reach = half - s.foot_end_margin  # farthest a foot's contact point may go from the centre
    for name in ("back_foot_start", "front_foot_start", "feet_final"):
        if abs(getattr(s, name)) > reach:
            raise ValueError(
                f"{name} = {getattr(s, name)} m lies within foot_end_margin "
                f"({s.foot_end_margin} m) of the deck's end: the feet may reach "
                f"+-{reach:.3f} m along the deck"
            )
    if s.final_back_wheel_x_min is not None and s.initial_speed_max == 0:
        if s.final_back_wheel_x_min > s.start_back_wheel_x + 0.5:
            raise ValueError("final_back_wheel_x_min needs initial_speed_max > 0 (a rolling start)")
