"""The pymunk simulator against the optimiser's model."""

import types

import numpy as np
import pymunk
import pytest

from ollie_env import kinematics as kin
from ollie_env.env import ENV_SIM_CONFIG
from ollie_env.model import BODY_NAMES, SkaterParams
from ollie_env.reference import ReferenceMotion, shipped_reference_path
from ollie_env.sim import Ground, OllieSim, SimConfig
from ollie_env.sim_build import _DECK_TYPE, _GROUND_TYPE, skip_leaving_deck_end
from tests.helpers import RIGID_REFERENCES, RIGID_WHEELS
from trajopt.formulation.dynamics import forward_dynamics

#: rigid wheels (compliant ones are tested in test_compliant_wheels.py)
P = SkaterParams(**RIGID_WHEELS)


@pytest.fixture(scope="module")
def so():
    return ReferenceMotion.load(shipped_reference_path("SO"))


def _place(sim, q, dq):
    k = kin.evaluate(P, q[None], dq[None])
    sim.set_body_state(k["pos"][0], k["ang"][0], k["vel"][0], k["omega"][0])


def test_state_round_trips_through_generalised_coordinates(so):
    sim = OllieSim()
    for node in (0, 25, so.nodes - 1):
        sim.set_state_from_reference(so, node)
        q, dq = sim.coordinates()
        assert np.allclose(q, so["q"][node], atol=1e-12)
        assert np.allclose(dq, so["dq"][node], atol=1e-9)


def test_accelerations_match_the_casadi_equations_of_motion(so):
    q, dq = so["q"][30].copy(), so["dq"][30].copy()
    q[1] += 5.0  # board far above the rider's feet: no contact anywhere
    u = np.array([100.0, -80.0, 500.0, 60.0, -300.0])
    ddq = forward_dynamics(P, q, dq, u=u)
    expected = kin.evaluate(P, q[None], dq[None], ddq[None])
    dt = 1e-5
    sim = OllieSim(P, Ground(), SimConfig(control_dt=dt, substeps=1, iterations=200))
    _place(sim, q, dq)
    sim.step(u)
    state = sim.body_state()
    acc = (state["vel"] - expected["vel"][0]) / dt
    alpha = (state["omega"] - expected["omega"][0]) / dt
    for i in range(1, 7):  # rider bodies
        ref_acc = expected["acc"][0, i]
        assert np.linalg.norm(acc[i] - ref_acc) <= 0.02 * np.linalg.norm(ref_acc)
        assert abs(alpha[i] - expected["alpha"][0, i]) <= 0.02 * abs(expected["alpha"][0, i]) + 1e-6


def test_replay_is_bit_identical(so):
    runs = []
    for _ in range(2):
        sim = OllieSim(ground=Ground.from_settings(so.meta["settings"]))
        sim.set_state_from_reference(so, 0)
        for n in range(15):
            sim.step(so["u"][n], so["t"][n + 1] - so["t"][n])
        runs.append(sim.body_state())
    for key in runs[0]:
        assert np.array_equal(runs[0][key], runs[1][key])


def _board_only(theta: float, height: float, restarts: int = 0):
    """A board above flat ground; the rider parked far away, out of reach."""
    sim = OllieSim(P, config=SimConfig(control_dt=0.002, substeps=10))
    for _ in range(restarts):
        sim.restart()
    q = np.array([0.225, height, theta, 20.0, 5.0, 0.0, np.pi / 2, 0.0, 0.3, 0.0, 0.3])
    _place(sim, q, np.zeros(11))
    return sim


def test_board_dropped_on_its_wheels_does_not_bounce():
    sim = _board_only(0.0, P.ground_clearance + 0.1)
    heights, landed = [], False
    for _ in range(200):
        sim.step(np.zeros(5))
        h = sim.wheel_heights().min()
        landed = landed or h < 1e-3
        if landed:
            heights.append(h)
    assert landed
    assert max(heights) < 2e-3  # it stays down
    assert abs(sim.bodies["board"].velocity.y) < 1e-2


@pytest.mark.parametrize("restarts", [0, 2])
def test_tail_strike_bounces_with_the_restitution(restarts):
    """Also after restart(): the strike's record hangs on a collision handler of the space."""
    sim = _board_only(np.radians(40), 0.5, restarts)
    board = sim.bodies["board"]
    half = P.deck_length / 2

    def tail_vy():
        return board.velocity_at_local_point((-half, 0)).y

    before = None
    for _ in range(400):
        v = tail_vy()
        sim.step(np.zeros(5))
        if v < 0 < tail_vy():  # the tail's vertical velocity reversed: it struck
            before, after = v, tail_vy()
            break
    assert before is not None and before < -1.0
    assert after / -before == pytest.approx(P.tail_restitution, rel=0.1)
    # the strike is recorded even though the tail is off the ground again
    assert sim.deck_strikes == {"tail": True, "nose": False}
    sim.step(np.zeros(5))
    assert sim.deck_strikes == {"tail": False, "nose": False}


def test_contact_materials_carry_the_model_numbers():
    sim = OllieSim()
    ground = [s for s in sim.space.shapes if s.body.body_type == s.body.STATIC]
    assert len(ground) == 2  # flat ground: two collinear segments meeting at the edge
    for foot in sim.feet:
        assert foot.friction * sim.grip.friction == pytest.approx(P.foot_friction)
        assert foot.elasticity * sim.grip.elasticity == 0.0  # feet land inelastically
    for g in ground:
        for end in sim.deck_ends:
            assert end.elasticity * g.elasticity == pytest.approx(P.tail_restitution)
            assert end.friction * g.friction == 0.0  # frictionless tail and nose
        for wheel in sim.wheels:
            assert wheel.elasticity * g.elasticity == 0.0 and wheel.friction * g.friction == 0.0


@pytest.mark.parametrize("push_ratio,slides", [(0.6, False), (1.3, True)])
def test_foot_on_deck_sticks_below_mu_n_and_slides_above(push_ratio, slides):
    """A foot with the simulator's materials on a deck, pushed sideways by push_ratio*mu*N."""
    import pymunk

    sim = OllieSim()
    space = pymunk.Space()
    space.gravity = (0, -P.gravity)
    space.iterations = sim.config.iterations
    deck = pymunk.Segment(space.static_body, (-1, 0), (1, 0), 0.0)
    deck.friction, deck.elasticity = sim.grip.friction, 0.0
    mass = 7.3
    foot_body = pymunk.Body(mass, pymunk.moment_for_circle(mass, 0, 0.01))
    foot_body.position = (0, 0.01)
    foot = pymunk.Circle(foot_body, 0.01)
    foot.friction, foot.elasticity = sim.feet[0].friction, 0.0
    space.add(deck, foot_body, foot)
    for _ in range(50):  # settle
        space.step(1e-3)
    push = push_ratio * P.foot_friction * mass * P.gravity
    for _ in range(200):
        foot_body.apply_force_at_local_point((push, 0))
        foot_body.torque = 0
        foot_body.angular_velocity = 0  # a sole does not roll
        space.step(1e-3)
    speed = foot_body.velocity.x
    if slides:
        expected = (push - P.foot_friction * mass * P.gravity) / mass * 0.2
        assert speed == pytest.approx(expected, rel=0.05)
    else:  # pymunk's iterative friction creeps a little; sliding would reach 0.46 m/s
        assert abs(speed) < 0.02


def test_a_sticking_foot_pins_its_foot_point_while_the_leg_turns():
    """The model's sticking foot holds its foot point on the deck; so must the simulator's.

    Over OD's sticking phases the back lower leg turns 3-5 rad/s relative to
    the deck. A foot that were a circle of radius r would roll, its foot point
    sliding at r times that spin; a point foot does not slide at all.
    """
    from ollie_env.ground import Ground

    od = ReferenceMotion.load(RIGID_REFERENCES / "od.npz")  # the rigid-wheeled roll-off OD
    sim = OllieSim(
        SkaterParams.from_dict(od.meta["params"]), Ground.from_settings(od.meta["settings"])
    )
    foot_c = list(od["contact_names"]).index("back_foot")
    board_i, leg_i = od.body("board"), od.body("back_lower_leg")
    checked = 0
    for k in range(od.nodes - 1):
        slip = np.abs(od["contact_slip"][k : k + 2, foot_c]).max()
        load = np.linalg.norm(od["contact_force"][k : k + 2, foot_c], axis=1).min()
        spin = od["body_omega"][k, leg_i] - od["body_omega"][k, board_i]
        if slip > 1e-6 or load < 100.0 or abs(spin) < 3.0:
            continue
        sim.restart()
        sim.set_state_from_reference(od, k)
        sim.step(od["u"][k], float(od["t"][k + 1] - od["t"][k]))
        board, foot = sim.bodies["board"], sim.feet[0]
        point = foot.body.local_to_world(foot.offset)
        rel = foot.body.velocity_at_world_point(point) - board.velocity_at_world_point(point)
        # a 1 cm foot circle slides its foot point 0.02-0.05 m/s here
        assert abs(rel.dot(board.rotation_vector)) < 2e-3, k
        checked += 1
    assert checked >= 10  # the reference has such nodes (15 today)


def test_physics_rate_pd_tracks_tighter_than_control_rate(so):
    """Stiff gains are stable at the physics rate and track the reference better."""
    from ollie_env.control import PHYSICS_RATE_GAINS, TrackingGains
    from ollie_env.replay import replay

    board = so.body("board")

    def board_rms(run):
        err = np.linalg.norm(run.body_pos[:, 0] - so["body_pos"][:, board], axis=1)
        return float(np.sqrt(np.mean(err**2)))

    control = replay(so, TrackingGains())
    physics = replay(so, PHYSICS_RATE_GAINS)
    stiff = PHYSICS_RATE_GAINS
    stiff_at_control_rate = replay(
        so, TrackingGains(stiff.hinge_kp, stiff.hinge_kd, stiff.leg_kp, stiff.leg_kd)
    )
    assert board_rms(physics) < 0.75 * board_rms(control)
    assert board_rms(stiff_at_control_rate) > board_rms(physics)


def test_c_api_fast_path_is_bit_identical_to_the_properties(so):
    states = []
    for fast in (True, False):
        sim = OllieSim()
        sim.fast = fast
        sim.set_state_from_reference(so, 0)
        for k in range(so.nodes - 1):
            sim.step(so["u"][k] * 1.05, so["t"][k + 1] - so["t"][k])
        states.append(sim.body_state())
    for key in states[0]:
        np.testing.assert_array_equal(states[0][key], states[1][key])


def _perturbed_run(sim, ref, node, seed, steps=30):
    """State rows after each of ``steps`` control steps of efforts near the reference's."""
    sim.set_state_from_reference(ref, node)
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(node, node + steps):
        sim.step(ref["u"][k] * (1 + 0.3 * rng.standard_normal(5)), ref["t"][k + 1] - ref["t"][k])
        rows.append(sim.state_rows())
    return np.array(rows)


@pytest.mark.parametrize(
    "config", [SimConfig(substeps=10, iterations=20), ENV_SIM_CONFIG], ids=["tree", "hash"]
)
def test_a_restarted_simulator_is_bit_identical_to_a_new_one(so, config):
    """Cached contacts, joint warm starts and bias velocities do not outlive restart()."""
    reused = OllieSim(config=config)
    for seed, node in enumerate((0, 2, 8, 0, 20)):
        _perturbed_run(reused, so, (node + 13) % 25, seed + 100)  # a different episode first
        reused.restart()
        expected = _perturbed_run(OllieSim(config=config), so, node, seed)
        np.testing.assert_array_equal(_perturbed_run(reused, so, node, seed), expected)


def test_state_rows_match_the_body_properties(so):
    sim = OllieSim()
    sim.set_state_from_reference(so, 30)
    sim.step(so["u"][30])
    assert sim._reader is not None  # the direct batch read is in use on this pymunk
    rows = np.array(sim.state_rows())
    for i, name in enumerate(BODY_NAMES):
        body = sim.bodies[name]
        expected = [*body.position, body.angle, *body.velocity, body.angular_velocity]
        assert rows[i].tolist() == expected
    sim._reader = None  # pymunk.batch's public call, the fallback
    assert sim.state_rows() == rows.tolist()
    sim._batch = None  # one C call per body, the last resort
    assert sim.state_rows() == rows.tolist()


@pytest.mark.parametrize("manoeuvre", ["SO", "OD"])
def test_contact_reach_of_the_slop_makes_every_zero_gap_contact_touch(manoeuvre):
    """A reference's closed contacts (zero gap: wheels on the ground, feet on the
    deck) are open for Chipmunk unless the shapes reach the slop past them."""
    from ollie_env.sim_build import COLLISION_SLOP

    # the rigid-wheel references (a compliant wheel touches where its spring is compressed)
    ref = ReferenceMotion.load(RIGID_REFERENCES / f"{manoeuvre.lower()}.npz")
    params = SkaterParams.from_dict(ref.meta["params"])
    names = [str(n) for n in ref["contact_names"]]
    contacts = ("back_wheel", "front_wheel", "back_foot", "front_foot")

    def touching_share(reach: float) -> float:
        sim = OllieSim(
            params, Ground.from_settings(ref.meta["settings"]), SimConfig(contact_reach=reach)
        )
        hits = total = 0
        for k in range(ref.nodes):
            sim.restart()
            sim.set_state_from_reference(ref, k)
            touching = sim.touching()
            for name in contacts:
                if abs(ref["contact_gap"][k, names.index(name)]) < 1e-9:
                    total += 1
                    hits += touching[name]
        assert total > 50
        return hits / total

    assert touching_share(COLLISION_SLOP) == 1.0
    assert touching_share(0.0) < 0.6  # today's default: many closed contacts open
    with pytest.raises(ValueError, match="contact_reach"):
        SimConfig(contact_reach=-1e-4)


class _Point:
    def __init__(self, at):
        self.point_a = self.point_b = at


class _Arbiter:
    """The parts of a pymunk arbiter that the deck-end callback reads."""

    def __init__(self, shapes, at, normal):
        self.shapes, self.normal = shapes, pymunk.Vec2d(*normal)
        self.contact_point_set = types.SimpleNamespace(points=[_Point(at)])
        self.process_collision = True


@pytest.mark.parametrize("arbiter_normal", [(0.0, -1.0), (0.0, 1.0)])
@pytest.mark.parametrize(
    ("tail_vy", "skipped"), [(2.0, True), (0.02, True), (0.005, False), (-5.7, False)]
)
def test_a_deck_end_leaving_the_ground_takes_no_push(tail_vy, skipped, arbiter_normal):
    """Judged along the ground's outward normal, whichever way the arbiter's points.

    Chipmunk's normal turns over once a fast deck end sinks past its circle's
    centre; an approaching tail read as leaving would fall through the ground.
    """
    sim = _board_only(0.0, 0.5)
    deck, ground = sim.deck_ends[0], sim._shapes[0]
    assert ground.collision_type == _GROUND_TYPE and deck.collision_type == _DECK_TYPE
    board = sim.bodies["board"]
    board.velocity, board.angular_velocity = (0.0, tail_vy), 0.0
    at = board.local_to_world(deck.offset)
    for shapes in ((deck, ground), (ground, deck)):
        arbiter = _Arbiter(shapes, at, arbiter_normal)
        skip_leaving_deck_end(arbiter, sim.space, None)
        assert arbiter.process_collision is not skipped
