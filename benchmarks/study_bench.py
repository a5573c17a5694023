"""Study throughput on Ray: the same points with 1 worker and with N workers.

Runs ``python -m trajopt sweep`` twice on one grid (fresh study folders),
prints points per hour for each and the speed-up, and what a 1,000-point
study costs in core-hours and takes on a cluster of C cores.

    python benchmarks/study_bench.py --manoeuvre OD --points 8 --workers 2
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ollie_env.atomic import write_text_atomic  # noqa: E402


def run(
    manoeuvre: str, grid: str, workers: int, folder: Path, continuation: bool = False
) -> tuple[float, int]:
    """Wall time of the sweep [s] and how many points solved."""
    start = time.perf_counter()
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "trajopt",
            "sweep",
            manoeuvre,
            "--grid",
            grid,
            "--out",
            str(folder),
            "--workers",
            str(workers),
            "--no-progress",
            *(["--continuation"] if continuation else []),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - start
    solved = sum(
        1 for line in (folder / "results.csv").read_text().splitlines()[1:] if ",True," in line
    )
    if result.returncode not in (0, 1):
        raise SystemExit(result.stderr)
    return wall, solved


def mass_grid(points: int) -> str:
    """The benchmark's points: ``points`` rider masses evenly over 55-95 kg."""
    masses = ",".join(f"{55 + 40 * i / max(points - 1, 1):.2f}" for i in range(points))
    return f"rider_mass={masses}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--manoeuvre", default="OD")
    parser.add_argument("--points", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    parser.add_argument(
        "--continuation",
        action="store_true",
        help="instead: the same points cold and with continuation, both on --workers",
    )
    args = parser.parse_args(argv)
    if args.continuation:
        return compare_continuation(args)
    grid = mass_grid(args.points)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, args.workers):
            wall, solved = run(args.manoeuvre, grid, workers, Path(tmp) / f"w{workers}")
            rows[workers] = {"wall_s": round(wall, 1), "solved": solved}
            print(f"{workers} worker(s): {args.points} points in {wall:.1f} s ({solved} solved)")
    one, many = rows[1]["wall_s"], rows[args.workers]["wall_s"]
    per_point = one / args.points  # core-seconds per point, with Ray's start-up
    result = {
        "manoeuvre": args.manoeuvre,
        "points": args.points,
        "runs": rows,
        "speedup": round(one / many, 2),
        "core_hours_per_1000_points": round(per_point * 1000 / 3600, 2),
        "hours_per_1000_points_on": {
            str(c): round(per_point * 1000 / 3600 / c, 2) for c in (2, 16, 64, 256)
        },
        "date": time.strftime("%Y-%m-%d"),
    }
    print(json.dumps(result, indent=2))
    write_text_atomic(args.out / "study_bench.json", json.dumps(result, indent=2) + "\n")
    return 0


def compare_continuation(args) -> int:
    """The same grid cold and with continuation (warm from the nearest solved point)."""
    grid = mass_grid(args.points)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, warm in (("cold", False), ("continuation", True)):
            wall, solved = run(args.manoeuvre, grid, args.workers, Path(tmp) / label, warm)
            with (Path(tmp) / label / "results.csv").open() as f:
                warm_count = sum(1 for r in csv.DictReader(f) if r["start"].startswith("warm"))
            rows[label] = {"wall_s": round(wall, 1), "solved": solved, "warm_starts": warm_count}
            print(f"{label}: {args.points} points in {wall:.1f} s ({solved} solved)")
    result = {
        "manoeuvre": args.manoeuvre,
        "points": args.points,
        "workers": args.workers,
        "runs": rows,
        "continuation_speedup": round(rows["cold"]["wall_s"] / rows["continuation"]["wall_s"], 2),
        "date": time.strftime("%Y-%m-%d"),
    }
    print(json.dumps(result, indent=2))
    write_text_atomic(args.out / "continuation_bench.json", json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
