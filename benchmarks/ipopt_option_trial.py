"""Try IPOPT options in some stages of a solve, without changing the code.

Runs ``python -m trajopt ARGS`` (the CLI, any subcommand) with the given
IPOPT options added to every stage of the named modes ("smooth", "coulomb",
"unscheduled"; :func:`trajopt.solver.stages.stage_mode`). The options reach
IPOPT as ``ipopt.NAME``; values are read as numbers where they parse as
numbers. For experiments whose result goes into docs/benchmarks.md: the
shipped defaults stay in :func:`trajopt.solver.stages.ipopt_options`.

    python benchmarks/ipopt_option_trial.py --modes coulomb \\
        --option hessian_approximation=limited-memory \\
        -- solve SO --out /tmp/so_lbfgs.npz --set polish_foot_clearance=none
"""

from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from trajopt.solver import solve as solve_module  # noqa: E402
from trajopt.solver.stages import stage_mode  # noqa: E402

MODES = ("smooth", "coulomb", "unscheduled")


def parse_option(text: str) -> tuple[str, object]:
    """``NAME=VALUE`` -> (``ipopt.NAME``, VALUE as int, float or str)."""
    name, sep, value = text.partition("=")
    if not sep or not name or not value:
        raise ValueError(f"--option needs NAME=VALUE, got {text!r}")
    for kind in (int, float):
        try:
            return f"ipopt.{name}", kind(value)
        except ValueError:
            continue
    return f"ipopt.{name}", value


def install(modes: set[str], options: dict[str, object]) -> None:
    """Add ``options`` to the IPOPT options of every stage whose mode is in ``modes``."""
    plain = solve_module.ipopt_options

    def with_options(stage, warm):
        opts = plain(stage, warm)
        if stage_mode(stage) in modes:
            opts.update(options)
        return opts

    solve_module.ipopt_options = with_options


def main(argv: list[str] | None = None) -> None:
    """Parse, install the options, run the CLI; exits with the CLI's code (SystemExit)."""
    argv = sys.argv[1:] if argv is None else argv
    if "--" not in argv:
        raise SystemExit("error: give the CLI's arguments after '--' (say: -- solve SO --out F)")
    split = argv.index("--")
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", required=True, help=f"comma-separated, of {', '.join(MODES)}")
    parser.add_argument("--option", action="append", default=[], metavar="NAME=VALUE")
    args = parser.parse_args(argv[:split])
    modes = {m.strip() for m in args.modes.split(",")}
    unknown = modes - set(MODES)
    if unknown:
        raise SystemExit(f"error: --modes: unknown {sorted(unknown)}; choose from {MODES}")
    try:
        options = dict(parse_option(text) for text in args.option)
    except ValueError as exc:
        raise SystemExit(f"error: {exc}") from None
    if not options:
        raise SystemExit("error: give at least one --option NAME=VALUE")
    install(modes, options)
    sys.argv = ["trajopt", *argv[split + 1 :]]
    runpy.run_module("trajopt", run_name="__main__")  # raises SystemExit with its code


if __name__ == "__main__":
    main()
