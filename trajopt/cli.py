"""Command line: ``python -m trajopt solve | check | report``."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from pathlib import Path

from ollie_env import metrics
from ollie_env.control import PHYSICS_RATE_GAINS
from ollie_env.reference import ReferenceError, ReferenceMotion
from trajopt.formulation.config_file import load_config_files
from trajopt.formulation.settings import (
    IMPACT_MAPS,
    MANOEUVRES,
    OBJECTIVES,
    build_settings,
    parse_overrides,
)
from trajopt.outputs.files import check_writable
from trajopt.solver.grid import add_start_grid_argument, check_bits, start_grid
from trajopt.solver.interrupt import Interrupted, handle_stop_signals


def _repeatable(parser, flag: str, dest: str, metavar: str, text: str) -> None:
    """An option that may be given several times, collected in a list."""
    parser.add_argument(
        flag, dest=dest, action="append", default=[], metavar=metavar, help=f"{text} (repeatable)"
    )


def _objective_option(parser) -> None:
    parser.add_argument(
        "--objective",
        choices=OBJECTIVES,
        help="minimise the effort with the wheels reaching min_wheel_height (effort, "
        "the default) or maximise the lower wheel's height at peak_node (height)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m trajopt", description="Trajectory optimisation of the ollie."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    solve = sub.add_parser("solve", help="solve a manoeuvre and write its reference")
    solve.add_argument("manoeuvre", type=str.upper, choices=MANOEUVRES)
    solve.add_argument("--out", type=Path, required=True, help="reference file to write (.npz)")
    solve.add_argument("--nodes", type=int, help="number of nodes N (default 60)")
    _repeatable(solve, "--set", "sets", "KEY=VALUE", "override a model or problem setting")
    _repeatable(
        solve, "--config", "config", "FILE", "TOML or YAML settings file (a later one's keys win)"
    )
    solve.add_argument(
        "--impact",
        choices=IMPACT_MAPS,
        help="tail impact map: the whole skater and board (system, the default), "
        "the board alone (board) or the paper's eq. 7 (paper)",
    )
    _objective_option(solve)
    solve.add_argument(
        "--design",
        metavar="KEY[,KEY...]",
        help="board geometry to optimise too (deck_length, wheelbase, ground_clearance)",
    )
    solve.add_argument("--warm-start", type=Path, help="reference file to start from")
    solve.add_argument("--seed", type=int, help="perturb the default guess with this seed")
    solve.add_argument("--figures", type=Path, help="also write figures to this folder")
    solve.add_argument("--quiet", action="store_true", help="no progress output")
    add_start_grid_argument(
        solve,
        "round every number IPOPT is given to BITS significand bits (32 is a good "
        "choice), so that the solve is the same on every machine; off by default",
    )
    solve.add_argument(
        "--allow-large",
        action="store_true",
        help="solve even a problem estimated to need over half of the machine's memory",
    )

    audit_cmd = sub.add_parser("audit", help="re-check reference files against the model")
    audit_cmd.add_argument("references", nargs="+", type=Path)

    bounds = sub.add_parser("bounds", help="which of the problem's bounds each reference reaches")
    bounds.add_argument("references", nargs="+", type=Path)
    bounds.add_argument(
        "--near",
        type=float,
        default=0.9,
        help="list the bounds used to at least this fraction of their limit (0: all; default 0.9)",
    )

    check = sub.add_parser("check", help="replay references in the pymunk simulator")
    check.add_argument("references", nargs="+", type=Path)
    check.add_argument("--hinge-kp", type=float, default=PHYSICS_RATE_GAINS.hinge_kp)
    check.add_argument("--hinge-kd", type=float, default=PHYSICS_RATE_GAINS.hinge_kd)
    check.add_argument("--leg-kp", type=float, default=PHYSICS_RATE_GAINS.leg_kp)
    check.add_argument("--leg-kd", type=float, default=PHYSICS_RATE_GAINS.leg_kd)
    check.add_argument(
        "--pd-rate",
        choices=("physics", "control"),
        default=PHYSICS_RATE_GAINS.rate,
        help="run the PD loop at every physics substep (default) or once per control step",
    )
    check.add_argument(
        "--one-step",
        action="store_true",
        help="also step the simulator once from every node and compare with the next "
        "(the per-node velocity defect)",
    )
    check.add_argument(
        "--events",
        action="store_true",
        help="also list each contact event the tracking replay misses, with the "
        "reference's gaps and forces around it",
    )
    check.add_argument(
        "--phases",
        action="store_true",
        help="also replay from the reference's state at the start of each phase (wheel "
        "lift, tail strike, peak, touchdown) to show where the replay loses it",
    )
    check.add_argument(
        "--from-node",
        type=int,
        action="append",
        default=[],
        metavar="N",
        help="with --phases: also replay from node N (repeatable)",
    )
    check.add_argument(
        "--contact-reach",
        type=float,
        default=0.0,
        help="how far the simulator's contact shapes reach beyond the model's contact "
        "points, m (SimConfig.contact_reach; 1e-4 makes a zero gap a touching contact)",
    )
    check.add_argument(
        "--video",
        type=Path,
        help="GIF of the tracking replay beside the reference (one reference), "
        "or a folder of GIFs (several)",
    )

    sweep = sub.add_parser("sweep", help="a parameter study: many solves on Ray")
    sweep.add_argument("manoeuvre", type=str.upper, choices=MANOEUVRES)
    sweep.add_argument("--out", type=Path, required=True, help="study folder")
    _repeatable(
        sweep, "--grid", "grid", "KEY=LO:HI:STEP|V1,V2", "a grid of one setting (their product)"
    )
    _repeatable(sweep, "--range", "ranges", "KEY=LO:HI", "a sampled range (with --samples)")
    sweep.add_argument("--samples", type=int, help="number of Sobol samples of the ranges")
    sweep.add_argument("--seed", type=int, default=0, help="the samples' seed")
    _repeatable(sweep, "--set", "sets", "KEY=VALUE", "a setting fixed for every point")
    _repeatable(sweep, "--config", "config", "FILE", "settings file for every point (as solve's)")
    _objective_option(sweep)
    sweep.add_argument(
        "--continuation",
        action="store_true",
        help="start each point from its nearest solved neighbour (cold if that fails)",
    )
    sweep.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="solves at once on a local Ray instance (default: the cores)",
    )
    sweep.add_argument("--address", help="an existing Ray cluster (e.g. ray://head:10001)")
    sweep.add_argument(
        "--time-limit", type=float, default=600.0, help="seconds per point (default 600)"
    )
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_start_grid_argument(
        sweep,
        "solve every point on the start grid (as solve --start-grid), so that a point "
        "gives the same result on whichever machine of a cluster solves it",
    )

    report = sub.add_parser(
        "report", help="figures and a summary for reference files or a study folder"
    )
    report.add_argument("references", nargs="+", type=Path, help="reference files or a study")
    report.add_argument("--out", type=Path, required=True, help="output folder")
    report.add_argument("--no-animation", action="store_true", help="skip the GIF")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if args.command == "solve":
            # the grid holds for the solve and its export (meta.solver.start_grid_bits)
            with start_grid(args.start_grid):
                return cmd_solve(args)
        if args.command == "audit":
            return cmd_audit(args)
        if args.command == "bounds":
            return cmd_bounds(args)
        if args.command == "report":
            return cmd_report(args)
        if args.command == "check":
            return cmd_check(args)
        if args.command == "sweep":
            return cmd_sweep(args)
    except (ValueError, KeyError, FileNotFoundError, ReferenceError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\n{args.command}: interrupted", file=sys.stderr)
        return 130
    return 1


def cmd_solve(args: argparse.Namespace) -> int:
    from trajopt.outputs.export import solution_reference
    from trajopt.outputs.two_pass import solve_cold_two_pass, solve_warm_two_pass

    if args.out.suffix != ".npz":
        raise ValueError(f"--out must end in .npz, got {args.out}")
    overrides: dict = load_config_files(args.config)
    overrides.update(parse_overrides(args.sets))
    if args.nodes is not None:
        overrides["nodes"] = args.nodes
    if args.impact is not None:
        overrides["impact"] = args.impact
    if args.objective is not None:
        overrides["objective"] = args.objective
    if args.design is not None:
        overrides["design"] = args.design
    params, settings = build_settings(args.manoeuvre, overrides)
    printer = None if args.quiet else print
    _check_memory(settings, args.allow_large)
    check_writable(args.out, "--out")
    if args.figures:
        check_writable(args.figures / "probe", "--figures")
    warm = ReferenceMotion.load(args.warm_start) if args.warm_start else None
    try:
        with handle_stop_signals():
            if warm is not None:
                result = solve_warm_two_pass(params, settings, warm, printer=printer)
            else:
                result = solve_cold_two_pass(params, settings, seed=args.seed, printer=printer)
    except Interrupted as stop:
        print(f"\n{settings.manoeuvre}: {stop}; nothing written", file=sys.stderr)
        return stop.exit_code
    except KeyboardInterrupt:
        print(f"\n{settings.manoeuvre}: interrupted; nothing written", file=sys.stderr)
        return 130
    # the settings the written solution solved (a second pass adds foot_clearance)
    settings = result.problem.settings
    ref = solution_reference(
        params,
        settings,
        result,
        warm_start=str(args.warm_start) if args.warm_start else None,
        seed=args.seed,
    )
    # the command that made the reference, to make it again
    ref.meta["command"] = shlex.join(["python", "-m", "trajopt", *getattr(args, "argv", [])])
    solved = ref.meta["solver"]["solved"]
    facts = ref.meta["solver"]["facts"]
    details = ref.meta["solver"]["fact_details"]
    print(
        f"\n{settings.manoeuvre}: {'SOLVED' if solved else 'NOT SOLVED'}  "
        f"({result.status}, {result.iterations} iterations, {result.wall_time:.1f} s)"
    )
    print(
        f"  J_F = {result.objective['J_F']:.4f}  J_tau = {result.objective['J_tau']:.4f}  "
        f"J_P = {result.objective['J_P']:.2e}  max |complementarity| = "
        f"{result.max_complementarity:.2e}"
    )
    print(
        f"  peak wheel height {metrics.peak_wheel_height(ref):.3f} m, "
        f"airtime {metrics.airtime(ref):.3f} s"
    )
    for name, holds in facts.items():
        print(f"  [{'x' if holds else ' '}] {name}: {details[name]}")
    if not solved:
        failed = args.out.with_suffix(".failed.npz")
        ref.save(failed)
        print("worst-violated constraints:")
        for name, row, col, value in result.worst_violations[:10]:
            print(f"  {name}[{row}, node {col}]: {value:.2e}")
        print(f"no reference written; debugging copy in {failed}", file=sys.stderr)
        return 1
    ref.save(args.out)
    print(f"wrote {args.out}")
    if args.figures:
        from trajopt.outputs.report import write_figures

        for path in write_figures(ref, args.figures, animation=True):
            print(f"wrote {path}")
    return 0


def _check_memory(settings, allow_large: bool) -> None:
    """Refuse a problem whose estimated memory is over half of what the machine has."""
    from trajopt.formulation.settings import estimated_memory_gb

    need = estimated_memory_gb(settings)
    try:
        have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 1e9
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return
    if need > 0.5 * have and not allow_large:
        raise ValueError(
            f"{settings.nodes} nodes need about {need:.1f} GB, over half of this machine's "
            f"{have:.1f} GB; use fewer nodes, or --allow-large to try anyway"
        )


def cmd_audit(args: argparse.Namespace) -> int:
    from trajopt.outputs.audit import TOLERANCES, audit

    worst = 0
    for path in args.references:
        ref = ReferenceMotion.load(path)
        result = audit(ref)
        status = "ok" if result.passed else "FAILED"
        print(f"{path}: {status}")
        for key, value in result.errors.items():
            mark = "" if value <= TOLERANCES[key] else "  <-- above " + f"{TOLERANCES[key]:.0e}"
            print(f"  {key:20s} {value:.2e}{mark}")
        worst = max(worst, 0 if result.passed else 1)
    return worst


def cmd_bounds(args: argparse.Namespace) -> int:
    from trajopt.outputs.bounds import bound_uses, format_bound_uses

    if not 0 <= args.near <= 1:
        raise ValueError(f"--near must lie in [0, 1], got {args.near}")
    for path in args.references:
        uses = bound_uses(ReferenceMotion.load(path))
        reached = [use.name for use in uses if use.reached]
        print(f"{path}: {len(reached)} bound(s) reached: {', '.join(reached) or 'none'}")
        print(format_bound_uses(uses, args.near))
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from ollie_env.replay import TrackingGains
    from ollie_env.sim import SimConfig
    from trajopt.outputs.check import (
        EVENT_TARGET,
        ONE_STEP_MAX,
        ONE_STEP_P90,
        check_replays,
        format_one_step,
        format_rows,
        one_step_summary,
        write_replay_gif,
    )
    from trajopt.outputs.event_misses import event_misses, format_event_misses
    from trajopt.outputs.replay_phases import format_phase_rows, phase_replays

    gains = TrackingGains(args.hinge_kp, args.hinge_kd, args.leg_kp, args.leg_kd, args.pd_rate)
    config = SimConfig(contact_reach=args.contact_reach)
    if args.video is not None and args.video.suffix.lower() not in ("", ".gif"):
        raise ValueError(f"--video must be a .gif file or a folder, got {args.video}")
    failed = False
    for path in args.references:
        ref = ReferenceMotion.load(path)
        # checked before any replay: a bad --from-node prints nothing for this file
        starts = _phase_starts(ref, args) if args.phases or args.from_node else {}
        rows, run = check_replays(ref, gains, config)
        print(format_rows(str(path), rows))
        failed = failed or not rows[-1].meets_targets
        if args.one_step:
            summary = one_step_summary(ref, config)
            print(format_one_step(summary))
            failed = failed or not summary.meets_targets
        if args.events:
            print("  events the tracking replay misses:")
            print(format_event_misses(event_misses(ref, run, EVENT_TARGET)))
        if starts:
            print(format_phase_rows(phase_replays(ref, gains, config, starts)))
        if args.video is not None:
            target = args.video
            if len(args.references) > 1 or args.video.suffix == "":
                target = args.video / f"{Path(path).stem}_tracking.gif"
            write_replay_gif(ref, run, target, f"{ref.manoeuvre} tracking")
            print(f"wrote {target}")
    print(
        "targets (tracking): board RMS <= 3 cm, every contact event within 2 nodes, ollie succeeded"
    )
    if args.one_step:
        print(
            f"targets (one step): 90th percentile <= {ONE_STEP_P90} m/s and max <= "
            f"{ONE_STEP_MAX} m/s away from the tail strike, <= {ONE_STEP_MAX} m/s at it"
        )
    return 1 if failed else 0


def _phase_starts(ref: ReferenceMotion, args: argparse.Namespace) -> dict[str, int]:
    """The phases' first nodes (with ``--phases``) and each ``--from-node``, checked."""
    from trajopt.outputs.replay_phases import phase_nodes

    starts = phase_nodes(ref) if args.phases else {}
    for node in args.from_node:
        if not 0 <= node < ref.nodes - 1:
            raise ValueError(
                f"--from-node must be a node with a step after it "
                f"(0 to {ref.nodes - 2}), got {node}"
            )
        starts.setdefault(f"node {node}", node)
    return dict(sorted(starts.items(), key=lambda item: item[1]))


def cmd_sweep(args: argparse.Namespace) -> int:
    from trajopt.studies.runner import run_study
    from trajopt.studies.space import build_space

    if args.workers < 1:
        raise ValueError(f"--workers must be at least 1, got {args.workers}")
    if not args.time_limit > 0:
        raise ValueError(f"--time-limit must be positive, got {args.time_limit}")
    check_bits(args.start_grid)
    fixed = load_config_files(args.config)
    fixed.update(parse_overrides(args.sets))
    if args.objective is not None:
        fixed["objective"] = args.objective
    space = build_space(args.manoeuvre, args.grid, args.ranges, args.samples, args.seed, fixed)
    check_writable(args.out / "study.json", "--out")
    command = shlex.join(["python", "-m", "trajopt", *args.argv])
    try:
        with handle_stop_signals():
            counts = run_study(
                args.manoeuvre,
                space,
                fixed,
                args.out,
                args.workers,
                args.address,
                args.time_limit,
                command,
                progress=not args.no_progress,
                continuation=args.continuation,
                start_grid=args.start_grid,
            )
    except Interrupted as stop:
        print(f"\nsweep: {stop}; the finished points stay in {args.out}", file=sys.stderr)
        return stop.exit_code
    print(
        f"{args.manoeuvre} study: {counts['solved']} solved, {counts['failed']} failed, "
        f"{counts['skipped']} done before; {args.out}"
    )
    return 0 if counts["failed"] == 0 else 1


def cmd_report(args: argparse.Namespace) -> int:
    from trajopt.outputs.report import write_report
    from trajopt.studies.report import is_study, write_study_report

    start = time.perf_counter()
    check_writable(args.out / "summary.md", "--out")
    studies = [p for p in args.references if is_study(p)]
    if studies:
        if len(args.references) > 1:
            raise ValueError("report draws one study folder at a time, or reference files")
        written = write_study_report(studies[0], args.out)
    else:
        refs = [ReferenceMotion.load(p) for p in args.references]
        written = write_report(refs, args.out, animation=not args.no_animation)
    for path in written:
        print(f"wrote {path}")
    print(f"report done in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
