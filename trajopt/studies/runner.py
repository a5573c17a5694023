"""``python -m trajopt sweep``: many solves over a study space, on Ray.

A study is a folder: ``study.json`` (the command, the manoeuvre, the space,
the fixed settings, versions and the engine), ``results.csv`` (one row per
finished point, rewritten atomically after each) and ``refs/`` (one
reference per solved point). Running the same command again resumes it: the
points already in ``results.csv`` are not solved again. A different study
into the same folder is refused.

Ray schedules the solves: by default a local Ray instance with ``workers``
CPUs, or an existing cluster by ``address``. One solve per task, one BLAS
thread per task.
"""

from __future__ import annotations

import csv
import io
import json
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ollie_env.atomic import write_text_atomic

from trajopt.solver.interrupt import STOP
from trajopt.studies.point import RESULT_COLUMNS, solve_point
from trajopt.studies.space import StudySpace

STUDY_FILE, RESULTS_FILE, REFS = "study.json", "results.csv", "refs"
#: a task still running this long after its own time limit is cancelled
HARD_LIMIT_MARGIN = 60.0  # s


def point_key(point: dict[str, float]) -> str:
    return json.dumps(point, sort_keys=True)


def point_name(index: int, point: dict[str, float]) -> str:
    """A reference file name that says which point it is."""
    parts = [f"{k}={v:g}" for k, v in point.items()]
    return f"{index:04d}_" + "_".join(parts).replace("/", "-") + ".npz"


def read_results(out: Path) -> list[dict[str, str]]:
    path = out / RESULTS_FILE
    if not path.is_file():
        return []
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def write_results(out: Path, keys: list[str], rows: list[dict[str, Any]]) -> None:
    """The results table, atomically (a killed study leaves the last complete one)."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=[*keys, *RESULT_COLUMNS], extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(out / RESULTS_FILE, buffer.getvalue())


def prepare_folder(out: Path, study: dict[str, Any]) -> None:
    """Create the study folder, or check that it holds this same study."""
    path = out / STUDY_FILE
    if path.is_file():
        try:
            earlier = json.loads(path.read_text())
        except json.JSONDecodeError:
            raise ValueError(f"{path} is not valid JSON; choose another --out") from None
        same = ("manoeuvre", "space", "fixed", "start_grid_bits")
        if any(earlier.get(k) != study.get(k) for k in same):
            raise ValueError(
                f"--out {out} holds a different study ({path}); rerun its own command to "
                "resume it, or choose a new --out"
            )
        return
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"--out {out} is not empty and holds no study; choose a new folder")
    (out / REFS).mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(study, indent=2, sort_keys=True))


def study_record(
    manoeuvre, space: StudySpace, fixed, command, workers, address, start_grid=None
) -> dict:
    import casadi
    import ray

    return {
        "manoeuvre": manoeuvre,
        "space": space.to_dict(),
        "fixed": fixed,
        # the start grid's bits (trajopt.solver.grid); None: IPOPT's inputs as built
        "start_grid_bits": start_grid,
        "command": command,
        "engine": {"ray": ray.__version__, "address": address or "local", "workers": workers},
        "versions": {"python": platform.python_version(), "casadi": casadi.__version__},
        "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }


def run_study(
    manoeuvre: str,
    space: StudySpace,
    fixed: dict[str, Any],
    out: Path,
    workers: int,
    address: str | None,
    time_limit: float,
    command: str,
    progress: bool = True,
    printer: Callable[[str], None] = print,
    continuation: bool = False,
    start_grid: int | None = None,
) -> dict[str, int]:
    """Solve every point not yet in ``out``'s results; returns counts.

    With ``continuation`` a point starts from its nearest solved neighbour's
    reference (distance in the varied settings, each scaled by its span in
    the study), falling back to a cold start. ``start_grid``: every point on
    the start grid of that many bits (``trajopt.solver.grid``); a study
    folder holds one grid.
    """
    if address is not None:
        check_reachable(address)
    points = space.points()
    record = study_record(manoeuvre, space, fixed, command, workers, address, start_grid)
    prepare_folder(out, record)
    rows = read_results(out)
    done = {point_key({k: float(r[k]) for k in space.keys}) for r in rows}
    todo = [(i, p) for i, p in enumerate(points) if point_key(p) not in done]
    printer(
        f"{manoeuvre} study: {len(points)} points, {len(points) - len(todo)} already done, "
        f"{len(todo)} to solve; results in {out / RESULTS_FILE}"
    )
    counts = {"points": len(points), "solved": 0, "failed": 0, "skipped": len(points) - len(todo)}
    if not todo:
        return counts
    ray = _start_ray(address, workers)
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(solve_point)
        # no more tasks in flight than CPUs: a task starts when it is submitted,
        # so its time limit counts from then (and a killed study has few to drop)
        capacity = max(1, int(ray.cluster_resources().get("CPU", workers)))
        queue = list(todo)
        pending: dict = {}
        bar = _progress_bar(len(todo), progress)
        while queue or pending:
            STOP.check(f"the study, with {len(queue) + len(pending)} points unfinished")
            while queue and len(pending) < capacity:
                i, p = queue.pop(0)
                ref_path = str((out / REFS / point_name(i, p)).resolve())
                warm = nearest_solved(p, rows, points, out) if continuation else None
                job = task.remote(manoeuvre, p, fixed, ref_path, time_limit, warm, start_grid)
                pending[job] = (i, p, time.time())
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
            for ref in ready:
                i, p, _ = pending.pop(ref)
                row = _result(ray, ref, p)
                rows.append(row)
                write_results(out, space.keys, rows)
                counts["solved" if row.get("solved") is True else "failed"] += 1
                bar.update(1)
                bar.set_postfix(solved=counts["solved"], failed=counts["failed"])
            _cancel_overdue(ray, pending, time_limit + HARD_LIMIT_MARGIN, rows, out, space, counts)
        bar.close()
    finally:
        if address is None:
            ray.shutdown()
    return counts


def nearest_solved(
    point: dict[str, float], rows: list[dict], points: list[dict[str, float]], out: Path
) -> str | None:
    """The reference of the solved row nearest to ``point`` (None: none yet).

    Distance: Euclidean in the varied settings, each divided by its span over
    the study's points (a setting that does not vary counts for nothing).
    """
    keys = list(point)
    spans = {k: (max(q[k] for q in points) - min(q[k] for q in points)) or 1.0 for k in keys}
    best, best_d = None, float("inf")
    for row in rows:
        if str(row.get("solved")) != "True" or not row.get("reference"):
            continue
        path = out / REFS / str(row["reference"])
        if not path.is_file():
            continue
        d = sum(((float(row[k]) - point[k]) / spans[k]) ** 2 for k in keys)
        if d < best_d:
            best, best_d = str(path.resolve()), d
    return best


def _result(ray, ref, point: dict[str, float]) -> dict[str, Any]:
    try:
        return ray.get(ref)
    except Exception as exc:  # the worker died: recorded, the study goes on  # noqa: BLE001
        return {**point, "status": f"error: {type(exc).__name__}", "solved": False}


def _cancel_overdue(ray, pending, limit, rows, out, space, counts) -> None:
    now = time.time()
    for ref, (_, p, started) in list(pending.items()):
        if now - started > limit:
            ray.cancel(ref, force=True)
            pending.pop(ref)
            rows.append({**p, "status": f"killed after {limit:g} s", "solved": False})
            write_results(out, space.keys, rows)
            counts["failed"] += 1


def check_reachable(address: str, timeout: float = 3.0) -> None:
    """Refuse a Ray address nothing answers at (``ray.init`` would retry for minutes)."""
    import socket

    if address == "auto":
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(f"--address {address!r}: expected HOST:PORT or ray://HOST:PORT")
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout):
            pass
    except OSError as exc:
        raise ValueError(f"cannot start or reach the Ray cluster at {address}: {exc}") from None


def _start_ray(address: str | None, workers: int):
    import ray

    env = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    try:
        if address is None:
            ray.init(
                num_cpus=workers,
                include_dashboard=False,
                log_to_driver=False,
                runtime_env={"env_vars": env},
            )
        else:
            ray.init(address=address, log_to_driver=False, runtime_env={"env_vars": env})
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = address or "a local Ray instance"
        raise ValueError(f"cannot start or reach {where}: {str(exc).splitlines()[0]}") from None
    return ray


def _progress_bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="point", disable=not enabled, dynamic_ncols=True)
