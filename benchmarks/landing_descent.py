"""How each reference's board comes down from its highest point: a Markdown table.

    python benchmarks/landing_descent.py ollie_env/references/*.npz \
        --out benchmarks/results/landing_descent.md

For each file: the time from the lower wheel's highest node to the
touchdown, against a free fall from that height; the board's vertical speed
at both ends and its mean acceleration in g; the feet's mean loads over the
descent; the landing's peak GRF. (``ollie_env.metrics.board_descent``; why it
matters: docs/physical_fidelity.md, "Why the board comes down at 7 m/s".)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ollie_env.metrics import board_descent, gravity, peak_grf_bw
from ollie_env.reference import ReferenceMotion
from trajopt.outputs.files import emit_table

HEADER = (
    "| reference | peak [m] | peak to touchdown [s] | free fall [s] | board's vertical speed, "
    "peak -> touchdown [m/s] | mean acceleration [g] | feet's mean load, back / front [N] "
    "| landing [BW] |\n|---|---|---|---|---|---|---|---|\n"
)


def row(path: Path) -> str:
    ref = ReferenceMotion.load(path)
    d = board_descent(ref)
    g = gravity(ref)
    return (
        f"| {path} | {d['height']:.2f} | {d['duration']:.3f} | {d['free_fall_duration']:.3f} "
        f"| {d['vy_peak']:+.1f} -> {d['vy_touchdown']:+.1f} | {d['acceleration'] / g:+.1f} "
        f"| {d['back_foot_load']:.0f} / {d['front_foot_load']:.0f} "
        f"| {peak_grf_bw(ref)['landing']:.1f} |\n"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("references", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, help="Markdown file to write (default: print)")
    args = ap.parse_args(argv)
    return emit_table(lambda: HEADER + "".join(row(p) for p in args.references), args.out)


if __name__ == "__main__":
    sys.exit(main())
