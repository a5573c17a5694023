"""IPOPT's BLAS runs on one thread unless the caller says otherwise, so that
a solve's round-off, and with it the solution, does not depend on the
machine's core count."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from trajopt.solver.nlp import SOLVER_BLAS_THREADS, pin_solver_threads

ROOT = Path(__file__).resolve().parents[1]

#: build an IPOPT solver through CompiledNLP.solver in a fresh process and
#: print the thread count of the OpenBLAS that the IPOPT plugin loaded
PROBE = """
import ctypes
import casadi as ca
from trajopt.solver.nlp import CompiledNLP
x = ca.SX.sym("x")
opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}
CompiledNLP(None, {"x": x, "f": (x - 1) ** 2}, None, None).solver(opts)(x0=0)
libs = [line.split()[-1] for line in open("/proc/self/maps") if "openblas" in line]
print(ctypes.CDLL(libs[0]).openblas_get_num_threads())
"""


def test_pin_sets_one_thread_where_unset(monkeypatch):
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    pin_solver_threads()
    assert os.environ["OPENBLAS_NUM_THREADS"] == SOLVER_BLAS_THREADS == "1"


def test_pin_keeps_the_callers_setting(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    pin_solver_threads()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "3"


def _threads_in_a_fresh_solver(env: dict[str, str]) -> int:
    done = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=ROOT, env=env, capture_output=True, text=True, check=True
    )
    return int(done.stdout.split()[-1])


def test_the_solvers_blas_runs_on_one_thread():
    unset = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")
    env = {k: v for k, v in os.environ.items() if k not in unset}
    assert _threads_in_a_fresh_solver(env) == 1
    if (os.cpu_count() or 1) > 1:  # the caller's own count still wins
        assert _threads_in_a_fresh_solver({**env, "OPENBLAS_NUM_THREADS": "2"}) == 2
