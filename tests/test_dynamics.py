"""Equations of motion: checks that fail when a sign, a mass or a length is wrong."""

import numpy as np
import pytest

from ollie_env import kinematics as kin
from ollie_env.model import NQ, SkaterParams
from trajopt.formulation.dynamics import eom_functions, euler_lagrange_residual, forward_dynamics

P = SkaterParams()
STAND = np.array([0.225, 0.09, 0.0, 0.2, 0.84, 0.05, 1.5, 0.1, 0.3, -0.1, 0.25])


def _rk4_flight(q, dq, dt, steps):
    def f(state):
        return np.concatenate([state[NQ:], forward_dynamics(P, state[:NQ], state[NQ:])])

    x = np.concatenate([q, dq])
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x[:NQ], x[NQ:]


def test_body_by_body_residual_is_the_euler_lagrange_residual():
    """The transcription's form equals the Lagrangian's own derivatives, forces included."""
    rng = np.random.default_rng(7)
    fast, reference = eom_functions(P)["residual"], euler_lagrange_residual(P)
    for _ in range(5):
        args = [rng.normal(scale=2.0, size=s.shape) for s in reference.sx_in()]
        expected = np.asarray(reference(*args)).ravel()
        got = np.asarray(fast(*args)).ravel()
        assert np.abs(expected).max() > 10  # a real residual, not zeros
        assert got == pytest.approx(expected, rel=1e-10, abs=1e-9)
    # and the mass matrix is the Hessian of the kinetic energy in the velocities
    q = rng.normal(size=NQ)
    mass = np.asarray(eom_functions(P)["mass_matrix"](q))
    energy = eom_functions(P)["energy"]
    dq = rng.normal(size=NQ)
    assert 0.5 * dq @ mass @ dq == pytest.approx(float(energy(q, dq)[0]), rel=1e-12)


def test_energy_is_conserved_in_unforced_flight():
    energy = eom_functions(P)["energy"]
    dq = np.array([1.0, 2.0, 5.0, 0.5, 3.0, -2.0, 4.0, 6.0, 0.5, -5.0, -0.4])
    e0 = sum(float(v) for v in energy(STAND, dq))
    q1, dq1 = _rk4_flight(STAND, dq, 1e-3, 200)
    e1 = sum(float(v) for v in energy(q1, dq1))
    assert abs(e1 - e0) < 1e-6 * abs(e0)
    assert not np.allclose(q1, STAND)  # it did move


def test_mass_matrix_symmetric_positive_definite_and_board_decoupled():
    mass = np.asarray(eom_functions(P)["mass_matrix"](STAND))
    assert np.allclose(mass, mass.T)
    assert np.linalg.eigvalsh(mass).min() > 0
    assert np.allclose(mass[:3, 3:], 0)
    assert np.allclose(np.diag(mass)[:3], [P.deck_mass, P.deck_mass, P.board_inertia])
    # translating the whole rider: the x-x entry is the rider's mass
    assert mass[3, 3] == pytest.approx(P.rider_mass)


def test_single_board_matches_hand_derived_equations():
    theta = 0.3
    q = STAND.copy()
    q[2] = theta
    g_back = 250.0  # N, vertical, on the back wheel
    dq = np.zeros(NQ)
    dq[2] = 4.0  # spinning board: no velocity terms for a free rigid body
    ddq = forward_dynamics(P, q, dq, wheel=np.array([g_back, 0.0]))
    # wheel contact point relative to the deck centre
    rx = -P.wheelbase / 2 * np.cos(theta) + P.ground_clearance * np.sin(theta)
    assert ddq[0] == pytest.approx(0.0, abs=1e-9)
    assert ddq[1] == pytest.approx(g_back / P.deck_mass - P.gravity)
    assert ddq[2] == pytest.approx(rx * g_back / P.board_inertia)


def test_foot_force_pair_conserves_momentum():
    """A foot-deck force acts equally and oppositely at one point: no net force or torque."""
    f = eom_functions(P)
    feet = np.array([[30.0, -20.0], [400.0, 300.0]])  # (tangential, normal) per foot
    gen = -np.asarray(
        f["residual"](
            STAND, np.zeros(NQ), np.zeros(NQ), np.zeros(5), np.zeros(2), feet, np.zeros(2)
        )
    ).ravel()
    gen -= -np.asarray(
        f["residual"](
            STAND,
            np.zeros(NQ),
            np.zeros(NQ),
            np.zeros(5),
            np.zeros(2),
            np.zeros((2, 2)),
            np.zeros(2),
        )
    ).ravel()
    # net horizontal and vertical force on board + rider: zero
    assert gen[0] + gen[3] == pytest.approx(0.0, abs=1e-9)
    assert gen[1] + gen[4] == pytest.approx(0.0, abs=1e-9)
    # the board feels the opposite of the foot force along the deck normal
    e_s, n_s = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    total = feet[0].sum() * e_s + feet[1].sum() * n_s
    assert gen[:2] == pytest.approx(-total)


def test_gravity_only_gives_free_fall():
    ddq = forward_dynamics(P, STAND, np.zeros(NQ))
    assert ddq[1] == pytest.approx(-P.gravity)
    assert ddq[4] == pytest.approx(-P.gravity, rel=1e-9)
    assert np.allclose(ddq[[0, 2, 3, 5, 6, 7, 8, 9, 10]], 0, atol=1e-9)


def test_feet_kinematics():
    q = STAND.copy()
    fb, ff = (np.asarray(v).ravel() for v in kin.feet(q, P))
    hip_b = q[3:5] - 0.5 * P.pelvis_length * np.array([np.cos(q[5]), np.sin(q[5])])
    assert np.linalg.norm(fb - hip_b) == pytest.approx(q[8] + P.lower_leg_length)
    out = kin.evaluate(P, q[None, :])
    assert out["feet"][0, 1] == pytest.approx(ff)
