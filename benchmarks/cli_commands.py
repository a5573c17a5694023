"""Run the README's command list and time each command.

Each command runs from the repository root with its outputs under a
temporary folder (``refs/`` and ``report/`` point there); the table of exit
codes and wall times goes to ``docs/commands.md`` (or ``--out``).

    python benchmarks/cli_commands.py
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ollie_env.atomic import write_text_atomic  # noqa: E402

#: (command, what it should do); {tmp} is the temporary output folder
COMMANDS = [
    ("python -m trajopt solve SO --out {tmp}/so.npz --figures {tmp}/so/", "solves (exit 0)"),
    ("python -m trajopt solve SO --out {tmp}/refs/so.npz", "solves (exit 0)"),
    (
        "python -m trajopt solve OD --set step_height=0.25 --set rider_mass=60 "
        "--out {tmp}/refs/od.npz",
        "solves (exit 0)",
    ),
    (
        "python -m trajopt solve SO --nodes 80 --warm-start ollie_env/references/so.npz "
        "--out {tmp}/refs/so80.npz",
        "solves (exit 0)",
    ),
    (
        "python -m trajopt solve SO --impact board --out {tmp}/refs/so_board.npz",
        "solves (exit 0)",
    ),
    (
        "python -m trajopt solve SO --impact paper --out {tmp}/refs/so_paper.npz",
        "does not solve (exit 1): eq. 7 leaves the tail falling",
    ),
    (
        "python -m trajopt solve SO --config configs/rigid_wheels.toml "
        "--out {tmp}/refs/so_rigid.npz",
        "solves (exit 0)",
    ),
    (
        "python -m trajopt solve OD --config configs/ollie_down_roll_off.toml "
        "--out {tmp}/refs/od_roll_off.npz",
        "solves (exit 0)",
    ),
    (
        "python -m trajopt solve SO --start-grid 32 --out {tmp}/refs/so_grid.npz",
        "solves (exit 0)",
    ),
    ("python -m trajopt audit ollie_env/references/*.npz", "passes (exit 0)"),
    (
        "python -m trajopt bounds ollie_env/references/*.npz",
        "prints the bounds each file reaches (exit 0)",
    ),
    (
        "python -m trajopt check ollie_env/references/*.npz",
        "prints the table; exit 0 (all four meet the tracking targets)",
    ),
    (
        "python -m trajopt check --one-step ollie_env/references/*.npz",
        "prints the table; exit 0 (all four meet the one-step targets)",
    ),
    (
        "python -m trajopt check ollie_env/references/so.npz --video {tmp}/so_check.gif",
        "writes the GIF; exit 0 (SO meets the tracking targets)",
    ),
    (
        "python -m trajopt check --events ollie_env/references/*.npz",
        "prints the table and the missed events (none); exit 0",
    ),
    (
        "python -m trajopt report ollie_env/references/*.npz --out {tmp}/report/all/",
        "writes the report (exit 0)",
    ),
    (
        "python -m trajopt sweep SO --grid rider_mass=55:95:10 --grid deck_length=0.75,0.8 "
        "--out {tmp}/studies/so_mass_length --no-progress",
        "solves the 10 points (exit 0; 1 where a point fails)",
    ),
    (
        "python -m trajopt sweep OD --samples 20 --range step_height=0.1:0.5 "
        "--range rider_mass=55:95 --seed 0 --out {tmp}/studies/od_steps --no-progress",
        "solves the 20 points (exit 0; 1 where a point fails)",
    ),
    (
        "python -m trajopt sweep SO --grid rider_mass=55:95:10 --continuation "
        "--out {tmp}/studies/so_warm --no-progress",
        "solves the 5 points, warm from neighbours (exit 0; 1 where a point fails)",
    ),
    (
        "python -m trajopt solve SO --objective height --set step_factor_max=1.5 "
        "--out {tmp}/refs/so_high.npz",
        "solves (exit 0)",
    ),
    (
        "python -m trajopt solve SO --objective height --design deck_length,wheelbase "
        "--config configs/rigid_wheels.toml "
        "--set step_factor_max=1.5 --out {tmp}/refs/so_board.npz",
        "solves (exit 0)",
    ),
    (
        "python -m training.evaluate training/policies/so/model.zip --episodes 100 "
        "--baseline --out {tmp}/so_eval.json",
        "evaluates (exit 0)",
    ),
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "commands.md")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for template, expected in COMMANDS:
            command = template.format(tmp=tmp)
            start = time.perf_counter()
            result = subprocess.run(
                command,
                shell=True,
                cwd=ROOT,
                capture_output=True,
                text=True,
                env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},
            )
            wall = time.perf_counter() - start
            shown = template.replace("{tmp}/", "")
            print(f"{wall:7.1f} s  exit {result.returncode}  {shown}", flush=True)
            rows.append((shown, result.returncode, wall, expected))
    lines = [
        "# The README's commands, timed",
        "",
        "Made by `python benchmarks/cli_commands.py` on the 2-core development machine",
        f"({time.strftime('%Y-%m-%d')}), one command at a time, outputs in a temporary folder.",
        "",
        "| command | exit | wall time | expected |",
        "|---|---|---|---|",
    ]
    for shown, code, wall, expected in rows:
        lines.append(f"| `{shlex.join(shlex.split(shown))}` | {code} | {wall:.1f} s | {expected} |")
    write_text_atomic(args.out, "\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
