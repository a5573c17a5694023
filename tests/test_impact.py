"""The whole-system impact map: small cases with hand solutions, the model, the simulator."""

import numpy as np
import pytest

from ollie_env import kinematics as kin
from ollie_env.ground import Ground
from ollie_env.model import SkaterParams
from ollie_env.reference import ReferenceMotion, shipped_reference_path
from ollie_env.sim import OllieSim, SimConfig
from tests.helpers import PREVIOUS_SO
from trajopt.formulation import contacts
from trajopt.formulation.dynamics import eom_functions
from trajopt.formulation.impact import FOOT_ROWS, TAIL_ROW, contact_rows, model_impact, solve_impact

BAR_MASS, BAR_LENGTH, POINT_MASS, E = 2.0, 0.8, 7.0, 0.6


def bar_with_point_mass(a: float):
    """A level bar (x, y, theta) and a point mass (x, y) on it at ``a`` along the bar.

    Rows: the bar's left end against the ground, then the mass against the bar
    (normal: the mass's height above the bar point under it; tangential: slip).
    """
    inertia = BAR_MASS * BAR_LENGTH**2 / 12
    mass = np.diag([BAR_MASS, BAR_MASS, inertia, POINT_MASS, POINT_MASS])
    jn = np.array(
        [
            [0.0, 1.0, -BAR_LENGTH / 2, 0.0, 0.0],  # left end's height
            [0.0, -1.0, -a, 0.0, 1.0],  # mass above the bar point (theta = 0)
        ]
    )
    jt = np.array([[-1.0, 0.0, 0.0, 1.0, 0.0]])
    return mass, jn, jt, inertia


def hand_solution_with_mass(a: float, v0: float):
    """Both falling at v0; the end bounces with E, the mass stays on the bar.

    Unknowns P (ground on the end), Q (bar on the mass) and the velocities
    after: bar vy, omega, mass vy. Momentum: m dvy = P - Q, I dw = -L/2 P - a Q
    (Q pushes the bar down at a), M dvm = Q; the end leaves at E v0; the mass
    moves with the bar point under it: vm = vy + a w.
    """
    _, _, _, inertia = bar_with_point_mass(a)
    half = BAR_LENGTH / 2
    # x = [vy, w, vm, P, Q]
    A = np.array(
        [
            [BAR_MASS, 0, 0, -1, 1],
            [0, inertia, 0, half, a],
            [0, 0, POINT_MASS, 0, -1],
            [1, -half, 0, 0, 0],
            [1, a, -1, 0, 0],
        ]
    )
    b = np.array([-BAR_MASS * v0, 0.0, -POINT_MASS * v0, E * v0, 0.0])
    return np.linalg.solve(A, b)


@pytest.mark.parametrize("a", [-0.3, 0.0, 0.1])
def test_bar_striking_the_ground_shares_the_impulse_with_a_resting_mass(a):
    v0 = 2.0
    vy, w, vm, P, Q = hand_solution_with_mass(a, v0)
    assert P > 0 and Q > 0  # both contacts push: the mass takes part
    mass, jn, jt, _ = bar_with_point_mass(a)
    before = np.array([0.0, -v0, 0.0, 0.0, -v0])
    sol = solve_impact(mass, jn, jt, before, np.array([True, True]), np.array([E, 0.0]), mu=0.5)
    assert sol.dq_after == pytest.approx([0.0, vy, w, 0.0, vm], abs=1e-12)
    assert sol.normal == pytest.approx([P, Q], rel=1e-12)
    assert sol.modes == ("active", "stick")
    energy = [0.5 * v @ mass @ v for v in (before, sol.dq_after)]
    assert energy[1] < energy[0]


def test_a_mass_lifted_clear_leaves_the_bar_alone_board_only_result():
    v0, a = 2.0, 0.0
    mass, jn, jt, inertia = bar_with_point_mass(a)
    before = np.array([0.0, -v0, 0.0, 0.0, -v0])
    sol = solve_impact(mass, jn, jt, before, np.array([True, False]), np.array([E, 0.0]), mu=0.5)
    half = BAR_LENGTH / 2
    impulse = (1 + E) * v0 / (1 / BAR_MASS + half**2 / inertia)  # by hand
    assert sol.normal == pytest.approx([impulse, 0.0])
    assert sol.dq_after[3:] == pytest.approx(before[3:])  # the mass does not feel it
    assert sol.dq_after[1] - half * sol.dq_after[2] == pytest.approx(E * v0)
    # the optimiser's board-only block gives the same board velocities
    board_after, board_impulse = contacts.restitution_impulse(
        mass[:3, :3], jn[:1, :3], before[:3], E
    )
    assert np.ravel(np.asarray(board_after)) == pytest.approx(sol.dq_after[:3])
    assert float(board_impulse) == pytest.approx(impulse)


def strike_state():
    """An SO reference whose front foot rests on the deck at its strike (the
    shipped one's is lifted off there): (params, q, dq before)."""
    ref = ReferenceMotion.load(PREVIOUS_SO)
    p = SkaterParams.from_dict(ref.meta["params"])
    k = int(ref["impact_nodes"][0])
    return p, ref["q"][k], ref["dq"][k]


@pytest.mark.parametrize("seed", range(6))
def test_a_foot_closed_at_the_strike_is_never_driven_into_the_deck(seed):
    """The rider's joints swing at random; the closed foot ends on or leaving the deck."""
    p, q, dq = strike_state()
    rng = np.random.default_rng(seed)
    dq = dq.copy()
    dq[3:] += rng.normal(0.0, 1.0, size=dq.size - 3)
    height, jn, _ = (np.asarray(v) for v in contact_rows(p)(q))
    closed_feet = [i for i in FOOT_ROWS if abs(height.ravel()[i]) < 1e-4]
    assert closed_feet, "the previous SO strike has a foot on the deck"
    sol = model_impact(p, q, dq)
    vn = jn @ sol.dq_after
    for i in closed_feet:
        assert vn[i] >= -1e-9
        assert sol.normal[i] >= 0
        assert sol.normal[i] * vn[i] == pytest.approx(0.0, abs=1e-9)  # inelastic
    assert vn[TAIL_ROW] == pytest.approx(-p.tail_restitution * (jn @ dq)[TAIL_ROW])
    mass = np.asarray(eom_functions(p)["mass_matrix"](q))
    assert sol.dq_after @ mass @ sol.dq_after <= dq @ mass @ dq


@pytest.mark.parametrize("manoeuvre", ["SO", "RO", "OU"])
def test_simulator_leaves_the_strike_as_the_reference_says(manoeuvre):
    """From the reference's pre-impact state, one physics step of the simulator."""
    ref = ReferenceMotion.load(shipped_reference_path(manoeuvre))
    p = SkaterParams.from_dict(ref.meta["params"])
    k = int(ref["impact_nodes"][0])
    config = SimConfig()
    sim = OllieSim(p, Ground.from_settings(ref.meta["settings"]), config)
    sim.set_state_from_reference(ref, k)
    sim.step(ref["u"][k], config.physics_dt)
    board = ref.body("board")
    state = sim.body_state()
    expected_v = ref["impact_body_vel"][0, 1, board]
    expected_w = ref["impact_body_omega"][0, 1, board]
    assert np.linalg.norm(state["vel"][0] - expected_v) <= 0.05 * np.linalg.norm(expected_v)
    assert abs(state["omega"][0] - expected_w) <= 0.05 * abs(expected_w)


def test_the_reference_impact_arrays_are_the_model_impact():
    """The exported impulses reproduce the velocity jump through the mass matrix."""
    ref = ReferenceMotion.load(shipped_reference_path("SO"))
    p = SkaterParams.from_dict(ref.meta["params"])
    k = int(ref["impact_nodes"][0])
    q = ref["q"][k]
    before, after = ref["impact_dq"][0]
    assert before == pytest.approx(ref["dq"][k])
    mass = np.asarray(eom_functions(p)["mass_matrix"](q))
    names = list(ref["contact_names"])
    generalised = np.zeros_like(before)
    points = kin.evaluate(p, q)
    owners = {"back_wheel": None, "front_wheel": None, "tail": None}
    for name in owners:
        point = points["ground"][0, names.index(name)]
        generalised += _board_force(q, point, ref["impact_impulse"][0, names.index(name)])
    for j, name in enumerate(("back_foot", "front_foot")):
        generalised += _foot_force(p, q, j, ref["impact_impulse"][0, names.index(name)])
    assert mass @ (after - before) == pytest.approx(generalised, abs=1e-6)


def _board_force(q, point, force):
    rel = point - q[:2]
    out = np.zeros(q.size)
    out[:3] = [force[0], force[1], rel[0] * force[1] - rel[1] * force[0]]
    return out


def _foot_force(p, q, j, force):
    """Generalised impulse of ``force`` on foot ``j`` and its opposite on the board there."""
    import casadi as ca

    qs = ca.SX.sym("q", q.size)
    foot = kin.feet(qs, p)[j]
    jac = np.asarray(ca.Function("j", [qs], [ca.jacobian(foot, qs)])(q))
    point = np.asarray(ca.Function("f", [qs], [foot])(q)).ravel()
    return jac.T @ force - _board_force(q, point, force)


def test_the_nlp_impact_rows_vanish_at_the_exact_impact_of_the_guess():
    """The NLP's impact block and the exact LCP solver state the same law."""
    import casadi as ca

    from trajopt.formulation.problem import transcribe
    from trajopt.formulation.settings import build_settings
    from trajopt.solver.guess import initial_guess

    p, s = build_settings("SO", {})
    prob = transcribe(p, s)
    guess = initial_guess(p, s)  # its impact variables: model_impact at the guess's strike
    x = prob.variables.pack(guess)
    names = ("impact_momentum", "impact_tail", "impact_slip_split")
    rows = [expr for name, expr, _, _ in prob.constraints.groups if name in names]
    value = ca.Function("rows", [prob.variables.vector()], [ca.vertcat(*rows)])(x)
    assert np.abs(np.asarray(value)).max() < 1e-9
    products = ca.Function("p", [prob.variables.vector()], [prob.products["impact"]])(x)
    assert np.abs(np.asarray(products)).max() < 1e-6


@pytest.mark.parametrize("impact", ["system", "board", "paper"])
def test_every_impact_map_transcribes_with_the_same_derived_arrays(impact):
    from trajopt.formulation.problem import transcribe
    from trajopt.formulation.settings import build_settings
    from trajopt.solver.guess import initial_guess

    p, s = build_settings("SO", {"impact": impact})
    prob = transcribe(p, s)
    assert ("acc_pop" in prob.variables) == (impact == "paper")
    values = prob.with_derived(prob.variables.unpack(prob.variables.pack(initial_guess(p, s))))
    for name, shape in (("impact_dq", (11, 1)), ("impact_normal", (5, 1))):
        assert values[name].shape == shape and np.all(np.isfinite(values[name]))
