"""Where a solve's time goes inside IPOPT, stage by stage.

Runs one manoeuvre's first pass (its scheduled stages, from the default
guess, as the CLI's first pass does) with IPOPT's timing statistics on, and
reads IPOPT's own output: per stage the iterations, how many needed the
Hessian regularised (an inertia correction, each one more factorisation of
the KKT system), and how the stage's time splits between the linear
solver (MUMPS), the function evaluations and the rest. The output options
change nothing in the solve.

    python benchmarks/ipopt_profile.py SO --out benchmarks/results/ipopt_profile_so.md
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
from pathlib import Path

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):  # the solver's one BLAS thread
    os.environ.setdefault(_name, "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ollie_env.atomic import write_text_atomic  # noqa: E402
from trajopt.formulation.settings import MANOEUVRES, build_settings, parse_overrides  # noqa: E402
from trajopt.solver import solve as solve_module  # noqa: E402
from trajopt.solver.stages import SCHEDULED_STAGES, stage_label  # noqa: E402

#: an IPOPT iteration line: iteration (r: restoration), objective, inf_pr,
#: inf_du, lg(mu), ||d||, lg(rg) ("-" where the Hessian was not regularised)
ITERATION = re.compile(r"^\s*\d+r?\s+\S+\s+\S+\s+\S+\s+\S+\s+\S+\s+(\S+)\s")
TIMER = re.compile(r"^\s*([\w ]+?)\.+:\s+[\d.]+ \(sys:\s+[\d.]+ wall:\s+([\d.]+)\)")


def parse_output(text: str) -> dict:
    """Iterations, regularised iterations and the wall times [s] of IPOPT's
    output for one run (print level 5, timing statistics on)."""
    regularised = iterations = 0
    timers: dict[str, float] = {}
    for line in text.splitlines():
        match = ITERATION.match(line)
        if match:
            iterations += 1
            regularised += match.group(1) != "-"
            continue
        match = TIMER.match(line)
        if match:
            timers[match.group(1)] = float(match.group(2))
    return {
        "iterations": max(iterations - 1, 0),  # the table lists iteration 0 too
        "regularised": regularised,
        "total": timers.get("OverallAlgorithm", 0.0),
        "linear_solver": timers.get("PDSystemSolverTotal", 0.0),
        "function_evals": timers.get("Function Evaluations", 0.0),
    }


def profile(manoeuvre: str, overrides: dict[str, str]) -> list[dict]:
    """The first pass's scheduled stages of ``manoeuvre``, each parsed by :func:`parse_output`."""
    folder = Path(tempfile.mkdtemp(prefix="ipopt_profile_"))
    outputs: list[Path] = []
    plain = solve_module.ipopt_options

    def with_output(stage, warm):
        opts = plain(stage, warm)
        outputs.append(folder / f"stage{len(outputs) + 1}.txt")
        opts.update(
            {
                "ipopt.output_file": str(outputs[-1]),
                "ipopt.file_print_level": 5,
                "ipopt.print_timing_statistics": "yes",
            }
        )
        return opts

    solve_module.ipopt_options = with_output
    try:
        params, settings = build_settings(manoeuvre, overrides)
        solve_module.solve(params, settings, stages=SCHEDULED_STAGES, printer=None)
    finally:
        solve_module.ipopt_options = plain
    rows = []
    for index, (stage, path) in enumerate(zip(SCHEDULED_STAGES, outputs)):
        rows.append({"stage": stage_label(index, stage), **parse_output(path.read_text())})
        path.unlink()
    folder.rmdir()
    return rows


def table(manoeuvre: str, rows: list[dict]) -> str:
    lines = [
        f"| {manoeuvre}, first pass | iterations | regularised | wall [s] | "
        "linear solver [%] | function evaluations [%] | rest [%] |",
        "|---|---|---|---|---|---|---|",
    ]
    every = {
        "stage": "all",
        **{k: sum(r[k] for r in rows) for k in rows[0] if k != "stage"},
    }
    for r in [*rows, every]:
        total = max(r["total"], 1e-9)
        linear, evals = r["linear_solver"] / total, r["function_evals"] / total
        lines.append(
            f"| {r['stage']} | {r['iterations']} | "
            f"{100 * r['regularised'] / max(r['iterations'], 1):.0f} % | {r['total']:.1f} | "
            f"{100 * linear:.0f} | {100 * evals:.0f} | {100 * (1 - linear - evals):.0f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("manoeuvre", choices=MANOEUVRES)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--out", type=Path, help="Markdown table to write")
    args = parser.parse_args(argv)
    try:
        overrides = parse_overrides(args.set)
        build_settings(args.manoeuvre, overrides)
    except (KeyError, TypeError, ValueError) as exc:
        raise SystemExit(f"error: --set: {exc}") from None
    text = table(args.manoeuvre, profile(args.manoeuvre, overrides))
    print(text, end="")
    if args.out is not None:
        write_text_atomic(args.out, text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
