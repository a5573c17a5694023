"""A diverging unscheduled stage is abandoned: the iteration callback stops IPOPT."""

from __future__ import annotations

import casadi as ca
import numpy as np

from trajopt.solver.nlp import Progress


def test_progress_callback_stops_ipopt_once_jp_exceeds_the_limit():
    x = ca.SX.sym("x", 2)
    # "J_P" of this toy problem: the first variable, which IPOPT takes from -1.2 to 1
    # along Rosenbrock's valley in some 20 iterations
    jp = ca.Function("J_P", [x], [x[0]])
    callback = Progress("watch", 2, 0, 0, jp, np.zeros(0), np.zeros(0), None, 1, abort_jp=0.0)
    nlp = {"x": x, "f": (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2}
    opts = {"iteration_callback": callback, "ipopt.print_level": 0, "print_time": False}
    solver = ca.nlpsol("toy", "ipopt", nlp, opts)
    sol = solver(x0=[-1.2, 1.0])
    assert solver.stats()["return_status"] == "User_Requested_Stop"
    assert callback.aborted
    assert 0.0 < float(sol["x"][0]) < 1.0 - 1e-3  # stopped on the way, not at the optimum


def test_progress_callback_without_a_limit_lets_ipopt_finish():
    x = ca.SX.sym("x", 2)
    jp = ca.Function("J_P", [x], [x[0]])
    callback = Progress("watch", 2, 0, 0, jp, np.zeros(0), np.zeros(0), None, 1)
    nlp = {"x": x, "f": (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2}
    opts = {"iteration_callback": callback, "ipopt.print_level": 0, "print_time": False}
    solver = ca.nlpsol("toy", "ipopt", nlp, opts)
    sol = solver(x0=[-1.2, 1.0])
    assert solver.stats()["success"] and not callback.aborted
    np.testing.assert_allclose(np.asarray(sol["x"]).ravel(), [1.0, 1.0], atol=1e-6)
