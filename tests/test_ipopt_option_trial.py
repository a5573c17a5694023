"""benchmarks/ipopt_option_trial.py: options reach the stages of the named
modes only; bad arguments exit with a message."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from trajopt.solver import solve as solve_module
from trajopt.solver.stages import SCHEDULED_STAGES, UNSCHEDULED_STAGES, stage_mode

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "ipopt_option_trial", ROOT / "benchmarks/ipopt_option_trial.py"
)
trial = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(trial)


def test_parse_option_reads_numbers_and_words():
    assert trial.parse_option("max_iter=7") == ("ipopt.max_iter", 7)
    assert trial.parse_option("tol=1e-4") == ("ipopt.tol", 1e-4)
    assert trial.parse_option("hessian_approximation=limited-memory") == (
        "ipopt.hessian_approximation",
        "limited-memory",
    )
    for bad in ("tol", "=3", "tol="):
        with pytest.raises(ValueError):
            trial.parse_option(bad)


def test_install_adds_the_options_to_the_named_modes_only(monkeypatch):
    monkeypatch.setattr(solve_module, "ipopt_options", solve_module.ipopt_options)
    trial.install({"coulomb"}, {"ipopt.hessian_approximation": "limited-memory"})
    stages = (*SCHEDULED_STAGES, *UNSCHEDULED_STAGES)
    assert {stage_mode(s) for s in stages} == {"smooth", "coulomb", "unscheduled"}
    for stage in stages:
        opts = solve_module.ipopt_options(stage, warm=True)
        lbfgs = opts.get("ipopt.hessian_approximation") == "limited-memory"
        assert lbfgs == (stage_mode(stage) == "coulomb")
        assert opts["ipopt.linear_solver"] == "mumps"  # the rest as before


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--modes", "coulomb", "--option", "tol=1"], "after '--'"),
        (["--modes", "coulom", "--option", "tol=1", "--", "solve"], "unknown"),
        (["--modes", "coulomb", "--option", "tol", "--", "solve"], "NAME=VALUE"),
        (["--modes", "coulomb", "--", "solve"], "at least one"),
    ],
)
def test_bad_arguments_exit_with_a_message(argv, message):
    with pytest.raises(SystemExit, match=message):
        trial.main(argv)
