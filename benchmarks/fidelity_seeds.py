"""Physical fidelity of a setting over several cold solves, not one.

One solve per setting says little: a setting moves the solve to another local
optimum (docs/physical_fidelity.md). This benchmark solves a manoeuvre from
the default guess and from seeded perturbations of it, for each variant of
the settings, and measures every solved reference as the issue's targets do:
the simulator's tracking replay (board RMS, worst contact event, ollie
succeeded), the one-step defects (p90 and maximum away from the strike) and
the peak take-off and landing GRFs.

    python benchmarks/fidelity_seeds.py SO --seeds 4 --jobs 2 \
        --variant default= \
        --variant "rate 1e-5=effort_rate_weight=1e-5" \
        --out benchmarks/results/fidelity_so.md

A variant is ``LABEL=KEY=VALUE,KEY=VALUE`` (``LABEL=`` for the defaults).
``--config FILE`` (repeatable, as ``trajopt solve``'s) sets a TOML or YAML
file's settings under every variant; a variant's own keys win:

    python benchmarks/fidelity_seeds.py OD --seeds 4 --variant popped= \
        --config configs/compliant_wheels.toml --config configs/ollie_down_popped.toml \
        --out benchmarks/results/fidelity_od_popped.md

Every solve is the CLI's: two passes under ``polish_foot_clearance``
(:mod:`trajopt.outputs.two_pass`; ``polish_foot_clearance=none`` for one).
Writes a Markdown table (medians, and how many solves meet each target) and
the rows as JSON beside it. ``--start-grid BITS`` solves every row on the
start grid (``trajopt.solver.grid``), so that the table is the same on every
machine.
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

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):  # one BLAS thread per solve
    os.environ.setdefault(_name, "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ollie_env.atomic import write_text_atomic  # noqa: E402
from ollie_env.sim import SimConfig  # noqa: E402
from trajopt.formulation.config_file import load_config_files  # noqa: E402
from trajopt.formulation.settings import MANOEUVRES, build_settings, parse_overrides  # noqa: E402
from trajopt.outputs.check import BOARD_RMS_TARGET, EVENT_TARGET, target_measures  # noqa: E402
from trajopt.outputs.export import solution_reference  # noqa: E402
from trajopt.outputs.two_pass import solve_cold_two_pass  # noqa: E402
from trajopt.solver.grid import (  # noqa: E402
    add_start_grid_argument,
    check_bits,
    set_start_grid_bits,
    start_grid,
)
from trajopt.solver.result import is_optimised  # noqa: E402


def parse_variant(text: str) -> tuple[str, dict[str, str]]:
    """``LABEL=KEY=VALUE,KEY=VALUE`` -> (label, overrides)."""
    label, sep, rest = text.partition("=")
    if not sep or not label:
        raise SystemExit(f"error: --variant {text!r} is not LABEL=KEY=VALUE,... (or LABEL=)")
    try:
        return label, parse_overrides([item for item in rest.split(",") if item])
    except ValueError as exc:
        raise SystemExit(f"error: --variant {text!r}: {exc}") from None


def variant_overrides(
    variants: list[str], configs: list[Path]
) -> list[tuple[str, dict[str, object]]]:
    """Each ``--variant``'s (label, overrides) on top of the ``--config`` files'
    settings (read in order, a later file's key over an earlier one's)."""
    try:
        base = load_config_files(configs)
    except (FileNotFoundError, ValueError) as exc:
        raise SystemExit(f"error: --config: {exc}") from None
    return [(label, {**base, **own}) for label, own in map(parse_variant, variants)]


def kept_path(folder: Path, manoeuvre: str, label: str, seed: int | None) -> Path:
    """Where ``--keep`` writes the reference of one (variant, seed)."""
    slug = "".join(c if c.isalnum() else "_" for c in label.lower()).strip("_") or "defaults"
    return folder / f"{manoeuvre.lower()}_{slug}_{'default' if seed is None else seed}.npz"


def run_one(job: tuple[str, str, dict[str, object], int | None, SimConfig, Path | None]) -> dict:
    """Solve one (variant, seed) and measure its reference in the simulator
    ``config``; keep it in the folder ``keep`` when one is given."""
    manoeuvre, label, overrides, seed, config, keep = job
    params, settings = build_settings(manoeuvre, overrides)
    start = time.perf_counter()
    result = solve_cold_two_pass(params, settings, seed=seed, printer=None)
    ref = solution_reference(params, result.problem.settings, result)
    row = {"variant": label, "seed": seed, "solved": bool(ref.meta["solver"]["solved"])}
    # the second pass is written with its own settings (foot_clearance set)
    row["second_pass"] = result.problem.settings.foot_clearance != settings.foot_clearance
    row["wall_time"] = time.perf_counter() - start
    if not row["solved"]:
        return row
    if keep is not None:
        ref.save(kept_path(keep, manoeuvre, label, seed))
    row.update(contact_sequence=result.contact_sequence, **target_measures(ref, config))
    return row


def describe(row: dict) -> str:
    """One progress line for a finished solve."""
    head = f"{row['variant'] or 'defaults'} seed {row['seed']}"
    if not row["solved"]:
        return f"{head}: not solved ({row['wall_time']:.0f} s)"
    return (
        f"{head}: RMS {100 * row['board_rms']:.1f} cm, event {row['worst_event']:g}, "
        f"ollie {'yes' if row['ollie'] else 'no'}, one step p90 {row['one_step_p90']:.2f} "
        f"({row['wall_time']:.0f} s)"
    )


def _median(rows: list[dict], key: str) -> float:
    values = [r[key] for r in rows if r[key] != float("inf")]
    return statistics.median(values) if values else float("inf")


def table(manoeuvre: str, rows: list[dict], labels: list[str]) -> str:
    lines = [
        f"| {manoeuvre} variant | solved | tracks (RMS <= {BOARD_RMS_TARGET * 100:g} cm, "
        f"events <= {EVENT_TARGET:g}, ollie) | ollie succeeds | median board RMS | "
        "median one step p90 / max [m/s] | median take-off / landing [BW] | "
        "optimised contact sequence | median wall [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label in labels:
        mine = [r for r in rows if r["variant"] == label]
        ok = [r for r in mine if r["solved"]]
        if not ok:
            lines.append(f"| {label or 'defaults'} | 0/{len(mine)} | | | | | | | |")
            continue
        lines.append(
            f"| {label or 'defaults'} | {len(ok)}/{len(mine)} | "
            f"{sum(r['tracks'] for r in ok)}/{len(ok)} | {sum(r['ollie'] for r in ok)}/{len(ok)} | "
            f"{100 * _median(ok, 'board_rms'):.1f} cm | "
            f"{_median(ok, 'one_step_p90'):.2f} / {_median(ok, 'one_step_max'):.2f} | "
            f"{_median(ok, 'takeoff_bw'):.2f} / {_median(ok, 'landing_bw'):.2f} | "
            f"{sum(is_optimised(r['contact_sequence']) for r in ok)}/{len(ok)} | "
            f"{_median(ok, 'wall_time'):.0f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("manoeuvre", choices=MANOEUVRES)
    parser.add_argument("--seeds", type=int, default=4, help="seeded solves besides the default")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--variant", action="append", required=True, help="LABEL=KEY=VALUE,...")
    parser.add_argument(
        "--config",
        type=Path,
        action="append",
        default=[],
        help="TOML or YAML file of settings under every variant (repeatable)",
    )
    parser.add_argument("--out", type=Path, required=True, help="Markdown table to write")
    parser.add_argument(
        "--contact-reach",
        type=float,
        default=0.0,
        help="the simulator's SimConfig.contact_reach for the measurements, m",
    )
    parser.add_argument("--keep", type=Path, help="folder to keep each solved reference in")
    add_start_grid_argument(parser)
    args = parser.parse_args(argv)
    if args.seeds < 0 or args.jobs < 1:
        raise SystemExit("error: --seeds must be >= 0 and --jobs >= 1")
    try:
        check_bits(args.start_grid)
    except ValueError as exc:
        raise SystemExit(f"error: --start-grid: {exc}") from None
    try:
        config = SimConfig(contact_reach=args.contact_reach)
    except ValueError as exc:
        raise SystemExit(f"error: --contact-reach: {exc}") from None
    if args.out.suffix != ".md":
        raise SystemExit(f"error: --out must end in .md, got {args.out}")
    variants = variant_overrides(args.variant, args.config)
    for label, overrides in variants:  # bad settings fail now, not in a worker
        try:
            build_settings(args.manoeuvre, overrides)
        except (KeyError, TypeError, ValueError) as exc:
            raise SystemExit(f"error: --variant {label!r}: {exc}") from None
    seeds = [None, *range(args.seeds)]
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
    jobs = [
        (args.manoeuvre, label, o, seed, config, args.keep)
        for label, o in variants
        for seed in seeds
    ]
    rows = []
    # every solve, in this process or a worker, on the same grid
    grid = {"initializer": set_start_grid_bits, "initargs": (args.start_grid,)}
    pool = ProcessPoolExecutor(args.jobs, **grid) if args.jobs > 1 else None
    try:
        with start_grid(args.start_grid):
            for row in pool.map(run_one, jobs) if pool else map(run_one, jobs):
                rows.append(row)
                print(f"[{len(rows)}/{len(jobs)}] {describe(row)}", flush=True)
    finally:
        if pool:
            pool.shutdown()
    text = table(args.manoeuvre, rows, [label for label, _ in variants])
    write_text_atomic(args.out, text)
    write_text_atomic(args.out.with_suffix(".json"), json.dumps(rows, indent=1, default=str))
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
