"""Cold-start benchmark of the trajectory optimiser.

For each manoeuvre: one solve from the default deterministic guess and K
solves from seeded perturbations of it (the same path a user's
``python -m trajopt solve`` takes, retry ladder included). Prints success rate,
median and max wall time, IPOPT iterations and how IPOPT's time splits
between function evaluations and the rest; writes the table as Markdown and
the raw rows as JSON.

    python benchmarks/trajopt_bench.py --seeds 20 --jobs 2 --out benchmarks/results

``--first-seed S --no-default-guess`` extends an earlier run with seeds S to
S+K-1 (K = ``--seeds``) in a new ``--out``. ``--only-seeds default,4,9``
solves just those guesses (say, the seeds of an earlier run that a setting
can change), in that order.

``--merge DIR DIR ... --out OUT`` writes one table of finished runs.

``--set KEY=VALUE`` (repeatable) benchmarks a setting instead of the defaults;
give it its own ``--out``. ``--keep DIR`` also writes each solved reference
there (``so_default.npz``, ``so_seed3.npz``, ...), so that the same solves can
be replayed: ``python -m trajopt check DIR/*.npz``. ``--replay`` measures each
solved reference as the physical-fidelity targets do
(:func:`trajopt.outputs.check.target_measures`) and replays it from each
phase (``trajopt.outputs.replay_phases``), and the table gains how many
pass the tracking check, their median board RMS and how many track from
every phase. ``--rereplay`` measures a finished run's kept references again
(``--out`` and ``--keep`` as the run's), without solving: the replay columns
on the simulator of now, after a change to it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

# one BLAS thread per solve (set before NumPy loads its BLAS): with two solves
# in parallel on two cores, a second thread per solve only spins against the
# other solve (SO: 53 s instead of 55 s per solve, a third of the system time)
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ollie_env.atomic import write_text_atomic  # noqa: E402
from ollie_env.reference import ReferenceMotion  # noqa: E402
from trajopt.formulation.settings import MANOEUVRES, build_settings, parse_overrides  # noqa: E402
from trajopt.outputs.check import ONE_STEP_MAX, ONE_STEP_P90, target_measures  # noqa: E402
from trajopt.outputs.export import solution_reference  # noqa: E402
from trajopt.outputs.replay_phases import phase_replays  # noqa: E402
from trajopt.outputs.two_pass import solve_cold_two_pass  # noqa: E402


def kept_path(folder: Path, manoeuvre: str, seed: int | None) -> Path:
    """Where ``--keep`` writes the reference of one (manoeuvre, seed)."""
    return folder / f"{manoeuvre.lower()}_{'default' if seed is None else f'seed{seed}'}.npz"


def seed_list(count: int, first: int = 1, default_guess: bool = True) -> list[int | None]:
    """The guesses a run solves, in order: None (the default guess) unless
    ``default_guess`` is false, then seeds ``first`` to ``first + count - 1``."""
    if count < 0 or first < 1:
        raise ValueError(f"--seeds must be >= 0 and --first-seed >= 1 (got {count}, {first})")
    seeds: list[int | None] = [None] if default_guess else []
    seeds += range(first, first + count)
    if not seeds:
        raise ValueError("nothing to solve: --seeds 0 with --no-default-guess")
    return seeds


def parse_seed_ids(text: str) -> list[int | None]:
    """``--only-seeds``: comma-separated seed numbers (>= 1), ``default`` for the
    default guess; each at most once."""
    seeds: list[int | None] = []
    for item in (part.strip() for part in text.split(",")):
        if item == "default":
            seed = None
        elif item.isdigit() and int(item) >= 1:
            seed = int(item)
        else:
            raise ValueError(f"--only-seeds: {item!r} is neither a seed >= 1 nor 'default'")
        if seed in seeds:
            raise ValueError(f"--only-seeds: {item!r} is given twice")
        seeds.append(seed)
    return seeds


def merged_rows(folders: list[Path]) -> list[dict]:
    """The rows of finished runs (each folder's ``trajopt_bench.json``), one
    list; a (manoeuvre, seed) solved in two of them is an error."""
    rows: list[dict] = []
    seen: dict[tuple[str, int | None], Path] = {}
    for folder in folders:
        results = folder / "trajopt_bench.json"
        if not results.is_file():
            raise FileNotFoundError(f"no run in {folder} ({results} missing)")
        for row in json.loads(results.read_text()):
            key = (row["manoeuvre"], row["seed"])
            if key in seen:
                raise ValueError(f"{key[0]} seed {key[1]} is in both {seen[key]} and {folder}")
            seen[key] = folder
            rows.append(row)
    return rows


def replay_measures(ref: ReferenceMotion) -> dict:
    """The ``--replay`` columns of one solved reference: the targets' measures
    and the tracking replay from each phase."""
    return {
        **target_measures(ref),
        "phases": {
            r.phase: {"node": r.node, "board_rms": r.row.board_rms, "meets": r.row.meets_targets}
            for r in phase_replays(ref)
        },
    }


def rereplay(rows: list[dict], keep: Path) -> list[dict]:
    """``rows`` with their replay columns measured again from the references
    kept in ``keep``; every solved row's file must be there."""

    def path(row: dict) -> Path:
        return kept_path(keep, row["manoeuvre"], row["seed"])

    missing = [str(path(r)) for r in rows if r["solved"] and not path(r).is_file()]
    if missing:
        raise FileNotFoundError(f"kept references missing: {', '.join(missing)}")
    return [
        {**r, **replay_measures(ReferenceMotion.load(path(r)))} if r["solved"] else r for r in rows
    ]


def run_one(job: tuple[str, int | None, int, dict[str, str], Path | None, bool]) -> dict:
    manoeuvre, seed, nodes, overrides, keep, replay = job
    params, settings = build_settings(manoeuvre, {**overrides, "nodes": nodes})
    start = time.perf_counter()
    result = solve_cold_two_pass(params, settings, seed=seed, printer=None)
    wall = time.perf_counter() - start
    ref = solution_reference(params, result.problem.settings, result)
    # every stage of both passes, each once (result.timing holds the last pass's alone)
    evals = sum(entry.get("function_eval_time", 0.0) for entry in result.stage_log)
    solved = bool(ref.meta["solver"]["solved"])
    if keep is not None and solved:
        ref.save(kept_path(keep, manoeuvre, seed))
    row = {
        "manoeuvre": manoeuvre,
        "seed": seed,
        "solved": solved,
        "status": result.status,
        "J_P": result.objective["J_P"],
        # the effort terms, to tell two optima of one problem apart
        "J_F": result.objective["J_F"],
        "J_tau": result.objective["J_tau"],
        "iterations": result.iterations,
        "wall_time": wall,
        "function_eval_time": evals,
        "attempts": max(entry.get("attempt", 1) for entry in result.stage_log),
        "contact_sequence": result.contact_sequence,
        "stages": [
            {
                **{k: entry[k] for k in ("stage", "status", "iterations", "J_P")},
                # the retry ladder's attempt; the second pass's entries have none
                "attempt": entry.get("attempt"),
                "pass": entry.get("pass", 1),
                # the largest J_P of the stage where it is watched (unscheduled stages)
                "peak_J_P": entry["peak_J_P"],
                "wall_time": entry["wall_time"],
            }
            for entry in result.stage_log
        ],
    }
    if replay and solved:  # after the wall time: the replay is not the solve's
        row.update(replay_measures(ref))
    return row


def meets_one_step(row: dict) -> bool:
    """A replayed row meets the one-step targets. Rows written before
    ``one_step_meets`` was recorded (2026-12-24) are judged away from the
    strike alone, as their p90 and maximum allow."""
    if "one_step_meets" in row:
        return bool(row["one_step_meets"])
    return row["one_step_p90"] <= ONE_STEP_P90 and row["one_step_max"] <= ONE_STEP_MAX


def table(rows: list[dict], nodes: int) -> str:
    """Markdown: one row per manoeuvre, in the toolkit's order. Rows with a
    replay (``--replay``) add how many solved references pass the tracking
    check and their median board RMS, and (rows with ``phases``, since
    2026-12-23) how many track from every phase (``check --phases``: from
    their own state at the wheel lift, the strike, the peak and the
    touchdown as well as from node 0) and how many meet the one-step
    targets; rows that carry ``J_F`` (since 2026-12-23) add the solved ones'
    median J_F."""
    replayed = any("tracks" in r for r in rows)
    efforts = any("J_F" in r for r in rows)
    phased = any("phases" in r for r in rows)
    stepped = any("one_step_p90" in r for r in rows)
    head = (
        f"| manoeuvre (N = {nodes}) | solved | optimised contact sequence | median wall [s] | "
        "max wall [s] | median iterations | function evals / IPOPT rest [%] |"
    )
    if replayed:
        head += " passes the tracking check | median board RMS |"
    if phased:
        head += " tracks from every phase |"
    if stepped:
        head += " meets the one-step targets |"
    if efforts:
        head += " median J_F |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for m in sorted({r["manoeuvre"] for r in rows}, key=MANOEUVRES.index):
        mine = [r for r in rows if r["manoeuvre"] == m]
        walls = [r["wall_time"] for r in mine]
        evals = sum(r["function_eval_time"] for r in mine) / max(sum(walls), 1e-9)
        # "optimised; kept by the second pass": the first pass's own sequence
        optimised = sum(r["solved"] and r["contact_sequence"].startswith("optimised") for r in mine)
        line = (
            f"| {m} | {sum(r['solved'] for r in mine)}/{len(mine)} | {optimised}/{len(mine)} | "
            f"{statistics.median(walls):.1f} | {max(walls):.1f} | "
            f"{statistics.median(r['iterations'] for r in mine):.0f} | "
            f"{100 * evals:.0f} / {100 * (1 - evals):.0f} |"
        )
        if replayed:
            measured = [r for r in mine if "tracks" in r]
            rms = statistics.median(r["board_rms"] for r in measured) if measured else None
            line += f" {sum(r['tracks'] for r in measured)}/{len(measured)} | " + (
                f"{100 * rms:.1f} cm |" if rms is not None else " |"
            )
        if phased:
            phases = [r["phases"] for r in mine if "phases" in r]
            every = sum(all(p["meets"] for p in ph.values()) for ph in phases)
            line += f" {every}/{len(phases)} |"
        if stepped:
            stepping = [r for r in mine if "one_step_p90" in r]
            line += f" {sum(meets_one_step(r) for r in stepping)}/{len(stepping)} |"
        if efforts:
            solved = [r["J_F"] for r in mine if r["solved"] and "J_F" in r]
            line += f" {statistics.median(solved):.3f} |" if solved else " |"
        lines.append(line)
    return "\n".join(lines)


def write_rows(rows: list[dict], out: Path) -> None:
    """A run's rows as ``out/trajopt_bench.json`` (atomically)."""
    write_text_atomic(out / "trajopt_bench.json", json.dumps(rows, indent=1))


def write_table(rows: list[dict], out: Path, nodes: int) -> None:
    """A run's table, printed and written to ``out/trajopt_bench.md``."""
    text = table(rows, nodes)
    print(text)
    write_text_atomic(out / "trajopt_bench.md", text + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--manoeuvres", nargs="+", default=list(MANOEUVRES))
    parser.add_argument("--seeds", type=int, default=20, help="perturbed guesses per manoeuvre")
    parser.add_argument(
        "--first-seed",
        type=int,
        default=1,
        help="number of the first perturbed guess (to extend an earlier run)",
    )
    parser.add_argument(
        "--no-default-guess",
        action="store_true",
        help="solve only the perturbed guesses, not the default one",
    )
    parser.add_argument(
        "--only-seeds",
        metavar="LIST",
        help="solve just these guesses, comma-separated ('default' for the default guess); "
        "replaces --seeds, --first-seed and --no-default-guess",
    )
    parser.add_argument("--nodes", type=int, default=60)
    parser.add_argument("--jobs", type=int, default=2, help="parallel solves")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="a setting for every solve"
    )
    parser.add_argument("--keep", type=Path, help="folder to write each solved reference to")
    parser.add_argument(
        "--replay", action="store_true", help="also replay each solved reference in the simulator"
    )
    parser.add_argument(
        "--rereplay",
        action="store_true",
        help="measure the run in --out again from its --keep folder, without solving",
    )
    parser.add_argument(
        "--merge",
        type=Path,
        nargs="+",
        metavar="DIR",
        help="write one table for the finished runs in these folders to --out, without solving",
    )
    args = parser.parse_args(argv)
    if args.merge:
        return merge_main(args.merge, args.out, args.nodes)
    if args.rereplay:
        return rereplay_main(args.out, args.keep, args.nodes)
    try:  # a bad setting fails now, not in a worker
        overrides = parse_overrides(args.set)
        for m in args.manoeuvres:
            build_settings(m.upper(), overrides)
    except (KeyError, TypeError, ValueError) as exc:
        raise SystemExit(f"error: --set: {exc}") from None
    try:
        if args.only_seeds is not None:
            seeds = parse_seed_ids(args.only_seeds)
        else:
            seeds = seed_list(args.seeds, args.first_seed, not args.no_default_guess)
    except ValueError as exc:
        raise SystemExit(f"error: {exc}") from None
    jobs = [
        (m.upper(), seed, args.nodes, overrides, args.keep, args.replay)
        for m in args.manoeuvres
        for seed in seeds
    ]
    rows = []
    args.out.mkdir(parents=True, exist_ok=True)
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for row in pool.map(run_one, jobs):
            rows.append(row)
            # rows so far, so that a run stopped early keeps what it measured
            write_rows(rows, args.out)
            print(
                f"{row['manoeuvre']} seed={row['seed']}: "
                f"{'solved' if row['solved'] else 'FAILED'} in {row['wall_time']:.1f} s, "
                f"{row['iterations']} iterations, attempts {row['attempts']}",
                flush=True,
            )
    write_table(rows, args.out, args.nodes)
    return 0


def merge_main(folders: list[Path], out: Path, nodes: int) -> int:
    """``--merge``: the rows of several runs (say, seeds 1-9 and 10-20) in one
    JSON and one table in ``out``."""
    if any(out.resolve() == folder.resolve() for folder in folders):
        raise SystemExit(f"error: --merge: --out {out} is one of the runs; give it its own folder")
    try:
        rows = merged_rows(folders)
    except (FileNotFoundError, ValueError) as exc:
        raise SystemExit(f"error: --merge: {exc}") from None
    out.mkdir(parents=True, exist_ok=True)
    write_rows(rows, out)
    write_table(rows, out, nodes)
    return 0


def rereplay_main(out: Path, keep: Path | None, nodes: int) -> int:
    """``--rereplay``: the run's JSON and table rewritten with new replays."""
    results = out / "trajopt_bench.json"
    if keep is None or not results.is_file():
        raise SystemExit(f"error: --rereplay needs --keep and a finished run in --out ({results})")
    try:
        rows = rereplay(json.loads(results.read_text()), keep)
    except FileNotFoundError as exc:
        raise SystemExit(f"error: {exc}") from None
    write_rows(rows, out)
    write_table(rows, out, nodes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
