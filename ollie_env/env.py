"""``Ollie-v0``: imitation tracking of a reference ollie in the pymunk simulator."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import features as ft
from .control import TrackingGains, pd_reach
from .env_spec import (
    CONTACT_NAMES,
    CONTACT_TOL,
    DEFAULT_REWARD_SCALES,
    DEFAULT_REWARD_WEIGHTS,
    ENV_SIM_CONFIG,
    FALL_TORSO_MARGIN,
    FALL_TORSO_TILT,
    LOOKAHEAD,
    LOST_BOARD_MARGIN,
    OBS_SIZE,
    PD_RANGE_HINGE,
    PD_RANGE_LEG,
    RESET_OPTIONS,
    REWARD_TERMS,
    check_arguments,
    load_reference,
    longest_run,
    merge_weights,
    observation_bounds,
    wrap_angle,
)
from .env_tracking import TrackingTerms
from .ground import Ground
from .metrics import peak_wheel_height
from .model import JOINT_DOFS, NU, SkaterParams
from .reference import ReferenceError, ReferenceMotion
from .sim import OllieSim, SimConfig

__all__ = [
    "CONTACT_NAMES",
    "DEFAULT_REWARD_SCALES",
    "DEFAULT_REWARD_WEIGHTS",
    "ENV_SIM_CONFIG",
    "OBS_SIZE",
    "RESET_OPTIONS",
    "REWARD_TERMS",
    "OllieEnv",
]


class OllieEnv(TrackingTerms, gym.Env):
    """Track a reference ollie with a planar skater on a planar skateboard.

    ## Description
    A DeepMimic-style imitation task. The skater (torso, pelvis, two legs with
    prismatic lower links) stands on a skateboard in a pymunk simulation with
    the optimiser's contact semantics: frictionless, inelastic wheels; an
    elastic tail (restitution 0.6); frictional feet (mu 0.78) free to leave the
    deck and land anywhere on it; the step of OD/OU as real geometry. The agent
    is rewarded for reproducing a reference motion from ``trajopt`` node by
    node: one environment step is one reference step (about 0.01 s).

    ## Action Space
    ``Box(-1, 1, (5,), float32)``, one entry per actuator in ``U_NAMES`` order
    (torso torque, back hip torque, back leg force, front hip torque, front leg
    force).

    - ``action_mode="pd"`` (default): targets for PD controllers on the five
      joint coordinates, as offsets from the reference's joint coordinates at
      the current node (+-1 is +-0.5 rad at the hinges, +-0.1 m at the legs,
      unless ``pd_range`` says otherwise).
      With ``feedforward=True`` (default) the reference's own efforts are
      added, so the zero action replays the reference with PD tracking.
    - ``action_mode="effort"``: efforts directly, +-1 being the model's bounds
      (1 BW*m for torques, 3 BW for leg forces).

    Efforts are clipped to the model's bounds either way.

    ## Observation Space
    ``Box(low, high, (50,), float32)`` with finite bounds (``observation_space``
    holds them; values are clipped to them). Frames: "board-relative" is the
    world-frame difference from the board's centre of mass.

    | index | observation | unit |
    |---|---|---|
    | 0 | board centre height above the ground beneath it | m |
    | 1 | board pitch angle | rad |
    | 2-3 | board velocity (x, y) | m/s |
    | 4 | board angular velocity | rad/s |
    | 5-6 | pelvis position, board-relative | m |
    | 7 | pelvis angle | rad |
    | 8-9 | pelvis velocity, board-relative | m/s |
    | 10 | pelvis angular velocity | rad/s |
    | 11-15 | joint coordinates (torso, back hip, back leg, front hip, front leg) | rad, m |
    | 16-20 | joint rates | rad/s, m/s |
    | 21-24 | feet in the deck frame (back x, y, front x, y) | m |
    | 25 | step edge x minus board x (clipped to +-5; 5 on flat ground) | m |
    | 26 | ground level after the edge minus before | m |
    | 27-31 | contact flags: back wheel, front wheel, tail, back foot, front foot | 0/1 |
    | 32-33 | phase as sin(pi phi), cos(pi phi), phi = node / (N - 1) | - |
    | 34-41 | reference 1 step ahead: joint coordinates (5), its board position (2) | rad, m |
    |       | and board angle (1) minus the board's | |
    | 42-49 | the same, 3 steps ahead | rad, m |

    ## Rewards
    ``r = sum_i w_i exp(-k_i e_i)`` against the reference at the node reached,
    each term in ``info["reward_terms"]``, so ``0 <= r <= 1``:

    | term | e_i | w_i | k_i |
    |---|---|---|---|
    | pose | squared joint-coordinate error, summed [rad^2, m^2] | 0.20 | 2 |
    | velocity | squared joint-rate error, summed | 0.05 | 0.1 |
    | end_effector | squared foot-position error in the deck frame, summed [m^2] | 0.20 | 400 |
    | board | squared board-centre error plus (deck half-length * pitch error)^2 [m^2] | 0.25 | 20 |
    | board_velocity | squared board-velocity error plus (half-length * spin error)^2 | 0.10 | 0.5 |
    | com | squared rider centre-of-mass error [m^2] | 0.10 | 10 |
    | contact | contact flags (wheels, tail, feet) that differ from the reference's | 0.10 | 1 |

    ``reward_weights`` and ``reward_scales`` override entries by name.
    ``landing_bonus`` (default 0) is added once, at the step that reaches the
    reference's last node, when the rider ends as a landed ollie does: both
    wheels down, both feet on the deck, torso upright (the ``landed``,
    ``on_board`` and ``upright`` parts of :mod:`ollie_env.success`); with it
    the return can exceed the number of steps.

    ## Starting State
    The simulator is set to a reference node (every body's position and
    velocity). With ``reference_state_init=True`` (default) the node is drawn
    uniformly from the reference's nodes that leave at least one step;
    otherwise it is the first node. ``init_noise`` [m/s] pushes the rider
    (not the board) horizontally with a Gaussian random velocity of that
    standard deviation. ``obs_noise`` adds Gaussian noise (standard deviation
    in the observation's SI units) to the non-flag entries.

    ## Episode End
    Terminated (``early_termination=True``, default) when the rider falls
    (pelvis more than 0.25 m below the reference's lowest pelvis height above
    the ground, or the torso more than 60 deg from vertical), the rider loses
    the board (both feet more than 10 cm off the deck or past its ends, for 5
    steps longer than the reference's longest such stretch), the board pitches
    past 90 deg, or the simulation stops being finite (always). Truncated at the
    reference's last node, whatever its length (the registration adds no time
    limit; pass ``max_episode_steps`` to ``gym.make`` for a shorter one). After
    the end, ``step()`` raises Gymnasium's ``ResetNeeded`` until ``reset()``.
    At the episode's end ``info["is_success"]``
    says whether the ollie succeeded (see :mod:`ollie_env.success`; meaningful
    for episodes started at the first node) and ``info["ollie"]`` holds its
    parts.

    ## Arguments
    ``gym.make("Ollie-v0", manoeuvre="SO", reference=None, action_mode="pd",
    feedforward=True, reward_weights=None, reward_scales=None,
    reference_state_init=True, early_termination=True, obs_noise=0.0,
    init_noise=0.0, render_mode=None, params=None, gains=None, sim_config=None,
    landing_bonus=0.0, pd_range=None)``

    - ``manoeuvre``: "SO", "RO", "OD" or "OU", the shipped references.
    - ``reference``: path of any reference file; overrides ``manoeuvre``.
    - ``params``: ``SkaterParams`` field overrides for the simulator (for
      domain randomisation); the reference is not re-solved.
    - ``gains``: :class:`~ollie_env.control.TrackingGains` (or a dict of them) of
      the PD mode.
    - ``pd_range``: how far an action of +-1 moves a PD target: ``None``
      (+-0.5 rad, +-0.1 m), ``{"hinge": rad, "leg": m}``, or ``"effort"``
      (effort bound / kp per actuator: the action alone spans the effort
      bounds, which a policy without feedforward needs to bear the rider's
      weight; see :func:`ollie_env.control.pd_reach`).
    - ``sim_config``: :class:`~ollie_env.sim.SimConfig` (physics substeps,
      solver iterations, collision search); default ``ENV_SIM_CONFIG``: 10
      substeps per step of 10 iterations each, a spatial hash of 2 m cells.
    - ``render_mode``: "rgb_array" (frames (H, W, 3) uint8, the reference as a
      faint ghost) or "human" (a matplotlib window).

    ## Version History
    - v0: first version. Its physics (``ENV_SIM_CONFIG``) changed before any
      release: 30, then 20, now 10 solver iterations per substep, and a
      spatial hash instead of Chipmunk's bounding-box tree (for speed; the
      shipped policies were re-evaluated on each). Also before release: no
      registered time limit (an episode plays its reference to the end),
      ``step()`` after the end raises, unknown reset options raise, and the
      simulator's feet and deck ends touch at the model's contact points.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        manoeuvre: str = "SO",
        reference: str | os.PathLike | ReferenceMotion | None = None,
        action_mode: str = "pd",
        feedforward: bool = True,
        reward_weights: Mapping[str, float] | None = None,
        reward_scales: Mapping[str, float] | None = None,
        reference_state_init: bool = True,
        early_termination: bool = True,
        obs_noise: float = 0.0,
        init_noise: float = 0.0,
        render_mode: str | None = None,
        params: Mapping[str, float] | None = None,
        gains: TrackingGains | Mapping[str, float] | None = None,
        sim_config: SimConfig | None = None,
        landing_bonus: float = 0.0,
        pd_range: str | Mapping[str, float] | None = None,
    ):
        self.reference = load_reference(manoeuvre, reference)
        check_arguments(
            action_mode,
            render_mode,
            self.metadata["render_modes"],
            obs_noise=obs_noise,
            init_noise=init_noise,
            landing_bonus=landing_bonus,
        )
        self.init_noise = float(init_noise)
        self.landing_bonus = float(landing_bonus)
        self.action_mode = action_mode
        self.feedforward = bool(feedforward)
        self.reference_state_init = bool(reference_state_init)
        self.early_termination = bool(early_termination)
        self.obs_noise = float(obs_noise)
        self.render_mode = render_mode
        self.reward_weights = merge_weights(
            "reward_weights", DEFAULT_REWARD_WEIGHTS, reward_weights
        )
        self.reward_scales = merge_weights("reward_scales", DEFAULT_REWARD_SCALES, reward_scales)
        self._scales = [self.reward_scales[n] for n in REWARD_TERMS]
        self._weights = [self.reward_weights[n] for n in REWARD_TERMS]
        base = SkaterParams.from_dict(self.reference.meta["params"]).to_dict()
        self.params = SkaterParams.from_dict({**base, **dict(params or {})})
        self.ground = Ground.from_settings(self.reference.meta.get("settings", {}))
        self.sim_config = sim_config or ENV_SIM_CONFIG
        if isinstance(gains, Mapping):
            gains = TrackingGains(**gains)
        gains = gains or TrackingGains()
        if gains.rate != "control":
            raise ValueError("the environment's PD loop runs at the control rate (rate='control')")
        self.kp, self.kd = gains.arrays()
        lo, hi = self.params.effort_bounds()
        self.effort_low, self.effort_high = np.array(lo), np.array(hi)
        default_reach = (PD_RANGE_HINGE, PD_RANGE_LEG)
        self.pd_range = pd_reach(pd_range, self.kp, self.effort_high, default_reach)

        self._prepare_reference()
        self.action_space = spaces.Box(-1.0, 1.0, (NU,), np.float32)
        low, high = observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._noise_mask = np.ones(len(low), bool)
        self._noise_mask[27:34] = False  # contact flags and phase are exact
        self.sim: OllieSim | None = None
        self.node = 0
        self._renderer = None

    # ------------------------------------------------------------ reference
    def _prepare_reference(self) -> None:
        ref, p = self.reference, self.params
        order = [ref.body(name) for name in ft.BODY_NAMES]
        self.ref_pos = ref["body_pos"][:, order]
        self.ref_angle = ref["body_angle"][:, order]
        self.ref_vel = ref["body_vel"][:, order]
        self.ref_omega = ref["body_omega"][:, order]
        joints = list(JOINT_DOFS)
        self.ref_q, self.ref_dq, self.ref_u = ref["q"][:, joints], ref["dq"][:, joints], ref["u"]
        self._feedforward = self.ref_u if self.feedforward else np.zeros_like(self.ref_u)
        self.ref_feet = ft.feet_deck(p, self.ref_pos, self.ref_angle)
        self._com_weights = ft.rider_com_weights(p).tolist()
        durations = np.diff(ref["t"])
        if np.any(durations <= 0):
            raise ReferenceError(f"{ref.source}: times must increase")
        # per node and per actuator as Python floats, for the scalar step
        self._step_durations = durations.tolist()
        self._pd_rows = list(
            zip(self._feedforward.tolist(), self.ref_q.tolist(), self.ref_dq.tolist())
        )
        self._kp, self._kd = self.kp.tolist(), self.kd.tolist()
        self._pd_reach = self.pd_range.tolist()
        span = self.effort_high - self.effort_low
        self._effort_span = (self.effort_low.tolist(), span.tolist())
        gap = ref["contact_gap"]
        touching = np.stack(
            [gap[:, ref.contact(name)] < CONTACT_TOL for name in CONTACT_NAMES], axis=1
        )
        self._ref_touching = [tuple(map(bool, row)) for row in touching]
        # the reference's tracking features, computed as the simulator's are
        self._ref_features = []
        for k in range(ref.nodes):
            rows = ft.state_rows(
                self.ref_pos[k], self.ref_angle[k], self.ref_vel[k], self.ref_omega[k]
            )
            q, dq, _, feet = self._read_rows(rows)
            self._ref_features.append(self._tracking_features(rows, q, dq, feet))
        pelvis = self.ref_pos[:, ft.PELVIS]
        self.min_pelvis_height = float(np.min(pelvis[:, 1] - self.ground.height_at(pelvis[:, 0])))
        # a rider who leans as far as the reference does has not fallen
        ref_tilt = np.abs(wrap_angle(self.ref_angle[:, ft.TORSO] - np.pi / 2))
        self.max_torso_tilt = max(FALL_TORSO_TILT, float(ref_tilt.max()) + FALL_TORSO_MARGIN)
        self.reference_peak = peak_wheel_height(ref)
        self.max_off_board = longest_run(self._off_board(self.ref_feet)) + LOST_BOARD_MARGIN
        self.last_node = last = ref.nodes - 1
        before, after = self.ground.levels()
        self._step_rise = after - before
        # per node, the observation's phase and reference ahead (Python floats:
        # the observation is built from them every step), cut where the board's
        # own pose is subtracted: (phase and joints 1 ahead, board 1 ahead,
        # joints 3 ahead, board 3 ahead)
        self._node_features = []
        for k in range(ref.nodes):
            parts = [(math.sin(math.pi * k / last), math.cos(math.pi * k / last))]
            for ahead in LOOKAHEAD:
                j = min(k + ahead, last)
                board = (*self.ref_pos[j, ft.BOARD].tolist(), float(self.ref_angle[j, ft.BOARD]))
                parts += [tuple(self.ref_q[j].tolist()), board]
            phase, q1, board1, q3, board3 = parts
            self._node_features.append((phase + q1, board1, q3, board3))

    # ------------------------------------------------------------- gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start at a reference node; ``options={"node": k}`` picks the node."""
        unknown = set(options or {}) - RESET_OPTIONS
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {sorted(unknown)}; known: {sorted(RESET_OPTIONS)}"
            )
        super().reset(seed=seed)
        if options and "node" in options:
            node = int(options["node"])
            if not 0 <= node < self.last_node:
                raise ValueError(f"options['node'] must lie in [0, {self.last_node - 1}]")
        elif self.reference_state_init:
            node = int(self.np_random.integers(0, self.last_node))
        else:
            node = 0
        # a fresh space each episode: pymunk's cached contacts and joint
        # impulses would otherwise make an episode depend on the one before
        if self.sim is None:
            self.sim = OllieSim(self.params, self.ground, self.sim_config)
        else:
            self.sim.restart()
        self.sim.set_body_state(
            self.ref_pos[node], self.ref_angle[node], self.ref_vel[node], self.ref_omega[node]
        )
        self.sim.time = float(self.reference["t"][node])
        if self.init_noise > 0:
            # a horizontal push of the rider (every rider body alike, so the
            # joints stay consistent), which the feet must resist on the deck
            push = float(self.np_random.normal(0.0, self.init_noise))
            for name, body in self.sim.bodies.items():
                if name != "board":
                    body.velocity = (body.velocity[0] + push, body.velocity[1])
        self.node = self.start_node = node
        self._ended = False
        self._off_board_steps = 0
        self._wheel_gaps = []
        self._state = self._read_state()
        self._wheel_gaps.append(self._state.gaps[:2])
        info = {"node": node, "phase": self._phase(), "contacts": self._contacts_dict()}
        return self._observation(), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.sim is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        if self._ended:
            raise gym.error.ResetNeeded(
                "the episode has ended (terminated or truncated): call reset() before step()"
            )
        action = np.asarray(action, dtype=float)
        if action.shape != (NU,):
            raise ValueError(f"action must have shape ({NU},), got {action.shape}")
        values = action.tolist()  # Python floats from here on: this runs every step
        # a finite sum is the common case; huge finite entries may overflow it
        if not math.isfinite(sum(values)) and not all(map(math.isfinite, values)):
            raise ValueError(f"action must be finite, got {action}")
        k = self.node
        effort = self._effort([min(max(a, -1.0), 1.0) for a in values], k)
        before = self._state.contacts
        self.sim.step(effort, self._step_durations[k])
        self.node = k + 1
        self._state = state = self._read_state()
        self._wheel_gaps.append(state.gaps[:2])
        # NaN and infinity survive a sum: one check for every body quantity
        finite = math.isfinite(sum(state.features))
        if finite:
            squares = self._squared_errors(state)
            terms = self._reward_terms(state, squares)
        else:
            terms = dict.fromkeys(self.reward_weights, 0.0)
        reward = sum([w * t for w, t in zip(self._weights, terms.values())])
        fall = self._termination_reason(state) if finite else "non-finite state"
        terminated = fall is not None and (self.early_termination or not finite)
        truncated = not terminated and self.node >= self.last_node
        after = state.contacts
        info: dict[str, Any] = {
            "node": self.node,
            "tracking_error": self._tracking_error(squares) if finite else {},
            "phase": self._phase(),
            "reward_terms": terms,
            "effort": self.sim.effort.copy(),
            "contacts": self._contacts_dict(),
            "contact_events": [
                (name, "touches" if a else "leaves")
                for name, b, a in zip(CONTACT_NAMES, before, after)
                if a != b
            ],
        }
        if fall is not None:
            info["termination"] = fall
        if terminated or truncated:
            self._ended = True
            outcome = self._outcome(fell=terminated)
            if truncated and outcome.landed and outcome.on_board and outcome.upright:
                reward += self.landing_bonus
            info["is_success"] = outcome.success
            info["ollie"] = {**vars(outcome), "success": outcome.success}
        observation = self._observation() if finite else self._safe_observation()
        if self.render_mode == "human":
            self.render()
        return observation, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn('render() called without a render_mode; use render_mode="rgb_array"')
            return None
        if self.sim is None:
            raise RuntimeError("call reset() before render()")
        from .render import SceneRenderer

        if self._renderer is None:
            self._renderer = SceneRenderer(self.params, self.ground)
        table = self._state.table()
        frame = self._renderer.draw(
            table[:, 0:2],
            table[:, 2],
            self.ref_pos[self.node],
            self.ref_angle[self.node],
            caption=f"{self.reference.manoeuvre}  node {self.node}/{self.last_node}",
        )
        if self.render_mode == "human":
            self._renderer.show(frame, 1.0 / self.metadata["render_fps"])
            return None
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------ internals
    def _effort(self, action: list[float], k: int) -> list[float]:
        """The efforts (SI, ``U_NAMES`` order) of a clipped action at node ``k``.

        Scalar arithmetic in the same order as :func:`ollie_env.control.pd_effort`
        on arrays (the same floats, without numpy's per-call overhead).
        """
        if self.action_mode == "effort":
            return [lo + (a + 1.0) * 0.5 * span for a, lo, span in zip(action, *self._effort_span)]
        s = self._state
        feedforward, q_ref, dq_ref = self._pd_rows[k]
        return [
            f + kp * (r + a * reach - q) + kd * (rd - d)
            for f, kp, r, a, reach, q, kd, rd, d in zip(
                feedforward, self._kp, q_ref, action, self._pd_reach, s.q, self._kd, dq_ref, s.dq
            )
        ]
