"""Solve a family of standing ollies over rider mass by continuation.

Each rider's reference is warm-started from its nearest neighbour's,
beginning at the shipped SO reference, so the family moves smoothly with the
mass: the same contact sequence and nearby efforts, which is what one policy
for many riders needs. Independent cold solves land in different local optima
(see ``docs/training.md``).

    python -m training.riders_references --masses 55:95:5 \
        --out training/references/so_riders
    python -m training.riders_references --masses 62,83 \
        --family training/references/so_riders \
        --out training/references/so_riders_heldout

Every solve is the CLI's ``python -m trajopt solve SO --set rider_mass=M
--warm-start NEIGHBOUR``, so each file's ``meta.command`` says how it was
made. Masses are in kg. Each solve starts from the solved mass nearest to it:
the seed reference, a file of ``--family``, or one this run has written (a
mass being solved is never its own start, so a family member can be
re-solved in place). With ``--max-step`` a longer jump goes through evenly
spaced stepping stones, solved into ``OUT/stepping_stones/`` (outside the
set: a folder of references is read without its subfolders).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from ollie_env.model import SkaterParams

DEFAULT_SEED = Path("ollie_env/references/so.npz")


def parse_masses(text: str) -> list[float]:
    """``55:95:5`` (start:stop:step, stop included) or ``62,83`` [kg]."""
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            if step <= 0 or stop < start:
                raise ValueError
            count = int(round((stop - start) / step)) + 1
            masses = [round(start + i * step, 6) for i in range(count)]
        else:
            masses = [float(v) for v in text.split(",")]
    except ValueError:
        raise SystemExit(
            f"error: --masses {text!r} is not START:STOP:STEP or a list like 62,83"
        ) from None
    if any(m <= 0 for m in masses):
        raise SystemExit(f"error: --masses {text!r}: masses must be positive")
    return masses


def reference_mass(path: Path) -> float:
    """The rider mass [kg] of a reference file: every link but the board."""
    with np.load(path, allow_pickle=False) as data:
        params = json.loads(str(data["meta"]))["params"]
    return round(SkaterParams.from_dict(params).rider_mass, 6)


def file_name(mass: float) -> str:
    """``so_62kg.npz`` for 62 kg, ``so_62p5kg.npz`` for 62.5 kg."""
    return "so_" + f"{mass:g}".replace(".", "p") + "kg.npz"


def next_solve(todo: list[float], solved: dict[float, Path]) -> tuple[float, Path]:
    """The unsolved mass nearest to a solved one, and that solved file."""
    mass = min(todo, key=lambda m: (min(abs(m - k) for k in solved), m))
    start = min(solved, key=lambda k: (abs(mass - k), k))
    return mass, solved[start]


def stepping_stones(start: float, target: float, max_step: float | None) -> list[float]:
    """Masses strictly between ``start`` and ``target``, evenly spaced so that no
    step exceeds ``max_step`` [kg]; none without a ``max_step``."""
    if max_step is None:
        return []
    count = int(np.ceil(abs(target - start) / max_step - 1e-9))
    return [round(start + (target - start) * i / count, 6) for i in range(1, count)]


def solve_rider(mass: float, start: Path, out: Path) -> bool:
    """``python -m trajopt solve SO`` for a rider of ``mass`` kg, warm-started from ``start``."""
    command = [
        sys.executable,
        "-m",
        "trajopt",
        "solve",
        "SO",
        "--set",
        f"rider_mass={mass:g}",
        "--warm-start",
        str(start),
        "--out",
        str(out),
        "--quiet",
    ]
    return subprocess.run(command).returncode == 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m training.riders_references", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--masses", required=True, help="START:STOP:STEP or a list, kg")
    parser.add_argument("--out", type=Path, required=True, help="folder to write so_<M>kg.npz into")
    parser.add_argument(
        "--seed-reference", type=Path, default=DEFAULT_SEED, help="where the chain starts"
    )
    parser.add_argument(
        "--family", type=Path, default=None, help="a folder of solved riders to start from too"
    )
    parser.add_argument(
        "--max-step",
        type=float,
        default=None,
        help="solve stepping stones so that no warm start is further than this, kg",
    )
    args = parser.parse_args(argv)
    if args.max_step is not None and not args.max_step > 0:
        raise SystemExit(f"error: --max-step must be positive, got {args.max_step:g}")

    todo = parse_masses(args.masses)
    if not args.seed_reference.is_file():
        raise SystemExit(f"error: no seed reference {args.seed_reference}")
    solved = {reference_mass(args.seed_reference): args.seed_reference}
    if args.family is not None:
        family = sorted(args.family.glob("*.npz"))
        if not family:
            raise SystemExit(f"error: no references in {args.family}")
        solved.update({reference_mass(p): p for p in family})
    solved = {m: p for m, p in solved.items() if m not in todo}
    if not solved:
        raise SystemExit("error: every start is a mass to solve; give another --seed-reference")
    args.out.mkdir(parents=True, exist_ok=True)

    failed: list[float] = []
    total = len(todo)
    while todo:
        mass, start = next_solve(todo, solved)
        todo.remove(mass)
        out = args.out / file_name(mass)
        start_mass = reference_mass(start)
        for stone in stepping_stones(start_mass, mass, args.max_step):
            stone_out = args.out / "stepping_stones" / file_name(stone)
            stone_out.parent.mkdir(exist_ok=True)
            print(f"  stepping stone {stone:g} kg, warm-started from {start}", flush=True)
            if not solve_rider(stone, start, stone_out):
                break
            start = stone_out
        print(f"[{total - len(todo)}/{total}] {mass:g} kg, warm-started from {start}", flush=True)
        if solve_rider(mass, start, out):
            solved[mass] = out
        else:
            print(f"  {mass:g} kg did not solve", flush=True)
            failed.append(mass)
    if failed:
        print(f"error: {len(failed)} of {total} riders did not solve: {failed}", file=sys.stderr)
        return 1
    print(f"wrote {total} references to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
