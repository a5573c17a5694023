"""How far a default solve moves under round-off alone.

NumPy's OpenBLAS picks its kernels for the CPU it runs on, and two kernels
sum a dot product in different orders: the initial guess of a solve (its
inverse kinematics, its finite-difference velocities, the impact's hand
solution) then differs in the last bit of some of its numbers. IPOPT's path
from that guess can end in another local optimum. This benchmark solves each
manoeuvre's default guess once per OpenBLAS core type (``OPENBLAS_CORETYPE``,
one BLAS thread), the same settings and the same code each time, and measures
every reference as the physical-fidelity targets do (the simulator's tracking
replay, the one-step defects, the peak GRFs), beside the shipped reference.

    python benchmarks/roundoff_spread.py SO RO OD OU --jobs 2 \
        --out benchmarks/results/roundoff_spread.md
    python benchmarks/roundoff_spread.py SO --config configs/compliant_wheels.toml \
        --out benchmarks/results/roundoff_spread_compliant.md
    python benchmarks/roundoff_spread.py SO RO OD OU --start-grid 32 --jobs 2 \
        --out benchmarks/results/roundoff_spread_grid.md

``--config FILE`` and ``--set KEY=VALUE`` change the settings of every solve
(the shipped reference's row is then only a landmark: it was made with the
defaults).

``--start-grid BITS`` rounds every number IPOPT is given to BITS significand
bits (``trajopt.solver.grid``); with it every core type should give the same
arrays.

It is a measure of how much a default solve's outcome is the model's and how
much the machine's: a result that holds under every core type does not hang
on the last bit of its start.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: OpenBLAS core types with the CPU features each needs (x86-64); each has
#: its own kernels (Zen runs Haswell's, Prescott is reported as Katmai)
CORE_TYPES = {
    "SkylakeX": ("avx512f",),
    "Haswell": ("avx2", "fma"),
    "Sandybridge": ("avx",),
    "Nehalem": ("sse4_2",),
    "Prescott": ("sse3",),
}


def cpu_flags() -> set[str]:
    """The CPU's feature flags (Linux; empty elsewhere)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


def runnable_cores(flags: set[str]) -> list[str]:
    """The core types of :data:`CORE_TYPES` this CPU can run ("pni" is SSE3)."""
    flags = flags | ({"sse3"} if "pni" in flags else set())
    return [core for core, need in CORE_TYPES.items() if set(need) <= flags]


def digest(path: Path) -> str:
    """A short hash of a reference's trajectory arrays (q, dq, u)."""
    import numpy as np

    with np.load(path) as data:
        h = hashlib.sha256()
        for key in ("q", "dq", "u"):
            h.update(np.ascontiguousarray(data[key]).tobytes())
    return h.hexdigest()[:8]


def solver_facts(path: Path) -> dict:
    """Iterations (all, and of the first stage) and J_F from a reference's meta."""
    from ollie_env.reference import ReferenceMotion

    solver = ReferenceMotion.load(path).meta["solver"]
    stages = solver.get("stages") or [{}]
    return {
        "iterations": solver.get("iterations"),
        "first_stage_iterations": stages[0].get("iterations"),
        "J_F": solver.get("J_F"),
    }


def worker(
    manoeuvre: str, core: str, keep: Path, overrides: dict[str, str], grid: int | None = None
) -> dict:
    """Solve and measure one (manoeuvre, core type) in this process (the
    core type was set in its environment before NumPy loaded; ``grid``: the
    start grid's bits, trajopt.solver.grid)."""
    from benchmarks.fidelity_seeds import kept_path, run_one
    from ollie_env.sim import SimConfig
    from trajopt.solver.grid import set_start_grid_bits

    set_start_grid_bits(grid)

    row = run_one((manoeuvre, core, overrides, None, SimConfig(), keep))
    path = kept_path(keep, manoeuvre, core, None)
    if row["solved"]:
        row.update(solver_facts(path), digest=digest(path))
    return row


def run_job(
    manoeuvre: str, core: str, keep: Path, overrides: dict[str, str], grid: int | None = None
) -> dict:
    """One worker in a child process with ``OPENBLAS_CORETYPE=core``."""
    env = {**os.environ, "OPENBLAS_CORETYPE": core, "OPENBLAS_NUM_THREADS": "1"}
    env["OMP_NUM_THREADS"] = "1"
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as handle:
        out = Path(handle.name)
    try:
        cmd = [sys.executable, __file__, "--worker", manoeuvre, core, str(keep), str(out)]
        cmd += [json.dumps(overrides), json.dumps(grid)]
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT)
        if proc.returncode != 0:
            tail = proc.stderr.strip().splitlines()[-3:]
            return {"variant": core, "manoeuvre": manoeuvre, "solved": False, "error": tail}
        row = json.loads(out.read_text())
    finally:
        out.unlink(missing_ok=True)
    row["manoeuvre"] = manoeuvre
    return row


def shipped_row(manoeuvre: str) -> dict:
    """The shipped reference, measured the same way (made on another machine)."""
    from ollie_env.reference import ReferenceMotion, shipped_reference_path
    from trajopt.outputs.check import target_measures

    path = shipped_reference_path(manoeuvre)
    ref = ReferenceMotion.load(path)
    return {
        "manoeuvre": manoeuvre,
        "variant": "shipped",
        "solved": True,
        "contact_sequence": ref.meta["solver"].get("contact_sequence", ""),
        "wall_time": ref.meta["solver"].get("wall_time_s"),
        **target_measures(ref),
        **solver_facts(path),
        "digest": digest(path),
    }


def table(rows: list[dict]) -> str:
    lines = [
        "| manoeuvre | OpenBLAS core | arrays | iterations (first stage) | J_F | "
        "contact sequence | board RMS | worst event [nodes] | ollie | tracks | "
        "one step p90 / max [m/s] | take-off / landing [BW] | wall [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if not r["solved"]:
            lines.append(f"| {r['manoeuvre']} | {r['variant']} | not solved |" + " |" * 10)
            continue
        wall = r.get("wall_time")
        lines.append(
            f"| {r['manoeuvre']} | {r['variant']} | `{r['digest']}` | "
            f"{r['iterations']} ({r['first_stage_iterations']}) | {r['J_F']:.3f} | "
            f"{r['contact_sequence'].split(';')[0]} | {100 * r['board_rms']:.1f} cm | "
            f"{r['worst_event']:g} | {'yes' if r['ollie'] else 'no'} | "
            f"{'**yes**' if r['tracks'] else 'no'} | "
            f"{r['one_step_p90']:.2f} / {r['one_step_max']:.2f} | "
            f"{r['takeoff_bw']:.2f} / {r['landing_bw']:.2f} | "
            f"{'' if wall is None else f'{wall:.0f}'} |"
        )
    return "\n".join(lines) + "\n"


def distinct_results(rows: list[dict]) -> str:
    """One line: per manoeuvre, how many of its solves solved, how many
    distinct arrays they gave and how many track (the shipped file not counted)."""
    parts = []
    for m in dict.fromkeys(r["manoeuvre"] for r in rows):
        mine = [r for r in rows if r["manoeuvre"] == m and r["variant"] != "shipped"]
        solved = [r for r in mine if r["solved"]]
        tracking = sum(bool(r.get("tracks")) for r in solved)
        distinct = len({r["digest"] for r in solved})
        parts.append(
            f"{m}: {len(solved)} of {len(mine)} solved, {distinct} distinct, {tracking} track"
        )
    return "Per manoeuvre: " + "; ".join(parts) + ".\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--worker"]:
        manoeuvre, core, keep, out = argv[1:5]
        overrides = json.loads(argv[5]) if len(argv) > 5 else {}
        grid = json.loads(argv[6]) if len(argv) > 6 else None
        row = worker(manoeuvre, core, Path(keep), overrides, grid)
        Path(out).write_text(json.dumps(row, default=str))
        return 0
    from ollie_env.atomic import write_text_atomic
    from trajopt.formulation.config_file import load_config_file
    from trajopt.formulation.settings import MANOEUVRES, build_settings, parse_overrides
    from trajopt.solver.grid import add_start_grid_argument, check_bits

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("manoeuvres", nargs="+", choices=MANOEUVRES)
    parser.add_argument(
        "--cores", nargs="+", help="OpenBLAS core types (default: all this CPU runs)"
    )
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True, help="Markdown table to write")
    parser.add_argument("--keep", type=Path, help="folder to keep each solved reference in")
    parser.add_argument("--config", type=Path, help="TOML or YAML file of settings for every solve")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    add_start_grid_argument(parser)
    args = parser.parse_args(argv)
    try:
        check_bits(args.start_grid)
        overrides = {
            **(load_config_file(args.config) if args.config else {}),
            **parse_overrides(args.set),
        }
        for m in args.manoeuvres:  # bad settings fail now, not in a worker
            build_settings(m, overrides)
    except (FileNotFoundError, KeyError, TypeError, ValueError) as exc:
        raise SystemExit(f"error: {exc}") from None
    if args.out.suffix != ".md":
        raise SystemExit(f"error: --out must end in .md, got {args.out}")
    if args.jobs < 1:
        raise SystemExit("error: --jobs must be >= 1")
    cores = args.cores or runnable_cores(cpu_flags())
    unknown = sorted(set(cores) - set(CORE_TYPES))
    if unknown:
        raise SystemExit(f"error: unknown core types {unknown}; known: {sorted(CORE_TYPES)}")
    if not cores:
        raise SystemExit("error: no OpenBLAS core type to try on this CPU (x86-64 only)")
    keep = args.keep or Path(tempfile.mkdtemp(prefix="roundoff_"))
    keep.mkdir(parents=True, exist_ok=True)
    jobs = [(m, core) for m in args.manoeuvres for core in cores]
    print(f"{len(jobs)} solves, {args.jobs} at a time; references in {keep}", flush=True)
    rows = [shipped_row(m) for m in args.manoeuvres]
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = [
            pool.submit(run_job, m, core, keep, overrides, args.start_grid) for m, core in jobs
        ]
        for i, future in enumerate(futures, 1):
            row = future.result()
            rows.append(row)
            state = "tracks" if row.get("tracks") else "misses" if row["solved"] else "not solved"
            print(f"[{i}/{len(jobs)}] {row['manoeuvre']} {row['variant']}: {state}", flush=True)
    order = {m: i for i, m in enumerate(args.manoeuvres)}
    rows.sort(key=lambda r: (order[r["manoeuvre"]], r["variant"] != "shipped"))
    text = table(rows) + "\n" + distinct_results(rows)
    write_text_atomic(args.out, text)
    write_text_atomic(args.out.with_suffix(".json"), json.dumps(rows, indent=1, default=str))
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
