"""Each complementarity building block on a tiny problem solved by IPOPT."""

import casadi as ca
import numpy as np
import pytest

from trajopt.formulation import contacts

G = 9.81


def _solve(x, f, g, lbx, ubx, lbg, ubg, x0):
    solver = ca.nlpsol(
        "tiny",
        "ipopt",
        {"x": x, "f": f, "g": g},
        {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.tol": 1e-10,
            "ipopt.bound_relax_factor": 0.0,
        },
    )
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    assert solver.stats()["success"], solver.stats()["return_status"]
    return np.asarray(sol["x"]).ravel()


def test_dropped_block_lands_and_stays_without_bouncing():
    n, dt, m, y0 = 40, 0.02, 1.0, 0.5
    y, v, force = ca.SX.sym("y", n), ca.SX.sym("v", n), ca.SX.sym("F", n - 1)
    g = [y[0] - y0, v[0]]
    for k in range(n - 1):
        g += [v[k + 1] - v[k] - dt * (force[k] / m - G), y[k + 1] - y[k] - dt * v[k + 1]]
    products = contacts.unilateral_contact(y[1:], force)[0]
    x = ca.vertcat(y, v, force)
    sol = _solve(
        x,
        1e3 * ca.sum1(products),
        ca.vertcat(*g),
        [0] * n + [-50] * n + [0] * (n - 1),
        [10] * n + [50] * n + [100] * (n - 1),
        0,
        0,
        np.concatenate([np.full(n, y0), np.zeros(2 * n - 1)]),
    )
    ys, vs, fs = sol[:n], sol[n : 2 * n], sol[2 * n :]
    touch = int(np.argmax(ys < 1e-7))
    assert 0 < touch < n - 5
    # free fall before touchdown, no contact force
    assert np.allclose(fs[: touch - 1], 0, atol=1e-6)
    # on the ground after, at rest, carrying the weight: no bounce
    assert np.allclose(ys[touch:], 0, atol=1e-7)
    assert np.allclose(vs[touch + 1 :], 0, atol=1e-6)
    assert np.allclose(fs[touch + 1 :], m * G, rtol=1e-5)


def test_sliding_block_decelerates_at_mu_g_then_sticks():
    n, dt, m, mu, v0 = 60, 0.01, 2.0, 0.78, 2.0
    normal = m * G
    v = ca.SX.sym("v", n)
    fp, fm = ca.SX.sym("fp", n - 1), ca.SX.sym("fm", n - 1)
    sp, sm = ca.SX.sym("sp", n - 1), ca.SX.sym("sm", n - 1)
    g = [v[0] - v0]
    for k in range(n - 1):
        g.append(v[k + 1] - v[k] - dt * (fp[k] - fm[k]) / m)
        g.append(v[k + 1] - (sp[k] - sm[k]))  # slip after the step
    cone = contacts.friction_cone(mu, normal, fp, fm)
    products = contacts.coulomb_friction(mu, normal, fp, fm, sp, sm)
    x = ca.vertcat(v, fp, fm, sp, sm)
    nf = n - 1
    sol = _solve(
        x,
        1e2 * sum(ca.sum1(p) for p in products),
        ca.vertcat(*g, cone),
        [-10] * n + [0] * 4 * nf,
        [10] * n + [1e3] * 4 * nf,
        [0] * (2 * nf + 1) + [0] * nf,
        [0] * (2 * nf + 1) + [np.inf] * nf,
        np.concatenate([np.full(n, v0), np.zeros(4 * nf)]),
    )
    vs = sol[:n]
    friction = sol[n : n + nf] - sol[n + nf : n + 2 * nf]
    stop = int(np.argmax(vs < 1e-6))
    expected_stop = v0 / (mu * G) / dt
    assert abs(stop - expected_stop) <= 1.0
    # while sliding forward, friction on the block points backward, on the cone
    assert np.allclose(friction[: stop - 1], -mu * normal, rtol=1e-5)
    # then it sticks: no slip, no friction needed
    assert np.allclose(vs[stop:], 0, atol=1e-6)
    assert np.allclose(friction[stop:], 0, atol=1e-5)


def test_friction_sign_opposes_backward_slip():
    mu, normal = 0.5, 10.0
    # slipping backward (slip_neg > 0): friction must be +mu N (forward)
    fp, fm = ca.SX.sym("fp"), ca.SX.sym("fm")
    products = contacts.coulomb_friction(mu, normal, fp, fm, 0.0, 0.3)
    f = sum(products)
    sol = _solve(
        ca.vertcat(fp, fm),
        f,
        contacts.friction_cone(mu, normal, fp, fm),
        [0, 0],
        [100, 100],
        [0],
        [np.inf],
        [1.0, 1.0],
    )
    assert sol[0] - sol[1] == pytest.approx(mu * normal, rel=1e-6)


def test_hard_stop_holds_a_pushed_joint_at_its_limit():
    n, dt, m, push, upper = 40, 0.01, 1.0, 5.0, 0.45
    r, v = ca.SX.sym("r", n), ca.SX.sym("v", n)
    out, inward = ca.SX.sym("out", n - 1), ca.SX.sym("in", n - 1)
    g = [r[0] - 0.4, v[0]]
    for k in range(n - 1):
        g += [
            v[k + 1] - v[k] - dt * (push + out[k] - inward[k]) / m,
            r[k + 1] - r[k] - dt * v[k + 1],
        ]
    products = contacts.hard_stop(r[1:], 0.0, upper, out, inward)
    x = ca.vertcat(r, v, out, inward)
    sol = _solve(
        x,
        1e3 * sum(ca.sum1(p) for p in products),
        ca.vertcat(*g),
        [0] * n + [-10] * n + [0] * 2 * (n - 1),
        [upper] * n + [10] * n + [1e3] * 2 * (n - 1),
        0,
        0,
        np.concatenate([np.full(n, 0.4), np.zeros(3 * n - 2)]),
    )
    rs, inward_force = sol[:n], sol[3 * n - 1 :]
    hit = int(np.argmax(rs > upper - 1e-7))
    assert 0 < hit < n - 3
    assert np.allclose(rs[hit:], upper, atol=1e-7)
    # the stop first absorbs the joint's momentum, then balances the push
    assert inward_force[hit] > push
    assert np.allclose(inward_force[hit + 1 :], push, rtol=1e-5)
    assert np.allclose(sol[2 * n : 3 * n - 1], 0, atol=1e-6)  # the lower stop never pushes


def _ground_under(x_point: float, ground_guess: float) -> float:
    """Solve the step-ground complementarity for a fixed point; return its ground."""
    ahead, behind, ground = ca.SX.sym("a"), ca.SX.sym("b"), ca.SX.sym("h")
    split, products = contacts.step_ground(x_point, 1.2, 0.36, 0.0, ahead, behind, ground)
    sol = _solve(
        ca.vertcat(ahead, behind, ground),
        sum(products),
        split,
        [0, 0, 0],
        [10, 10, 0.36],
        [0],
        [0],
        [0.1, 0.1, ground_guess],
    )
    return float(sol[2])


@pytest.mark.parametrize("x_point,expected", [(0.5, 0.36), (1.19, 0.36), (1.21, 0.0), (2.0, 0.0)])
def test_step_ground_picks_the_level_under_the_point(x_point, expected):
    assert _ground_under(x_point, 0.18) == pytest.approx(expected, abs=1e-6)


def test_step_edge_is_unambiguous():
    """Exactly at the edge the ground is one level or the other, never in between."""
    level = _ground_under(1.2, 0.2)
    assert min(abs(level), abs(level - 0.36)) < 1e-6


def test_impact_reverses_normal_velocity_with_restitution_through_mass_matrix():
    m, inertia, half, theta, e = 2.0, 2.0 * 0.8**2 / 12, 0.4, 0.47, 0.6
    mass = np.diag([m, m, inertia])
    jac = np.array([[0.0, 1.0, -half * np.cos(theta)]])
    before = np.array([0.3, -0.8, 4.0])  # falling and spinning nose-up: tail approaches
    after, impulse = contacts.restitution_impulse(mass, jac, before, e)
    after, impulse = np.asarray(after).ravel(), float(impulse)
    assert (jac @ before).item() < 0 and impulse > 0
    assert (jac @ after).item() == pytest.approx(-e * (jac @ before).item())
    # momentum change equals the impulse through the contact Jacobian
    assert mass @ (after - before) == pytest.approx(jac.ravel() * impulse)
    # the board's spin changes (the paper's eq. 7 leaves it untouched)
    assert after[2] < before[2]
    assert after[0] == pytest.approx(before[0])  # frictionless tail: no horizontal change
