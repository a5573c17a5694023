"""Reading ``Ollie-v0``'s simulator: the task's state after a step, the
tracking features and reward terms against the reference, the observation.

:class:`TrackingTerms` is a mixin of :class:`ollie_env.env.OllieEnv`: it reads
the attributes the environment prepares from its reference.
"""

from __future__ import annotations

import math
import operator

import numpy as np

from . import features as ft
from .env_spec import (
    CONTACT_NAMES,
    CONTACT_TOL,
    FALL_PELVIS_DROP,
    FLIP_ANGLE,
    OBS_SIZE,
    OFF_BOARD_GAP,
    REWARD_TERMS,
    Reading,
    wrap_angle,
)
from .sim_build import DECK_RADIUS
from .success import ollie_outcome


class TrackingTerms:
    """Features, reward terms, observation and episode end of :class:`~ollie_env.env.OllieEnv`."""

    def _tracking_features(
        self,
        rows: list[list[float]],
        q: list[float],
        dq: list[float],
        feet: list[tuple[float, float]],
    ) -> list[float]:
        """The 22 quantities the reward compares with the reference, one term's after another.

        Joint coordinates (5) [rad, m], joint rates (5) [rad/s, m/s], the feet in
        the deck frame (4) [m], board x, y and half-deck-length * angle (3) [m],
        board vx, vy and half-deck-length * omega (3) [m/s], and the rider's
        centre of mass (2) [m].
        """
        half = self.params.deck_length / 2
        bx, by, th, vx, vy, w = rows[ft.BOARD]
        weights = self._com_weights  # the board's weight is zero
        com_x = sum([c * r[0] for c, r in zip(weights, rows)])
        com_y = sum([c * r[1] for c, r in zip(weights, rows)])
        (f0x, f0y), (f1x, f1y) = feet
        return [*q, *dq, f0x, f0y, f1x, f1y, bx, by, half * th, vx, vy, half * w, com_x, com_y]

    def _read_rows(self, rows: list[list[float]]) -> tuple:
        """Joint coordinates and rates, contact-point heights and the feet in the deck
        frame of one body state (:mod:`ollie_env.features`): (q, dq, gaps, feet)."""
        q, dq = ft.joint_coordinates_of_rows(self.params, rows)
        gaps, feet = ft.contact_geometry_of_rows(self.params, self.ground, rows)
        return q, dq, gaps, feet

    def _read_state(self) -> Reading:
        rows = self.sim.state_rows()
        q, dq, gaps, feet = self._read_rows(rows)
        half = self.params.deck_length / 2
        contacts = (
            gaps[0] < CONTACT_TOL,
            gaps[1] < CONTACT_TOL,
            # a strike within the step counts, though the tail is up again; the
            # flag's band is DECK_RADIUS wider than the replay's (the shipped
            # policies were trained with it), though the tail's collision
            # circle meets the ground at the tail point
            gaps[2] < DECK_RADIUS + CONTACT_TOL or self.sim.deck_strikes["tail"],
            feet[0][1] < CONTACT_TOL and abs(feet[0][0]) <= half,
            feet[1][1] < CONTACT_TOL and abs(feet[1][0]) <= half,
        )
        features = self._tracking_features(rows, q, dq, feet)
        return Reading(rows, q, dq, gaps, feet, contacts, features)

    def _contacts_dict(self) -> dict[str, bool]:
        return dict(zip(CONTACT_NAMES, self._state.contacts))

    def _phase(self) -> float:
        return self.node / self.last_node

    def _squared_errors(self, state: Reading) -> list[float]:
        """Each tracking feature's squared difference from the reference node's."""
        return [d * d for d in map(operator.sub, state.features, self._ref_features[self.node])]

    def _reward_terms(self, state: Reading, sq: list[float]) -> dict[str, float]:
        """Each term's kernel ``exp(-scale * squared error)`` against the reference node.

        ``sq`` is :meth:`_squared_errors` of ``state``."""
        errors = (  # each term's squares summed, written out: this runs every step
            sq[0] + sq[1] + sq[2] + sq[3] + sq[4],
            sq[5] + sq[6] + sq[7] + sq[8] + sq[9],
            sq[10] + sq[11] + sq[12] + sq[13],
            sq[14] + sq[15] + sq[16],
            sq[17] + sq[18] + sq[19],
            sq[20] + sq[21],
            float(sum(map(operator.ne, state.contacts, self._ref_touching[self.node]))),
        )
        exp = math.exp
        return dict(zip(REWARD_TERMS, [exp(-s * e) for s, e in zip(self._scales, errors)]))

    @staticmethod
    def _tracking_error(sq: list[float]) -> dict[str, float]:
        """Board-centre distance [m] and joint-coordinate RMS [rad, m] from the reference,
        from the features' squared differences (:meth:`_squared_errors`)."""
        pose = (sq[0] + sq[1] + sq[2] + sq[3] + sq[4]) / 5
        return {"board": math.sqrt(sq[14] + sq[15]), "pose": math.sqrt(pose)}

    def _observation(self) -> np.ndarray:
        s = self._state
        bx, by, tb, bvx, bvy, wb = s.rows[ft.BOARD]
        px, py, tp, pvx, pvy, wp = s.rows[ft.PELVIS]
        (f0x, f0y), (f1x, f1y) = s.feet
        edge = self.ground.edge_x - bx if self.ground.height > 0 else 5.0
        # per node, precomputed: the phase and the reference ahead; the board's
        # own pose is subtracted from the reference's board pose
        ahead_1, (x1, y1, a1), q_3, (x3, y3, a3) = self._node_features[self.node]
        values = (
            [
                by - self.ground.level_at(bx), tb, bvx, bvy, wb,
                px - bx, py - by, tp, pvx - bvx, pvy - bvy, wp,
                *s.q, *s.dq, f0x, f0y, f1x, f1y, edge, self._step_rise, *s.contacts,
                *ahead_1, x1 - bx, y1 - by, a1 - tb,
                *q_3, x3 - bx, y3 - by, a3 - tb,
            ]
        )  # fmt: skip
        if self.obs_noise > 0:
            obs = np.array(values)
            obs += self.np_random.normal(0.0, self.obs_noise, OBS_SIZE) * self._noise_mask
            obs = obs.astype(np.float32)
        else:  # each float rounded to float32 once, as the cast above rounds it
            obs = np.array(values, dtype=np.float32)
        # clip to the (float32) bounds: the same as clipping before the cast
        space = self.observation_space
        return np.minimum(np.maximum(obs, space.low, out=obs), space.high, out=obs)

    def _safe_observation(self) -> np.ndarray:
        return np.zeros(self.observation_space.shape, np.float32)

    def _off_board(self, feet_deck: np.ndarray) -> np.ndarray:
        """Both feet off the deck, per node (feet_deck (..., 2, 2))."""
        return np.all(self._off_deck(feet_deck[..., 0], feet_deck[..., 1]), axis=-1)

    def _off_deck(self, along, normal):
        """A foot (or an array of them) off the deck: over OFF_BOARD_GAP above it or past
        its ends; ``along``/``normal`` are the foot point in the deck frame [m]."""
        return (normal > OFF_BOARD_GAP) | (abs(along) > self.params.deck_length / 2)

    def _termination_reason(self, state: Reading) -> str | None:
        px, py = state.rows[ft.PELVIS][:2]
        if py - self.ground.level_at(px) < self.min_pelvis_height - FALL_PELVIS_DROP:
            return "pelvis too low"
        if abs(wrap_angle(state.rows[ft.TORSO][2] - math.pi / 2)) > self.max_torso_tilt:
            return "torso tilted past limit"
        if abs(wrap_angle(state.rows[ft.BOARD][2])) > FLIP_ANGLE:
            return "board flipped"
        (back_along, back_normal), (front_along, front_normal) = state.feet
        off = self._off_deck(back_along, back_normal) and self._off_deck(front_along, front_normal)
        self._off_board_steps = self._off_board_steps + 1 if off else 0
        if self._off_board_steps > self.max_off_board:
            return "lost the board"
        return None

    def _outcome(self, fell: bool):
        s = self._state
        return ollie_outcome(
            np.array(self._wheel_gaps),
            np.array([normal for _, normal in s.feet]),
            s.rows[ft.TORSO][2],
            self.reference_peak,
            fell=fell,
        )
