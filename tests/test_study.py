"""Parameter studies: their spaces, bad input, failures, interrupts and a Ray cluster."""

from __future__ import annotations

import csv
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from trajopt.studies.space import build_space, parse_grid, parse_range

pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[1]


def sweep(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "trajopt", "sweep", *args, "--no-progress"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_grids_ranges_and_samples():
    assert parse_grid("rider_mass=55:95:10") == ("rider_mass", [55, 65, 75, 85, 95])
    assert parse_grid("deck_length=0.7,0.8") == ("deck_length", [0.7, 0.8])
    assert parse_range("step_height=0.1:0.5") == ("step_height", (0.1, 0.5))
    space = build_space("SO", ["rider_mass=60,80", "deck_length=0.75,0.8,0.85"], [], None, 0, {})
    assert len(space.points()) == 6 and space.points()[0] == {"rider_mass": 60, "deck_length": 0.75}
    # a 0.7 m deck puts the back foot's start within the defaults' 3 cm end margin:
    # refused before any solve, naming the setting
    with pytest.raises(ValueError, match="foot_end_margin"):
        build_space("SO", ["deck_length=0.7,0.8"], [], None, 0, {})
    assert build_space("SO", ["deck_length=0.7"], [], None, 0, {"foot_end_margin": "0"}).points()
    sampled = build_space("OD", [], ["step_height=0.1:0.5", "rider_mass=55:95"], 8, 3, {})
    points = sampled.points()
    assert len(points) == 8 and points == sampled.points()  # seeded: the same points again
    assert all(0.1 <= p["step_height"] <= 0.5 and 55 <= p["rider_mass"] <= 95 for p in points)
    other = build_space("OD", [], ["step_height=0.1:0.5", "rider_mass=55:95"], 8, 4, {}).points()
    assert other != points


@pytest.mark.parametrize(
    "args,says",
    [
        (["--grid", "nope=1,2"], "unknown setting 'nope'"),
        (["--grid", "rider_mass=80:60:5"], "lo (80) is above hi (60)"),
        (["--grid", "rider_mass="], "expected KEY=VALUES"),
        (["--range", "rider_mass=60:80"], "--range needs --samples"),
        (["--samples", "5", "--range", "rider_mass=90:60"], "lo (90) is above hi (60)"),
        (["--grid", "deck_mass=-1,2"], "deck_mass"),
        (["--grid", "rider_mass=60", "--address", "127.0.0.1:1"], "cannot start or reach"),
        (["--grid", "rider_mass=60", "--start-grid", "0"], "significand bits"),
    ],
)
def test_bad_input_is_refused_with_its_key_and_nothing_written(tmp_path, args, says):
    out = tmp_path / "study"
    result = sweep("SO", *args, "--out", str(out), timeout=120)
    assert result.returncode == 2, result.stderr
    assert says in result.stderr and "Traceback" not in result.stderr
    assert not out.exists() or not (out / "results.csv").exists()


def test_a_point_that_runs_out_of_time_is_recorded_and_the_rest_goes_on(tmp_path):
    out = tmp_path / "study"
    result = sweep(
        "SO",
        "--grid",
        "rider_mass=60,80",
        "--out",
        str(out),
        "--workers",
        "2",
        "--time-limit",
        "2",
    )
    assert result.returncode == 1  # points failed, the study finished
    table = rows(out)
    assert len(table) == 2
    assert all(r["status"].startswith("timed out after 2 s") for r in table)
    assert all(float(r["wall_time_s"]) < 10 for r in table)
    assert (out / "study.json").is_file() and not list((out / "refs").iterdir())


def test_a_killed_study_resumes_without_redoing_a_finished_point(tmp_path):
    # Riders within a kilogram of the default (73 kg) solve the rigid-wheeled
    # roll-off OD (the defaults until 2026-12-24, from the two settings files)
    # from a cold start in a few minutes at most; far from it, or with the
    # compliant defaults' pop, the solve takes several times longer.
    out = tmp_path / "study"
    command = [sys.executable, "-m", "trajopt", "sweep", "OD", "--grid", "rider_mass=73,74"]
    for settings_file in ("configs/rigid_wheels.toml", "configs/ollie_down_roll_off.toml"):
        command += ["--config", settings_file]
    command += ["--out", str(out), "--workers", "1", "--no-progress"]
    proc = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 480
    while not (out / "results.csv").is_file():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            _, err = proc.communicate()
            pytest.fail(f"no point finished (exit {proc.returncode}): {err.decode()[-2000:]}")
        time.sleep(0.5)
    first = rows(out)
    assert len(first) == 1
    # the files' settings are the study's fixed ones
    fixed = json.loads((out / "study.json").read_text())["fixed"]
    assert fixed["wheel_stiffness"] == 0 and fixed["pop_node"] == "none"
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    assert proc.returncode == 130 and time.monotonic() - sent < 3.0
    assert rows(out) == first  # what was finished stays recorded
    again = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert "1 already done, 1 to solve" in again.stdout
    table = rows(out)
    assert len(table) == 2 and table[0] == first[0]  # not solved again
    assert sorted(float(r["rider_mass"]) for r in table) == [73, 74]
    assert all(r["solved"] == "True" for r in table)
    assert len(list((out / "refs").glob("*.npz"))) == 2
    audit = subprocess.run(
        [sys.executable, "-m", "trajopt", "audit", *map(str, (out / "refs").glob("*.npz"))],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert audit.returncode == 0, audit.stdout
    # the same folder with another study is refused
    other = sweep("OD", "--grid", "rider_mass=65", "--out", str(out))
    assert other.returncode == 2 and "different study" in other.stderr


@pytest.mark.skipif(shutil.which("ray") is None, reason="the ray command line is not installed")
def test_the_same_command_runs_on_a_ray_cluster_started_here(tmp_path):
    port = "6391"
    start = subprocess.run(
        ["ray", "start", "--head", f"--port={port}", "--num-cpus=2", "--include-dashboard=false"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert start.returncode == 0, start.stderr
    try:
        out = tmp_path / "study"
        result = sweep(
            "SO",
            "--grid",
            "rider_mass=60,80",
            "--out",
            str(out),
            "--address",
            f"127.0.0.1:{port}",
            "--time-limit",
            "2",
        )
        assert result.returncode == 1, result.stderr  # both points time out, recorded
        assert len(rows(out)) == 2
        assert '"address": "127.0.0.1:6391"' in (out / "study.json").read_text()
    finally:
        subprocess.run(["ray", "stop", "--force"], capture_output=True, timeout=120)


def test_report_draws_a_study_with_its_failures(tmp_path):
    import json

    from trajopt.studies.runner import write_results

    study = tmp_path / "study"
    study.mkdir()
    space = {"grids": {"rider_mass": [60, 80], "deck_length": [0.75, 0.8]}, "ranges": {}}
    record = {"manoeuvre": "SO", "space": {**space, "samples": 0, "seed": 0}, "fixed": {}}
    (study / "study.json").write_text(json.dumps({**record, "command": "python -m trajopt sweep"}))
    table = []
    for m in (60, 80):
        for d in (0.75, 0.8):
            ok = not (m == 80 and d == 0.8)
            table.append(
                {
                    "rider_mass": m,
                    "deck_length": d,
                    "solved": ok,
                    "status": "Solve_Succeeded" if ok else "timed out after 600 s",
                    "peak_wheel_height_m": 0.5 if ok else "",
                    "airtime_s": 0.3 if ok else "",
                    "takeoff_grf_bw": 2.5 if ok else "",
                    "landing_grf_bw": m / 10 if ok else "",
                    "rider_jump_m": d / 5 if ok else "",
                }
            )
    write_results(study, ["rider_mass", "deck_length"], table)
    out = tmp_path / "report"
    result = subprocess.run(
        [sys.executable, "-m", "trajopt", "report", str(study), "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert (out / "responses.png").stat().st_size > 0 and (out / "heat_maps.png").is_file()
    summary = (out / "summary.md").read_text()
    assert "3 of 4 points solved" in summary
    assert "rider_mass = 80, deck_length = 0.8: timed out after 600 s" in summary


def test_continuation_picks_the_nearest_solved_neighbour(tmp_path):
    from trajopt.studies.runner import REFS, nearest_solved

    (tmp_path / REFS).mkdir()
    for name in ("a.npz", "b.npz", "c.npz"):
        (tmp_path / REFS / name).write_bytes(b"")
    points = [{"m": 55.0, "L": 0.7}, {"m": 95.0, "L": 0.9}]
    rows = [
        {"m": "60", "L": "0.9", "solved": "True", "reference": "a.npz"},
        {"m": "90", "L": "0.85", "solved": True, "reference": "b.npz"},
        {"m": "94", "L": "0.9", "solved": "False", "reference": ""},  # failed: never used
        {"m": "93", "L": "0.9", "solved": "True", "reference": "missing.npz"},  # no file
    ]
    # spans 40 kg and 0.2 m: (90, 0.85) is nearer to (95, 0.9) than (60, 0.9)
    assert nearest_solved({"m": 95.0, "L": 0.9}, rows, points, tmp_path).endswith("b.npz")
    assert nearest_solved({"m": 55.0, "L": 0.88}, rows, points, tmp_path).endswith("a.npz")
    assert nearest_solved({"m": 55.0, "L": 0.7}, rows[2:], points, tmp_path) is None


def test_a_point_solves_on_the_study_grid_and_a_study_keeps_one_grid(tmp_path, monkeypatch):
    from trajopt.outputs import two_pass
    from trajopt.solver import grid
    from trajopt.studies.point import solve_point
    from trajopt.studies.runner import prepare_folder, study_record

    seen = []

    def solve_and_fail(*args, **kwargs):
        seen.append(grid.start_grid_bits())
        raise RuntimeError("stop here")

    monkeypatch.setattr(two_pass, "solve_cold_two_pass", solve_and_fail)
    ref = str(tmp_path / "p.npz")
    row = solve_point("SO", {"rider_mass": 70.0}, {}, ref, 60.0, start_grid=32)
    assert seen == [32] and row["status"] == "error: RuntimeError: stop here"
    assert grid.start_grid_bits() is None  # the worker is left as it was
    space = build_space("SO", ["rider_mass=60,80"], [], None, 0, {})
    out = tmp_path / "study"
    prepare_folder(out, study_record("SO", space, {}, "cmd", 1, None))
    prepare_folder(out, study_record("SO", space, {}, "cmd", 1, None))  # resumes
    with pytest.raises(ValueError, match="different study"):
        prepare_folder(out, study_record("SO", space, {}, "cmd", 1, None, start_grid=32))
