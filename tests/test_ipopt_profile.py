"""benchmarks/ipopt_profile.py: IPOPT's own output read into iterations,
regularised iterations and where the time went."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "ipopt_profile", ROOT / "benchmarks/ipopt_profile.py"
)
ipopt_profile = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ipopt_profile)

# lines of a real run's output (print level 5, timing statistics on)
OUTPUT = """\
iter    objective    inf_pr   inf_du lg(mu)  ||d||  lg(rg) alpha_du alpha_pr  ls
   0  1.0772128e+00 9.58e+01 4.40e+01   0.0 0.00e+00    -  0.00e+00 0.00e+00   0
   1  1.2606615e+01 9.16e+01 2.52e+02   0.7 6.10e+00   2.0 5.35e-01 4.41e-02f  1
   2  1.7947310e+01 8.31e+01 4.17e+02   1.2 6.15e+00    -  2.03e-01 9.22e-02f  1
   3r 4.6739236e+01 6.93e+01 8.68e+02   1.5 5.73e+00  -3.5 2.97e-01 1.67e-01f  1

Number of Iterations....: 3

OverallAlgorithm....................:      5.316 (sys:      0.920 wall:      6.236)
PDSystemSolverTotal.................:      3.742 (sys:      0.871 wall:      4.613)
 LinearSystemBackSolve..............:      0.077 (sys:      0.002 wall:      0.079)
Function Evaluations................:      1.171 (sys:      0.027 wall:      1.198)
"""


def test_the_output_is_read_into_iterations_and_wall_times():
    parsed = ipopt_profile.parse_output(OUTPUT)
    assert parsed["iterations"] == 3 and parsed["regularised"] == 2
    assert parsed["total"] == 6.236 and parsed["linear_solver"] == 4.613
    assert parsed["function_evals"] == 1.198


def test_the_table_sums_the_stages():
    row = {"stage": "stage 1", **ipopt_profile.parse_output(OUTPUT)}
    lines = ipopt_profile.table("SO", [row, row]).splitlines()
    assert lines[2].split("|")[2:5] == [" 3 ", " 67 % ", " 6.2 "]
    assert lines[-1].split("|")[1:5] == [" all ", " 6 ", " 67 % ", " 12.5 "]
    assert lines[-1].split("|")[5:8] == [" 74 ", " 19 ", " 7 "]


def test_a_bad_setting_fails_before_the_solve():
    with pytest.raises(SystemExit, match="--set"):
        ipopt_profile.main(["SO", "--set", "no_such_setting=1"])
