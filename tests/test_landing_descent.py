"""``ollie_env.metrics.board_descent`` and ``benchmarks/landing_descent.py``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ollie_env.metrics import board_descent, peak_grf_bw, peak_wheel_height
from ollie_env.reference import ReferenceMotion, shipped_reference_path

ROOT = Path(__file__).resolve().parents[1]


def _so() -> ReferenceMotion:
    return ReferenceMotion.load(shipped_reference_path("SO"))


def test_a_board_in_free_fall_descends_at_one_g():
    ref = _so()
    d = board_descent(ref)
    arrays = {name: np.array(value) for name, value in ref.arrays.items()}
    t, board = arrays["t"], ref.body("board")
    peak, last = d["peak_node"], d["touchdown_node"] - 1
    # the board's vertical velocity of a free fall from the peak, and nothing else changed
    arrays["body_vel"][peak : last + 1, board, 1] = -9.81 * (t[peak : last + 1] - t[peak])
    falling = board_descent(ReferenceMotion(arrays, ref.meta))
    assert falling["acceleration"] == pytest.approx(-9.81, rel=1e-9)
    assert falling["vy_peak"] == pytest.approx(0.0, abs=1e-12)


def test_the_descent_runs_from_the_highest_wheel_to_the_touchdown():
    ref = _so()
    d = board_descent(ref)
    assert d["height"] == pytest.approx(peak_wheel_height(ref))
    assert d["touchdown_node"] == peak_grf_bw(ref)["touchdown_node"]
    assert d["duration"] == pytest.approx(ref["t"][d["touchdown_node"]] - ref["t"][d["peak_node"]])
    assert d["free_fall_duration"] == pytest.approx(np.sqrt(2 * d["height"] / 9.81))
    # the feet's loads are means of the file's foot forces over the descent
    foot = ref.contact("front_foot")
    forces = ref["contact_force"][d["peak_node"] : d["touchdown_node"], foot]
    assert d["front_foot_load"] == pytest.approx(np.linalg.norm(forces, axis=1).mean())


def test_the_script_writes_one_row_per_file_and_refuses_a_missing_one(tmp_path):
    script = ROOT / "benchmarks" / "landing_descent.py"
    out = tmp_path / "descent.md"
    refs = [str(shipped_reference_path(m)) for m in ("SO", "OD")]
    done = subprocess.run([sys.executable, script, *refs, "--out", out], capture_output=True)
    assert done.returncode == 0, done.stderr
    lines = out.read_text().splitlines()
    rows = [line for line in lines if line.startswith("| ") and ".npz" in line]
    assert len(rows) == 2
    missing = tmp_path / "missing.md"
    bad = subprocess.run(
        [sys.executable, script, refs[0], tmp_path / "nope.npz", "--out", missing],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "error" in bad.stderr
    assert not missing.exists()
