"""Headless pymunk simulator of the board and rider, built from SkaterParams.

The same bodies, masses and inertias as the optimiser's model; hinges at the
torso and hips; each lower leg slides along its upper leg (a groove joint
whose ends are the extension limits, i.e. the hard stops) with a gear joint
keeping the two links parallel. Contacts carry the optimiser's meaning:

- wheels: frictionless and inelastic against the ground;
- tail and nose (the deck's ends, small circles resting on the end points;
  the rest of the deck does not meet the ground, as in the model): elastic
  (the model's restitution) and frictionless against the ground, with no
  push on an end that is already leaving it (one impulse per strike);
- feet: frictional (the model's mu) and inelastic against the deck (points
  on a grip segment whose top surface is the deck line: they touch at the
  model's contact point, and a sticking foot pins it as the model's does),
  free to leave it and land anywhere on it;
- the step of OD/OU: real geometry (two levels and a vertical face).

The world frame is the model's: x forward, y up. Efforts are in SI units and
in ``U_NAMES`` order; Chipmunk applies them itself, through springs of
negligible stiffness (see ``OllieSim._build_actuators``). A fixed physics step
with a fixed number of substeps per control step keeps runs deterministic:
the same inputs give bit-identical results, on a new simulator or on one
``restart()``-ed after other runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pymunk

from . import features
from .chipmunk_fast import (
    _BATCH_LAYOUT,
    _DIRECT_READ,
    _batch,
    _BatchReader,
    _chipmunk,
    _public_batch_read,
)
from .ground import Ground
from .model import BODY_NAMES, JOINT_DOFS, NQ, SkaterParams, wheel_spring_force
from .sim_build import (
    _GRIP,
    _GROUND,
    ACTUATOR_STIFFNESS,
    COLLISION_SLOP,
    SPATIAL_HASH_CELLS,
    SimBuilder,
)


@dataclass(frozen=True)
class SimConfig:
    """Control and physics rates (``substeps`` physics steps per control step)."""

    control_dt: float = 0.01  # s
    substeps: int = 20
    iterations: int = 60  # pymunk solver iterations per physics step
    #: cell size [m] of a spatial hash for the collision search; 0 keeps
    #: Chipmunk's bounding-box tree. With this scene's seven moving shapes a
    #: hash of 2 m cells finds the same pairs about 10 % faster per step.
    spatial_hash_cell: float = 0.0
    #: how far the wheel, foot and deck-end collision shapes reach beyond the
    #: model's contact points [m]. Chipmunk makes a contact only where shapes
    #: overlap, so at 0 a contact at exactly zero model gap is open for the
    #: first substep; at ``sim_build.COLLISION_SLOP`` it touches, as the
    #: optimiser's closed contact does (docs/physical_fidelity.md)
    contact_reach: float = 0.0

    def __post_init__(self) -> None:
        for name in ("control_dt", "substeps", "iterations"):
            if not getattr(self, name) > 0:
                raise ValueError(f"SimConfig.{name} must be positive, got {getattr(self, name)!r}")
        for name in ("spatial_hash_cell", "contact_reach"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"SimConfig.{name} must be >= 0 [m], got {getattr(self, name)!r}")

    @property
    def physics_dt(self) -> float:
        return self.control_dt / self.substeps


class OllieSim(SimBuilder):
    """The skater and board in a pymunk space."""

    def __init__(
        self,
        params: SkaterParams | None = None,
        ground: Ground | None = None,
        config: SimConfig | None = None,
    ):
        self.params = params or SkaterParams()
        self.ground = ground or Ground()
        self.config = config or SimConfig()
        #: use Chipmunk's C API for the per-substep work (bit-identical results)
        self.fast = _chipmunk is not None
        self._lo, self._hi = (np.array(b, dtype=float) for b in self.params.effort_bounds())
        self._lo_list, self._hi_list = self._lo.tolist(), self._hi.tolist()  # for the scalar clip
        self._build_ground()
        self._build_bodies()
        self._build_joints()
        self._batch = None
        self._reader: _BatchReader | None = None
        self._constraint_handles = tuple(joint._constraint for joint in self._constraints)
        self._all_body_handles = tuple(body._body for body in self._bodies)
        self._body_handles = self._all_body_handles[1:]  # not the ground's
        self._shape_handles = tuple(shape._shape for shape in self._shapes)
        self.restart()
        if self.fast and _BATCH_LAYOUT is not None:
            ids = _batch.Buffer()
            _batch.get_space_bodies(self.space, _batch.BodyFields.BODY_ID, ids)
            order = list(memoryview(ids.int_buf()).cast("P"))[: len(BODY_NAMES)]
            if order == [self.bodies[n].id for n in BODY_NAMES]:  # the space's order is ours
                self._batch = _batch.Buffer()
                self._reader = _BatchReader() if _DIRECT_READ else None

    def restart(self) -> None:
        """Start over in a new Chipmunk space, as if the simulator were new.

        The bodies, shapes and joints move to a new space, at rest at the
        origin, with no contacts cached and every joint's accumulated impulse
        (Chipmunk's warm start) zeroed. The next run is bit-identical to one
        on a newly built simulator (tested), at a fifth of the cost of
        building one, and without the garbage a discarded simulator leaves.
        """
        space = getattr(self, "space", None)
        if space is None or not self._can_swap(space):
            self._restart_in_new_pymunk_space(space)
        else:
            self._restart_in_new_chipmunk_space(space)
        self.time = 0.0
        self.effort = np.zeros(5)
        self._apply_effort((0.0,) * 5)
        #: deck ends that struck the ground during the last step (sub-step impacts
        #: that are over by the step's end would otherwise go unseen)
        self.deck_strikes = {"tail": False, "nose": False}

    def _configure(self, space: pymunk.Space) -> None:
        space.gravity = (0.0, -self.params.gravity)
        space.iterations = self.config.iterations
        # pymunk tolerates this much overlap uncorrected; its default (0.1) is
        # meant for pixels and would be 10 cm here
        space.collision_slop = COLLISION_SLOP
        if self.config.spatial_hash_cell > 0:
            space.use_spatial_hash(self.config.spatial_hash_cell, SPATIAL_HASH_CELLS)

    def _restart_in_new_pymunk_space(self, old: pymunk.Space | None) -> None:
        """Restart through pymunk's API: a new ``pymunk.Space`` (what the first build uses)."""
        if old is not None:
            old.remove(*self._shapes, *self._constraints, *self._bodies)
        space = pymunk.Space()
        self._configure(space)
        space.add(*self._bodies, *self._constraints)
        self._flush_and_park(space.step)
        space.add(*self._shapes)
        self._handle_deck_contacts(space)
        self.space = space

    def _flush_and_park(self, step: Callable[[float], None]) -> None:
        """One ``step`` of the space without shapes and with no force allowed in the
        joints, then every body at rest at the origin.

        Chipmunk clamps each joint's accumulated impulse (its warm start) to
        zero, and the bodies' bias velocities (contact corrections) are spent
        and zeroed.
        """
        if self.fast:  # the same setters pymunk's properties call, without their overhead
            c = _chipmunk
            for handle in self._constraint_handles:
                c.cpConstraintSetMaxForce(handle, 0.0)
            step(1e-3)
            for handle in self._constraint_handles:
                c.cpConstraintSetMaxForce(handle, math.inf)
            for handle in self._body_handles:
                c.cpBodySetPosition(handle, (0.0, 0.0))
                c.cpBodySetAngle(handle, 0.0)
                c.cpBodySetVelocity(handle, (0.0, 0.0))
                c.cpBodySetAngularVelocity(handle, 0.0)
            return
        for joint in self._constraints:
            joint.max_force = 0.0
        step(1e-3)
        for joint in self._constraints:
            joint.max_force = math.inf
        for body in self._bodies[1:]:  # the ground's static body never moves
            body.position, body.angle = (0.0, 0.0), 0.0
            body.velocity, body.angular_velocity = (0.0, 0.0), 0.0

    def _can_swap(self, space: pymunk.Space) -> bool:
        """Whether this pymunk keeps its Chipmunk space and handlers where the swap expects."""
        return (
            self.fast
            and isinstance(getattr(space, "_handlers", None), dict)
            and hasattr(space, "_space")
            and not space._locked
        )

    def _restart_in_new_chipmunk_space(self, space: pymunk.Space) -> None:
        """Restart by giving the same ``pymunk.Space`` a new Chipmunk space underneath.

        The same C calls, in the same order, as :meth:`_restart_in_new_pymunk_space`
        (pymunk's add and remove call them too), without pymunk's Python
        bookkeeping of every object: its dictionaries of bodies, shapes and
        joints stay as they are, since the objects do not change.
        """
        c = _chipmunk
        old = space._space
        for handle in self._shape_handles:
            c.cpSpaceRemoveShape(old, handle)
        for handle in self._constraint_handles:
            c.cpSpaceRemoveConstraint(old, handle)
        for handle in self._all_body_handles:
            c.cpSpaceRemoveBody(old, handle)
        # a Chipmunk space with pymunk's own finaliser; the old one is freed
        # (empty) when its last reference goes, at the end of this call
        space._space = pymunk.Space()._space
        space._handlers.clear()  # they belong to the old space's handler table
        self._configure(space)
        new = space._space
        for handle in self._all_body_handles:
            c.cpSpaceAddBody(new, handle)
        for handle in self._constraint_handles:
            c.cpSpaceAddConstraint(new, handle)
        self._flush_and_park(lambda dt: c.cpSpaceStep(new, dt))
        for handle in self._shape_handles:
            c.cpSpaceAddShape(new, handle)
        self._handle_deck_contacts(space)

    def set_body_state(
        self, pos: np.ndarray, angle: np.ndarray, vel: np.ndarray, omega: np.ndarray
    ) -> None:
        """Set every body's centre-of-mass state (``BODY_NAMES`` order, SI, world frame)."""
        if self.fast:  # the same setters pymunk's properties call
            c, space = _chipmunk, self.space._space
            rows = np.column_stack([pos, angle, vel, omega]).tolist()
            for name, (x, y, a, vx, vy, w) in zip(BODY_NAMES, rows):
                h = self.bodies[name]._body
                c.cpBodySetPosition(h, (x, y))
                c.cpBodySetAngle(h, a)
                c.cpBodySetVelocity(h, (vx, vy))
                c.cpBodySetAngularVelocity(h, w)
                c.cpSpaceReindexShapesForBody(space, h)
            return
        for i, name in enumerate(BODY_NAMES):
            body = self.bodies[name]
            body.position = tuple(map(float, pos[i]))
            body.angle = float(angle[i])
            body.velocity = tuple(map(float, vel[i]))
            body.angular_velocity = float(omega[i])
            self.space.reindex_shapes_for_body(body)

    def set_state_from_reference(self, ref, node: int) -> None:
        """Start from a reference node (positions and velocities of every body)."""
        order = [ref.body(name) for name in BODY_NAMES]
        self.set_body_state(
            ref["body_pos"][node, order],
            ref["body_angle"][node, order],
            ref["body_vel"][node, order],
            ref["body_omega"][node, order],
        )
        self.time = float(ref["t"][node])

    def state_rows(self) -> list[list[float]]:
        """Every body's state as rows ``[x, y, angle, vx, vy, omega]`` of Python floats.

        ``BODY_NAMES`` order, centres of mass, SI units, world frame.
        """
        n = len(BODY_NAMES)
        if self.fast and self._reader is not None:
            f = self._reader.read(self.space, 6 * n)
            if _BATCH_LAYOUT == (0, 1, 2, 3, 4, 5) and n == 7:  # unrolled: this runs every step
                return [f[0:6], f[6:12], f[12:18], f[18:24], f[24:30], f[30:36], f[36:42]]
        elif self.fast and self._batch is not None:
            f = _public_batch_read(self.space, self._batch, 6 * n)
        else:
            f = None
        if f is not None:
            if _BATCH_LAYOUT == (0, 1, 2, 3, 4, 5):
                return [f[i : i + 6] for i in range(0, 6 * n, 6)]
            return [[f[i + j] for j in _BATCH_LAYOUT] for i in range(0, 6 * n, 6)]
        bodies = [self.bodies[name] for name in BODY_NAMES]
        if self.fast:
            c = _chipmunk
            rows = []
            for body in bodies:
                h = body._body
                p, v = c.cpBodyGetPosition(h), c.cpBodyGetVelocity(h)
                rows.append(
                    [p.x, p.y, c.cpBodyGetAngle(h), v.x, v.y, c.cpBodyGetAngularVelocity(h)]
                )
            return rows
        return [[*b.position, b.angle, *b.velocity, b.angular_velocity] for b in bodies]

    def state_table(self) -> np.ndarray:
        """:meth:`state_rows` as an array (B, 6)."""
        return np.array(self.state_rows())

    def body_state(self) -> dict[str, np.ndarray]:
        """Every body's centre-of-mass state (``BODY_NAMES`` order, SI, world frame)."""
        table = self.state_table()
        return {
            "pos": table[:, 0:2],
            "angle": table[:, 2],
            "vel": table[:, 3:5],
            "omega": table[:, 5],
        }

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """Generalised coordinates ``q`` and rates ``dq`` (model order) of the current state."""
        rows = self.state_rows()
        q, dq = np.zeros(NQ), np.zeros(NQ)
        for i, body in ((0, features.BOARD), (3, features.PELVIS)):
            q[i : i + 3] = rows[body][0:3]
            dq[i : i + 3] = rows[body][3:6]
        joints = list(JOINT_DOFS)
        q[joints], dq[joints] = features.joint_coordinates_of_rows(self.params, rows)
        return q, dq

    # ---------------------------------------------------------------- actuate
    def _apply_effort(self, u: Sequence[float]) -> None:
        """Hold the efforts ``u`` (SI, ``U_NAMES`` order) until the next call.

        Sets the actuator springs' rest angles and lengths (see
        ``_build_actuators``): a rotary spring's torque on its second body is
        ``k (a_1 - a_2 - rest)``, a spring's force on its second body, along
        the line from the first anchor, ``k (rest - length)``; with ``k`` this
        small the rest values alone set the effort.
        """
        k = ACTUATOR_STIFFNESS
        tau_t, tau_b, f_b, tau_f, f_f = u
        if self.fast:
            c, (h_t, h_bh, h_bl, h_fh, h_fl) = _chipmunk, self._actuator_handles
            c.cpDampedRotarySpringSetRestAngle(h_t, -tau_t / k)
            c.cpDampedRotarySpringSetRestAngle(h_bh, -tau_b / k)
            c.cpDampedSpringSetRestLength(h_bl, f_b / k)
            c.cpDampedRotarySpringSetRestAngle(h_fh, -tau_f / k)
            c.cpDampedSpringSetRestLength(h_fl, f_f / k)
            return
        torso, back_hip, back_leg, front_hip, front_leg = self.actuators
        torso.rest_angle = -tau_t / k
        back_hip.rest_angle = -tau_b / k
        back_leg.rest_length = f_b / k
        front_hip.rest_angle = -tau_f / k
        front_leg.rest_length = f_f / k

    def _push_wheels(self) -> None:
        """Apply each compliant wheel's ground force for the next physics step.

        The law is the optimiser's (:func:`ollie_env.model.wheel_spring_force`)
        at the wheel's contact point, vertical, never pulling. Chipmunk clears
        body forces after every step, so this runs before each one.
        """
        board = self.bodies["board"]
        level = self.ground.level_at
        for local in self.wheel_points:
            point = board.local_to_world(local)
            depth = level(point.x) - point.y
            if depth > 0:
                rate = -board.velocity_at_world_point(point).y
                force = wheel_spring_force(self.params, depth, rate)
                if force > 0:
                    board.apply_force_at_world_point((0.0, force), point)

    def _advance(self, dt: float, substeps: int) -> None:
        """``substeps`` physics steps of ``dt`` [s] with the efforts held."""
        if self.params.compliant_wheels:
            for _ in range(substeps):
                self._push_wheels()
                self.space.step(dt)
            return
        space = self.space
        if not self.fast or space._bodies_to_check:
            # pymunk's own step: it checks new bodies' masses, and runs the
            # additions, removals and post-step callbacks queued during a step
            space.step(dt)
            substeps -= 1
        if self.fast:
            # straight through Chipmunk: nothing is queued (this simulator adds
            # and removes nothing during a step), so pymunk's step would only
            # add its Python overhead; the space is locked as pymunk locks it
            step, handle = _chipmunk.cpSpaceStep, space._space
            space._locked = True
            try:
                for _ in range(substeps):
                    step(handle, dt)
            finally:
                space._locked = False
        else:
            for _ in range(substeps):
                space.step(dt)

    def step(self, u: np.ndarray | Sequence[float], duration: float | None = None) -> None:
        """Advance one control step with constant efforts ``u`` (SI, ``U_NAMES`` order).

        ``duration`` overrides the control step [s] (a reference's nodes are not
        evenly spaced); the number of substeps stays ``config.substeps``.
        """
        if isinstance(u, list):  # the environment's own efforts: Python floats
            values = u
        elif isinstance(u, np.ndarray) and u.ndim == 1:
            values = u.tolist()
        else:
            values = np.asarray(u, dtype=float).ravel().tolist()
        if len(values) != len(self._lo_list):
            raise ValueError(f"u must hold {len(self._lo_list)} efforts, got {len(values)}")
        # clipped to the bounds as np.minimum(np.maximum(u, lo), hi) would (NaN stays NaN)
        clipped = [min(max(v, lo), hi) for v, lo, hi in zip(values, self._lo_list, self._hi_list)]
        self.effort = np.array(clipped, dtype=float)
        duration = self.config.control_dt if duration is None else float(duration)
        dt = duration / self.config.substeps
        self.deck_strikes = {"tail": False, "nose": False}
        self._apply_effort(clipped)
        self._advance(dt, self.config.substeps)
        self.time += duration

    def step_tracking(
        self,
        feedforward: np.ndarray,
        targets: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        kp: np.ndarray,
        kd: np.ndarray,
        duration: float | None = None,
    ) -> None:
        """One control step with a PD law on the joint coordinates at every physics step.

        ``targets`` is (q at the step's start, q at its end, dq at its start,
        dq at its end) for the five joint coordinates (``JOINT_DOFS``; rad, m);
        each physics step tracks the linear interpolation at its midpoint. The
        effort ``feedforward + kp (q* - q) + kd (dq* - dq)`` (SI, ``U_NAMES``
        order) is clipped to the model's bounds. A PD loop at the physics rate
        takes gains that a loop at the control rate cannot (it would go unstable).
        """
        lo, hi = self._lo, self._hi
        q0, q1, dq0, dq1 = (np.asarray(t, dtype=float) for t in targets)
        duration = self.config.control_dt if duration is None else float(duration)
        n = self.config.substeps
        joints = list(JOINT_DOFS)
        self.deck_strikes = {"tail": False, "nose": False}
        for i in range(n):
            s = (i + 0.5) / n
            q, dq = self.coordinates()
            u = feedforward + kp * (q0 + s * (q1 - q0) - q[joints])
            u = np.clip(u + kd * (dq0 + s * (dq1 - dq0) - dq[joints]), lo, hi)
            self._apply_effort(tuple(u.tolist()))
            if self.params.compliant_wheels:
                self._push_wheels()
            self.space.step(duration / n)
        self.effort = u
        self.time += duration

    # --------------------------------------------------------------- contacts
    def touching(self) -> dict[str, bool]:
        """Which contacts touch now: wheels and the deck on the ground, feet on the deck."""
        out = {}
        if self.params.compliant_wheels:  # a spring touches where it is compressed
            depth = -self.contact_geometry()["wheel_gap"]
            out["back_wheel"], out["front_wheel"] = bool(depth[0] > 0), bool(depth[1] > 0)
        for name, shape, other in (
            ("back_wheel", self.wheels[0], _GROUND),
            ("front_wheel", self.wheels[1], _GROUND),
            ("deck_on_ground", self.deck_ends[0], _GROUND),
            ("nose_on_ground", self.deck_ends[1], _GROUND),
            ("back_foot", self.feet[0], _GRIP),
            ("front_foot", self.feet[1], _GRIP),
        ):
            if name in out:
                continue
            hits = self.space.shape_query(shape)
            out[name] = any(
                h.shape is not None
                and h.shape.filter.categories & other
                and h.contact_point_set.points
                for h in hits
            )
        return out

    def wheel_heights(self) -> np.ndarray:
        """Height of each wheel's contact point above the ground beneath it [m]."""
        return self.contact_geometry()["wheel_gap"]

    def contact_geometry(self) -> dict[str, np.ndarray]:
        """Contact-point geometry of the current state, cheaply (no collision queries).

        See :func:`ollie_env.features.contact_geometry`: the model's contact
        points (wheels, deck ends) above the ground and the feet in the deck frame.
        """
        state = self.body_state()
        return features.contact_geometry(self.params, self.ground, state["pos"], state["angle"])
