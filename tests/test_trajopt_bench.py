"""benchmarks/trajopt_bench.py: its table counts what each manoeuvre's solves did;
which guesses a run solves; finished runs merged into one table."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "trajopt_bench", ROOT / "benchmarks/trajopt_bench.py"
)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def _row(manoeuvre: str, solved: bool, sequence: str, wall: float) -> dict:
    return {
        "manoeuvre": manoeuvre,
        "solved": solved,
        "contact_sequence": sequence,
        "wall_time": wall,
        "function_eval_time": wall / 4,
        "iterations": 100,
    }


def test_the_table_counts_solved_and_optimised_solves_per_manoeuvre():
    rows = [
        _row("SO", True, "optimised", 10.0),
        _row("SO", True, "from the sketch (scheduled stages only); kept by the second pass", 30.0),
        _row("SO", False, "optimised", 50.0),
        _row("OD", True, "optimised; kept by the second pass", 5.0),
    ]
    lines = bench.table(rows, 60).splitlines()
    assert "optimised contact sequence" in lines[0]
    so = next(line for line in lines if line.startswith("| SO "))
    od = next(line for line in lines if line.startswith("| OD "))
    assert so.split("|")[2:5] == [" 2/3 ", " 1/3 ", " 30.0 "]
    assert od.split("|")[2:4] == [" 1/1 ", " 1/1 "]
    # a solve that failed is not counted as optimised, whatever its label
    # manoeuvres in the toolkit's order, whatever order the rows came in
    assert lines.index(so) < lines.index(od)


def test_kept_references_are_named_by_manoeuvre_and_seed(tmp_path):
    names = {bench.kept_path(tmp_path, m, s).name for m in ("SO", "OU") for s in (None, 1, 2)}
    assert names == {
        "so_default.npz",
        "so_seed1.npz",
        "so_seed2.npz",
        "ou_default.npz",
        "ou_seed1.npz",
        "ou_seed2.npz",
    }


def test_replayed_rows_add_the_tracking_columns():
    rows = [
        {**_row("RO", True, "optimised", 10.0), "tracks": True, "board_rms": 0.02},
        {**_row("RO", True, "optimised", 12.0), "tracks": False, "board_rms": 0.05},
        {**_row("RO", True, "optimised", 14.0), "tracks": True, "board_rms": 0.01},
        _row("RO", False, "optimised", 50.0),  # not solved: not replayed
    ]
    lines = bench.table(rows, 60).splitlines()
    assert lines[0].endswith("| passes the tracking check | median board RMS |")
    assert lines[1].count("---") == lines[0].count("|") - 1
    ro = lines[2].split("|")
    assert ro[8:10] == [" 2/3 ", " 2.0 cm "]
    # without replays the table keeps its seven columns
    assert "tracking" not in bench.table([_row("RO", True, "optimised", 1.0)], 60)


def test_rows_with_efforts_add_the_solved_ones_median_effort():
    rows = [
        {**_row("SO", True, "optimised", 10.0), "J_F": 0.6},
        {**_row("SO", True, "optimised", 12.0), "J_F": 0.9},
        {**_row("SO", True, "optimised", 14.0), "J_F": 0.8},
        {**_row("SO", False, "optimised", 50.0), "J_F": 0.1},  # not solved: not counted
    ]
    lines = bench.table(rows, 60).splitlines()
    assert lines[0].endswith("| median J_F |")
    assert lines[1].count("---") == lines[0].count("|") - 1
    assert lines[2].split("|")[-2] == " 0.800 "
    # older rows without J_F keep the table as it was
    assert "J_F" not in bench.table([_row("SO", True, "optimised", 1.0)], 60)


def test_rows_with_phases_count_the_solves_that_track_from_every_phase():
    def phases(*meets):
        return {f"p{i}": {"node": i, "board_rms": 0.01, "meets": m} for i, m in enumerate(meets)}

    rows = [
        {
            **_row("SO", True, "optimised", 10.0),
            "tracks": True,
            "board_rms": 0.02,
            "phases": phases(True, True, True),
        },
        {
            **_row("SO", True, "optimised", 12.0),
            "tracks": True,
            "board_rms": 0.02,
            "phases": phases(True, False, True),
        },
        {
            **_row("SO", True, "optimised", 12.0),
            "tracks": False,
            "board_rms": 0.05,
            "phases": phases(False, True),
        },
    ]
    lines = bench.table(rows, 60).splitlines()
    assert lines[0].endswith("| median board RMS | tracks from every phase |")
    assert lines[2].split("|")[10] == " 1/3 "


def test_rereplay_measures_a_finished_run_again_from_its_kept_references(tmp_path, capsys):
    import shutil

    from ollie_env.reference import shipped_reference_path

    keep, out = tmp_path / "keep", tmp_path / "out"
    keep.mkdir()
    out.mkdir()
    shutil.copy(shipped_reference_path("OD"), bench.kept_path(keep, "OD", None))
    # a row as a run on another simulator left it: its replay columns are stale
    stale = {**_row("OD", True, "optimised", 10.0), "seed": None, "tracks": False}
    stale["board_rms"] = 0.5
    failed = {**_row("OD", False, "optimised", 30.0), "seed": 1}  # no file: not replayed
    (out / "trajopt_bench.json").write_text(json.dumps([stale, failed]))
    assert bench.main(["--rereplay", "--out", str(out), "--keep", str(keep)]) == 0
    rows = json.loads((out / "trajopt_bench.json").read_text())
    assert rows[0]["tracks"] is True and rows[0]["board_rms"] < 0.03  # the shipped OD tracks
    assert rows[0]["wall_time"] == 10.0  # the solve's own columns are kept
    assert set(rows[0]["phases"]) >= {"start", "peak"}
    assert "tracks" not in rows[1]
    assert "| OD | 1/2 |" in (out / "trajopt_bench.md").read_text()
    capsys.readouterr()
    # a solved row whose reference was not kept: a clear error, nothing rewritten
    (out / "trajopt_bench.json").write_text(json.dumps([stale, {**stale, "seed": 2}]))
    before = (out / "trajopt_bench.json").read_text()
    with pytest.raises(SystemExit, match="od_seed2.npz"):
        bench.main(["--rereplay", "--out", str(out), "--keep", str(keep)])
    assert (out / "trajopt_bench.json").read_text() == before


def _seeded(manoeuvre: str, seed: int | None, **extra) -> dict:
    return {**_row(manoeuvre, True, "optimised", 100.0 + (seed or 0)), "seed": seed, **extra}


def _write_run(folder: Path, rows: list[dict]) -> Path:
    folder.mkdir(parents=True)
    (folder / "trajopt_bench.json").write_text(json.dumps(rows))
    return folder


def test_seed_list_extends_an_earlier_run_and_rejects_an_empty_one():
    assert bench.seed_list(3) == [None, 1, 2, 3]
    assert bench.seed_list(11, first=10, default_guess=False) == list(range(10, 21))
    for count, first, default in ((-1, 1, True), (2, 0, True), (0, 1, False)):
        with pytest.raises(ValueError):
            bench.seed_list(count, first, default)
    with pytest.raises(SystemExit, match="nothing to solve"):
        bench.main(["--seeds", "0", "--no-default-guess", "--out", "/nonexistent/x"])


def test_only_seeds_names_the_guesses_and_rejects_bad_ones():
    assert bench.parse_seed_ids("default,4, 9") == [None, 4, 9]
    assert bench.parse_seed_ids("12") == [12]
    for bad in ("0", "3,3", "x", "", "default,default", "-2"):
        with pytest.raises(ValueError):
            bench.parse_seed_ids(bad)
    with pytest.raises(SystemExit, match="only-seeds"):
        bench.main(["--only-seeds", "4,x", "--out", "/nonexistent/x"])


def test_merge_writes_one_table_of_two_runs(tmp_path, capsys):
    first = _write_run(tmp_path / "a", [_seeded("OU", None), _seeded("OU", 1)])
    second = _write_run(tmp_path / "b", [{**_seeded("OU", 2), "solved": False}, _seeded("OD", 5)])
    out = tmp_path / "merged"
    assert bench.main(["--merge", str(first), str(second), "--out", str(out)]) == 0
    rows = json.loads((out / "trajopt_bench.json").read_text())
    keys = [(r["manoeuvre"], r["seed"]) for r in rows]
    assert keys == [("OU", None), ("OU", 1), ("OU", 2), ("OD", 5)]
    text = (out / "trajopt_bench.md").read_text()
    assert "| OU | 2/3 | 2/3 | 101.0 |" in text  # a failed solve is not optimised
    assert "| OD | 1/1 |" in text
    assert text.index("| OD |") < text.index("| OU |")  # the toolkit's order
    assert text.strip() in capsys.readouterr().out


def test_merge_refuses_a_solve_in_two_runs_and_a_missing_run(tmp_path):
    first = _write_run(tmp_path / "a", [_seeded("SO", 3)])
    second = _write_run(tmp_path / "b", [_seeded("SO", 3)])
    out = tmp_path / "merged"
    with pytest.raises(SystemExit, match="SO seed 3 is in both"):
        bench.main(["--merge", str(first), str(second), "--out", str(out)])
    with pytest.raises(SystemExit, match="no run in"):
        bench.main(["--merge", str(first), str(tmp_path / "none"), "--out", str(out)])
    assert not out.exists()
    # the merged table may not overwrite one of its runs
    third = _write_run(tmp_path / "c", [_seeded("SO", 4)])
    with pytest.raises(SystemExit, match="is one of the runs"):
        bench.main(["--merge", str(first), str(third), "--out", str(third)])
    assert len(json.loads((third / "trajopt_bench.json").read_text())) == 1


def test_the_one_step_column_counts_the_strike_where_it_was_recorded():
    passing = {"one_step_p90": 0.1, "one_step_max": 0.4}
    rows = [
        _seeded("SO", None, **passing),  # an older row: judged away from the strike
        _seeded("SO", 1, **passing, one_step_meets=False),  # its strike defect too large
        _seeded("SO", 2, one_step_p90=0.25, one_step_max=0.4),
        _seeded("SO", 3, one_step_p90=0.1, one_step_max=0.6),
    ]
    assert [bench.meets_one_step(r) for r in rows] == [True, False, False, False]
    lines = bench.table(rows, 60).splitlines()
    assert lines[0].endswith("| meets the one-step targets |")
    assert lines[2].endswith(" 1/4 |")
    # rows without one-step measures keep the table as it was
    assert "one-step" not in bench.table([_row("SO", True, "optimised", 1.0)], 60)
