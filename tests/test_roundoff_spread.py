"""benchmarks/roundoff_spread.py: the core types a CPU runs, early errors,
the digest that tells identical solves apart, and the table's rows."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from tests.helpers import sketch_reference

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("roundoff", ROOT / "benchmarks/roundoff_spread.py")
roundoff = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(roundoff)


def test_only_the_core_types_the_cpu_runs_are_tried():
    avx2 = {"avx2", "fma", "avx", "sse4_2", "pni"}
    assert roundoff.runnable_cores(avx2) == ["Haswell", "Sandybridge", "Nehalem", "Prescott"]
    assert roundoff.runnable_cores(avx2 | {"avx512f"})[0] == "SkylakeX"
    assert roundoff.runnable_cores({"sse4_2", "pni"}) == ["Nehalem", "Prescott"]
    assert roundoff.runnable_cores(set()) == []


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--cores", "Pentium"], "unknown core types"),
        (["--set", "nosuch=1"], "unknown setting"),
        (["--config", "missing.toml"], "not found"),
        (["--start-grid", "64"], "significand bits"),
    ],
)
def test_bad_input_fails_before_any_solve(tmp_path, extra, message):
    out = tmp_path / "r.md"
    with pytest.raises(SystemExit, match=message):
        roundoff.main(["SO", "--out", str(out), *extra])
    assert not out.exists()
    with pytest.raises(SystemExit, match="must end in .md"):
        roundoff.main(["SO", "--out", str(tmp_path / "r.txt")])


def test_the_digest_tells_a_changed_trajectory_from_a_copy(tmp_path):
    ref = sketch_reference("SO")
    ref.save(tmp_path / "a.npz")
    ref.save(tmp_path / "b.npz")
    arrays = dict(ref.arrays)
    arrays["u"] = ref["u"].copy()
    arrays["u"][5, 0] = arrays["u"][5, 0] * (1 + 1e-15) + 1e-300  # one number, last bits
    type(ref)(arrays, ref.meta).save(tmp_path / "c.npz")
    a, b, c = (roundoff.digest(tmp_path / f"{n}.npz") for n in "abc")
    assert a == b and a != c


def test_a_row_per_solve_and_unsolved_ones_kept():
    solved = {
        "manoeuvre": "SO", "variant": "Haswell", "solved": True, "digest": "8bd11d68",
        "iterations": 2512, "first_stage_iterations": 231, "J_F": 1.02,
        "contact_sequence": "optimised", "board_rms": 0.029, "worst_event": 3,
        "ollie": True, "tracks": False, "one_step_p90": 0.33, "one_step_max": 0.64,
        "takeoff_bw": 2.54, "landing_bw": 18.6, "wall_time": 75.0,
    }  # fmt: skip
    failed = {"manoeuvre": "SO", "variant": "Nehalem", "solved": False}
    lines = roundoff.table([solved, failed]).splitlines()
    assert len(lines) == 4
    assert lines[2].startswith("| SO | Haswell | `8bd11d68` | 2512 (231) | 1.020 | optimised |")
    assert "| 2.9 cm | 3 | yes | no |" in lines[2]
    assert lines[3].startswith("| SO | Nehalem | not solved |")
    assert lines[3].count("|") == lines[2].count("|")
    shipped = {**solved, "variant": "shipped", "digest": "0ecc0e49", "tracks": True}
    same = {**solved, "variant": "Prescott"}
    summary = roundoff.distinct_results([shipped, solved, same, failed])
    assert summary == "Per manoeuvre: SO: 2 of 3 solved, 1 distinct, 0 track.\n"


def test_the_shipped_row_is_measured_as_the_targets_are():
    row = roundoff.shipped_row("OD")
    assert row["variant"] == "shipped" and row["solved"]
    # the shipped OD tracks (the check's own numbers: docs/check.md)
    assert row["tracks"] and row["board_rms"] < 0.03
    assert len(row["digest"]) == 8 and row["landing_bw"] > row["takeoff_bw"] > 1.0
