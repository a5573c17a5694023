"""One point of a parameter study: a cold solve, its reference and its row of results.

Runs inside a Ray worker (one solve per task, one BLAS thread). A point that
raises or runs past its time limit is recorded with its reason, never raised:
a study goes on whatever one point does.
"""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

#: the results table's columns after the varied settings
RESULT_COLUMNS = (
    "status",
    "solved",
    "wall_time_s",
    "iterations",
    "start",
    "J_F",
    "J_tau",
    "J_P",
    "peak_wheel_height_m",
    "airtime_s",
    "takeoff_grf_bw",
    "landing_grf_bw",
    "board_ke_lost_at_strike_j",
    "rider_jump_m",
    "contact_sequence",
    "reference",
)


def solve_point(
    manoeuvre: str,
    point: dict[str, float],
    fixed: dict[str, Any],
    reference_path: str,
    time_limit: float,
    warm_path: str | None = None,
    start_grid: int | None = None,
) -> dict[str, Any]:
    """Solve one point; write its reference if it solved; return its row.

    With ``warm_path`` (a solved neighbour's reference) the solve starts from
    that reference (continuation) and falls back to a cold start if it does
    not solve; the row's ``start`` column says which start gave the result.
    ``start_grid``: the start grid's bits (``trajopt.solver.grid``), so that a
    point solves the same on whichever machine of a cluster runs it.
    """
    from trajopt.solver import grid
    from trajopt.solver.interrupt import STOP, Interrupted

    start = time.perf_counter()
    row: dict[str, Any] = {**point, **dict.fromkeys(RESULT_COLUMNS, "")}
    row.update(start="cold", solved=False)
    STOP.signum = None  # a worker runs many points: each starts afresh
    with grid.start_grid(start_grid):  # put back after the point
        timer = threading.Timer(time_limit, _time_up)
        timer.daemon = True
        timer.start()
        try:
            from trajopt.outputs.export import solution_reference
            from trajopt.formulation.settings import build_settings
            from trajopt.outputs.two_pass import solve_cold_two_pass

            params, settings = build_settings(manoeuvre, {**fixed, **point})
            result = None
            if warm_path is not None:
                result = _solve_warm(params, settings, warm_path)
                row["start"] = f"warm from {Path(warm_path).name}"
            if result is None or not result.solved:
                if result is not None:
                    row["start"] = f"cold (warm from {Path(warm_path).name} did not solve)"
                result = solve_cold_two_pass(params, settings, printer=None)
            ref = solution_reference(params, result.problem.settings, result)
            row.update(_result_columns(ref, result))
            if row["solved"]:
                ref.save(reference_path)
                row["reference"] = str(Path(reference_path).name)
        except Interrupted as stop:
            timed_out = stop.signum == signal.SIGALRM
            row["status"] = f"timed out after {time_limit:g} s" if timed_out else str(stop)
        except Exception as exc:  # a point must never stop the study  # noqa: BLE001
            row["status"] = f"error: {type(exc).__name__}: {exc}"
        finally:
            timer.cancel()
            STOP.signum = None
    row["wall_time_s"] = round(time.perf_counter() - start, 2)
    return row


def _solve_warm(params, settings, warm_path: str):
    """The staged solve from a neighbour's reference (None if it cannot be read)."""
    from ollie_env.reference import ReferenceMotion

    from trajopt.outputs.two_pass import solve_warm_two_pass

    try:
        warm = ReferenceMotion.load(warm_path)
    except (OSError, ValueError):
        return None
    return solve_warm_two_pass(params, settings, warm, printer=None)


def _time_up() -> None:
    from trajopt.solver.interrupt import STOP

    STOP.signum = signal.SIGALRM  # ends IPOPT at its next iteration


def _result_columns(ref, result) -> dict[str, Any]:
    from ollie_env import metrics

    grf = metrics.peak_grf_bw(ref)
    return {
        "status": result.status,
        "solved": bool(ref.meta["solver"]["solved"]),
        "iterations": result.iterations,
        "J_F": round(result.objective["J_F"], 6),
        "J_tau": round(result.objective["J_tau"], 6),
        "J_P": float(f"{result.objective['J_P']:.3e}"),
        "peak_wheel_height_m": round(metrics.peak_wheel_height(ref), 4),
        "airtime_s": round(metrics.airtime(ref), 4),
        "takeoff_grf_bw": round(grf["takeoff"], 3),
        "landing_grf_bw": round(grf["landing"], 3),
        "board_ke_lost_at_strike_j": round(board_energy_lost(ref), 3),
        "rider_jump_m": round(rider_jump(ref), 4),
        "contact_sequence": result.contact_sequence.split(" ")[0],
    }


def board_energy_lost(ref) -> float:
    """The board's kinetic energy lost at the tail strike [J] (0 without a strike)."""
    if "impact_body_vel" not in ref.arrays or not ref["impact_nodes"].size:
        return 0.0
    b = ref.body("board")
    mass, inertia = ref["body_mass"][b], ref["body_inertia"][b]
    vel, omega = ref["impact_body_vel"][0, :, b], ref["impact_body_omega"][0, :, b]
    energy = 0.5 * mass * (vel**2).sum(axis=1) + 0.5 * inertia * omega**2
    return float(energy[0] - energy[1])


def rider_jump(ref) -> float:
    """How far the rider's centre of mass rises above where it starts [m]."""
    rider = [i for i, n in enumerate(ref["body_names"]) if n != "board"]
    masses = ref["body_mass"][rider]
    height = (ref["body_pos"][:, rider, 1] * masses).sum(axis=1) / masses.sum()
    return float(np.max(height) - height[0])
