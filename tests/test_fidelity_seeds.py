"""benchmarks/fidelity_seeds.py: variants parse, bad ones fail early, a run
measures each solved reference as the check does."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from ollie_env.reference import ReferenceMotion

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "fidelity_seeds", ROOT / "benchmarks/fidelity_seeds.py"
)
fidelity = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fidelity)


def test_variants_parse_and_bad_ones_fail_before_any_solve(tmp_path):
    assert fidelity.parse_variant("defaults=") == ("defaults", {})
    assert fidelity.parse_variant("a=position_rule=trapezoid,effort_rate_weight=1e-5") == (
        "a",
        {"position_rule": "trapezoid", "effort_rate_weight": "1e-5"},
    )
    for bad in ("nolabel", "=x=1", "a=x"):
        with pytest.raises(SystemExit, match="--variant"):
            fidelity.parse_variant(bad)
    out = tmp_path / "f.md"
    with pytest.raises(SystemExit, match="unknown setting"):
        fidelity.main(["OD", "--variant", "a=nosuch=1", "--out", str(out)])
    assert not out.exists()


def test_one_solve_is_measured_like_the_check(tmp_path):
    out, keep = tmp_path / "od.md", tmp_path / "kept"
    # the rigid-wheeled roll-off OD of before 2026-12-24: a one-minute solve
    files = ("rigid_wheels.toml", "ollie_down_roll_off.toml")
    rigid = [arg for f in files for arg in ("--config", str(ROOT / "configs" / f))]
    argv = ["OD", "--seeds", "0", "--jobs", "1", "--variant", "d=", *rigid, "--out", str(out)]
    assert fidelity.main([*argv, "--keep", str(keep)]) == 0
    (row,) = json.loads(out.with_suffix(".json").read_text())
    assert row["solved"] and row["ollie"]
    assert 0 < row["board_rms"] < 0.03 and row["one_step_max"] < 1.0
    assert "| d | 1/1 | 1/1 | 1/1 |" in out.read_text()
    # OD's default solve ends with its own contact sequence: the table counts it
    assert row["contact_sequence"] == "optimised"
    assert out.read_text().splitlines()[-1].split("|")[8].strip() == "1/1"
    # --keep writes the solved reference, the one the row measured
    (kept,) = keep.iterdir()
    assert kept == fidelity.kept_path(keep, "OD", "d", None) and kept.name == "od_d_default.npz"
    assert ReferenceMotion.load(kept).meta["solver"]["solved"]


def test_a_bad_variant_fails_before_any_solve(tmp_path):
    out = tmp_path / "f.md"
    for variant in ("x", "d=polish_foot_clearance=-1"):
        with pytest.raises(SystemExit, match="--variant"):
            fidelity.main(["OD", "--variant", variant, "--out", str(out)])
    with pytest.raises(SystemExit, match="--start-grid"):
        fidelity.main(["OD", "--variant", "d=", "--start-grid", "99", "--out", str(out)])
    assert not out.exists()


def test_config_files_sit_under_every_variant(tmp_path):
    first, second = tmp_path / "a.toml", tmp_path / "b.toml"
    first.write_text("[problem]\npop_node = 20\npeak_node = 37\n")
    second.write_text("[problem]\npeak_node = 31\nmin_wheel_height = 0.25\n")
    variants = fidelity.variant_overrides(["plain=", "low=min_wheel_height=0.1"], [first, second])
    assert variants == [
        ("plain", {"pop_node": 20, "peak_node": 31, "min_wheel_height": 0.25}),
        ("low", {"pop_node": 20, "peak_node": 31, "min_wheel_height": "0.1"}),
    ]
    out = tmp_path / "f.md"
    bad = tmp_path / "bad.toml"
    bad.write_text("nosuch = 1\n")
    for config, says in ((tmp_path / "missing.toml", "not found"), (bad, "nosuch")):
        with pytest.raises(SystemExit, match=f"--config.*{says}"):
            fidelity.main(["OD", "--variant", "d=", "--config", str(config), "--out", str(out)])
    assert not out.exists()
