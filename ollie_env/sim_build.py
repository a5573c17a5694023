"""Building the simulator's bodies, shapes, joints and actuators from SkaterParams.

:class:`SimBuilder` is a mixin of :class:`ollie_env.sim.OllieSim`; the
collision geometry's constants are here (see the contacts in
:mod:`ollie_env.sim`'s docstring).
"""

from __future__ import annotations

import pymunk

from .model import BODY_NAMES, SkaterParams

WHEEL_RADIUS = 0.01  # m, small collision circles whose bottoms are the contact points
#: the feet are points, the model's foot points: a sticking foot then pins the
#: foot point to the deck, as the optimiser's does. A foot circle of radius r
#: would roll on the deck instead, its foot point sliding at r times the
#: leg's spin relative to the board (docs/physical_fidelity.md, "The feet
#: as points")
FOOT_RADIUS = 0.0  # m
#: half the grip tape's collision thickness [m]: its top surface is the deck
#: line, and a foot point falling onto the deck at up to this much per
#: physics step is still caught (the depth the 1 cm foot circles gave)
GRIP_RADIUS = 0.015
DECK_RADIUS = 0.005  # m, half the deck's collision thickness
COLLISION_SLOP = 1e-4  # m, overlap pymunk leaves uncorrected
#: stiffness of the springs that carry the efforts [N m/rad, N/m]: so soft that
#: over the joints' range the spring's own variation is below 1e-7 N (m)
ACTUATOR_STIFFNESS = 1e-8
SPATIAL_HASH_CELLS = 20  # the hash table's size, when SimConfig asks for a spatial hash
_GROUND, _BOARD, _FOOT, _GRIP = 0b0001, 0b0010, 0b0100, 0b1000
_DECK_TYPE, _GROUND_TYPE = 1, 2  # pymunk collision types
#: a deck end whose contact point leaves the ground faster than this [m/s]
#: takes no contact impulse (see :func:`skip_leaving_deck_end`)
DECK_LEAVING_SPEED = 0.01


def skip_leaving_deck_end(arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
    """``pre_solve`` of the deck-end/ground contact: a deck end already leaving takes no impulse.

    A rigid contact pushes only while its points approach or rest. When a tail
    strike ends with the tail within Chipmunk's collision slop of the ground
    (an accident of where the physics step ends), the contact survives into
    the next physics step, and Chipmunk pushes the tail again although it is
    already leaving (at 0.9 m/s in the shipped OD): a second strike, which
    the model does not have (docs/physical_fidelity.md, "A strike that
    struck twice").

    "Leaving" is measured along the ground segment's own outward normal (up on
    the levels, towards the lower level on the step's face), not the
    arbiter's, which turns over once a fast deck end's circle has sunk past
    its centre.
    """
    deck, ground = arbiter.shapes
    if deck.collision_type != _DECK_TYPE:
        deck, ground = ground, deck
    outward = -ground.normal  # pymunk's normal of a segment from a to b is (dy, -dx)/|.|
    for point in arbiter.contact_point_set.points:  # the ground's body is static
        if deck.body.velocity_at_world_point(point.point_a).dot(outward) > DECK_LEAVING_SPEED:
            arbiter.process_collision = False
            return


class SimBuilder:
    """The construction of :class:`~ollie_env.sim.OllieSim`'s pymunk objects."""

    params: SkaterParams  # and ``config``, the simulator's SimConfig

    def _build_ground(self) -> None:
        before, after = self.ground.levels()
        static = pymunk.Body(body_type=pymunk.Body.STATIC)
        self._bodies: list[pymunk.Body] = [static]  # in the order they enter a space
        self._shapes: list[pymunk.Shape] = []
        self._constraints: list[pymunk.Constraint] = []
        e, far = self.ground.edge_x, 100.0
        segments = [((-far, before), (e, before)), ((e, after), (far, after))]
        if before != after:
            segments.append(((e, before), (e, after)))
        for a, b in segments:
            seg = pymunk.Segment(static, a, b, 0.0)
            seg.elasticity, seg.friction = 1.0, 0.0
            seg.filter = pymunk.ShapeFilter(categories=_GROUND, mask=_BOARD)
            seg.collision_type = _GROUND_TYPE
            self._shapes.append(seg)

    def _build_bodies(self) -> None:
        p = self.params
        self.bodies: dict[str, pymunk.Body] = {}
        for name, mass, inertia in zip(BODY_NAMES, p.body_masses(), p.body_inertias()):
            body = pymunk.Body(mass, inertia)
            self.bodies[name] = body
            self._bodies.append(body)
        board = self.bodies["board"]
        half = p.deck_length / 2
        reach = self.config.contact_reach  # beyond each contact point, m
        # the deck meets the ground only at its ends, as in the model: small
        # circles resting on the tail and nose points (elastic, frictionless)
        self.deck_ends = []
        for x in (-half, half):
            end = pymunk.Circle(board, DECK_RADIUS + reach, (x, DECK_RADIUS))
            end.elasticity, end.friction = p.tail_restitution, 1.0
            end.filter = pymunk.ShapeFilter(categories=_BOARD, mask=_GROUND)
            end.collision_type = _DECK_TYPE
            self.deck_ends.append(end)
        # the feet stand on the grip tape: a segment GRIP_RADIUS + FOOT_RADIUS
        # below the deck line, so that a foot centred on the foot point rests
        # on it exactly when the foot point is on the deck line, and the
        # contact point is the foot point (the model's)
        sink = -(GRIP_RADIUS + FOOT_RADIUS)
        grip = pymunk.Segment(board, (-half, sink), (half, sink), GRIP_RADIUS)
        # pymunk multiplies the two shapes' values: the feet see mu, inelastic
        grip.elasticity, grip.friction = 0.0, 1.0
        grip.filter = pymunk.ShapeFilter(categories=_GRIP, mask=_FOOT)
        self.grip = grip
        self.wheels = []
        #: each wheel's ground-contact point in the board's frame [m]
        self.wheel_points = [(x, -p.ground_clearance) for x in (-p.wheelbase / 2, p.wheelbase / 2)]
        for x, _ in self.wheel_points:
            wheel = pymunk.Circle(
                board, WHEEL_RADIUS + reach, (x, -p.ground_clearance + WHEEL_RADIUS)
            )
            wheel.elasticity, wheel.friction = 0.0, 0.0
            # compliant wheels meet the ground through the simulator's spring
            # law (OllieSim._push_wheels), not through a collision
            mask = 0 if p.compliant_wheels else _GROUND
            wheel.filter = pymunk.ShapeFilter(categories=_BOARD, mask=mask)
            self.wheels.append(wheel)
        self._shapes += [*self.deck_ends, grip, *self.wheels]
        self.feet = []
        for name in ("back_lower_leg", "front_lower_leg"):
            # centred on the foot point (the far end of the lower leg)
            foot = pymunk.Circle(
                self.bodies[name], FOOT_RADIUS + reach, (p.lower_leg_length / 2, 0.0)
            )
            foot.elasticity, foot.friction = 0.0, p.foot_friction
            foot.filter = pymunk.ShapeFilter(categories=_FOOT, mask=_GRIP)
            self.feet.append(foot)
            self._shapes.append(foot)

    def _build_joints(self) -> None:
        p, b = self.params, self.bodies
        half_pelvis = p.pelvis_length / 2
        joints = [pymunk.PivotJoint(b["pelvis"], b["torso"], (0, 0), (-p.torso_length / 2, 0))]
        for side, sign in (("back", -1), ("front", 1)):
            upper, lower = b[f"{side}_upper_leg"], b[f"{side}_lower_leg"]
            joints.append(
                pymunk.PivotJoint(
                    b["pelvis"], upper, (sign * half_pelvis, 0), (-p.upper_leg_length / 2, 0)
                )
            )
            # the lower link's centre slides along the upper link's axis; the
            # groove's ends are the extension limits (hard stops)
            start = -p.upper_leg_length / 2 + p.lower_leg_length / 2
            joints.append(
                pymunk.GrooveJoint(
                    upper, lower, (start, 0), (start + p.leg_extension_max, 0), (0, 0)
                )
            )
            joints.append(pymunk.GearJoint(upper, lower, 0.0, 1.0))
        for joint in joints:
            joint.collide_bodies = False
        self._constraints += joints
        self._build_actuators()

    def _build_actuators(self) -> None:
        """The five efforts as Chipmunk springs (``U_NAMES`` order).

        Each effort acts through a spring of negligible stiffness whose rest
        length (angle) is set so that its force (torque) equals the effort:
        Chipmunk then applies it inside every physics step, with no Python
        per substep. The torso and hip torques act between the pelvis and the
        torso or upper leg; each leg force acts along the upper leg's axis,
        between its hip point and the lower leg's centre (equal and opposite,
        so on the upper link with the moment of that line of action).
        """
        p, b = self.params, self.bodies
        k = ACTUATOR_STIFFNESS
        hip = (-p.upper_leg_length / 2, 0.0)
        self.actuators = (
            pymunk.DampedRotarySpring(b["pelvis"], b["torso"], 0.0, k, 0.0),
            pymunk.DampedRotarySpring(b["pelvis"], b["back_upper_leg"], 0.0, k, 0.0),
            pymunk.DampedSpring(b["back_upper_leg"], b["back_lower_leg"], hip, (0, 0), 0.0, k, 0.0),
            pymunk.DampedRotarySpring(b["pelvis"], b["front_upper_leg"], 0.0, k, 0.0),
            pymunk.DampedSpring(
                b["front_upper_leg"], b["front_lower_leg"], hip, (0, 0), 0.0, k, 0.0
            ),
        )
        for spring in self.actuators:
            spring.collide_bodies = False
        self._constraints += self.actuators
        self._actuator_handles = tuple(a._constraint for a in self.actuators)

    # --------------------------------------------------------------- contacts
    def _handle_deck_contacts(self, space: pymunk.Space) -> None:
        """The deck-end/ground contact's callbacks in ``space`` (after every build or restart)."""
        space.on_collision(
            _DECK_TYPE,
            _GROUND_TYPE,
            pre_solve=skip_leaving_deck_end,
            post_solve=self._record_deck_strike,
        )

    def _record_deck_strike(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        """``post_solve``: mark the deck end (tail or nose) that pushed on the ground."""
        board = self.bodies["board"]
        for point in arbiter.contact_point_set.points:
            end = "tail" if board.world_to_local(point.point_a).x < 0 else "nose"
            self.deck_strikes[end] = True
