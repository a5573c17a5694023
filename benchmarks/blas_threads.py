"""Does IPOPT's BLAS thread count change a solve's time, or its result?

Solves each manoeuvre through the CLI (``python -m trajopt solve``, the
README's path) once per thread count and repeat, alternating the counts so
that the machine's drift falls on both alike, with OPENBLAS_NUM_THREADS set
for the solve's process. Reports the median wall time per count and whether
the written references' arrays are bit-identical across counts.

    python benchmarks/blas_threads.py SO --threads 1 2 --repeats 2 \\
        --out benchmarks/results/blas_threads.md
    python benchmarks/blas_threads.py SO RO --threads 1 2 --repeats 1 \\
        --config configs/compliant_wheels.toml --out benchmarks/results/blas_threads_compliant.md

Run it with nothing else on the machine: the times are the point.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ollie_env.atomic import write_text_atomic  # noqa: E402
from ollie_env.reference import ReferenceMotion  # noqa: E402
from trajopt.formulation.settings import MANOEUVRES  # noqa: E402


def solve_once(manoeuvre: str, threads: int, out: Path, extra: list[str]) -> float:
    """Wall time [s] of one CLI solve with ``threads`` BLAS threads; raises on failure."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": str(threads)}
    command = [sys.executable, "-m", "trajopt", "solve", manoeuvre, "--out", str(out), "--quiet"]
    start = time.perf_counter()
    done = subprocess.run([*command, *extra], cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{manoeuvre} with {threads} threads failed:\n{done.stderr[-2000:]}")
    return wall


def identical(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def table(rows: list[dict], threads: list[int], label: str) -> str:
    head = " | ".join(f"{t} thread{'s' if t > 1 else ''}: median wall [s]" for t in threads)
    lines = [
        f"| manoeuvre ({label}) | {head} | arrays identical across thread counts |",
        "|---" * (len(threads) + 2) + "|",
    ]
    for manoeuvre in dict.fromkeys(r["manoeuvre"] for r in rows):
        mine = [r for r in rows if r["manoeuvre"] == manoeuvre]
        walls = [
            f"{statistics.median(r['wall'] for r in mine if r['threads'] == t):.1f}"
            for t in threads
        ]
        same = "yes" if all(r["identical"] for r in mine) else "no"
        lines.append(f"| {manoeuvre} | {' | '.join(walls)} | {same} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("manoeuvres", nargs="+", choices=MANOEUVRES)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--config", type=Path, help="TOML or YAML settings for every solve")
    parser.add_argument("--out", type=Path, required=True, help="Markdown table to write")
    parser.add_argument("--keep", type=Path, help="folder to keep the solved references in")
    args = parser.parse_args(argv)
    if args.repeats < 1 or len(args.threads) < 2 or min(args.threads) < 1:
        raise SystemExit("error: --repeats >= 1 and at least two --threads counts >= 1")
    if args.out.suffix != ".md":
        raise SystemExit(f"error: --out must end in .md, got {args.out}")
    if args.config is not None and not args.config.is_file():
        raise SystemExit(f"error: --config {args.config} not found")
    extra = ["--config", str(args.config.resolve())] if args.config else []
    rows = []
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep if args.keep is not None else Path(tmp)
        for manoeuvre in args.manoeuvres:
            first: dict[str, np.ndarray] | None = None
            for repeat in range(args.repeats):
                for threads in args.threads:
                    out = folder / f"{manoeuvre}_{threads}_{repeat}.npz"
                    wall = solve_once(manoeuvre, threads, out, extra)
                    arrays = ReferenceMotion.load(out).arrays
                    first = arrays if first is None else first
                    row = {"manoeuvre": manoeuvre, "threads": threads, "repeat": repeat}
                    row.update(wall=wall, identical=identical(first, arrays))
                    rows.append(row)
                    print(
                        f"{manoeuvre} threads {threads} repeat {repeat}: {wall:.1f} s, "
                        f"same arrays as the first: {row['identical']}",
                        flush=True,
                    )
    label = f"`--config {args.config}`" if args.config else "defaults"
    text = table(rows, args.threads, label)
    write_text_atomic(args.out, text)
    write_text_atomic(args.out.with_suffix(".json"), json.dumps(rows, indent=1))
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
