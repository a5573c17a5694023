"""Board design for the highest standing ollie: the default board against the
board the optimiser chooses, under the same height objective.

Solves SO twice with ``python -m trajopt solve``:

1. ``--objective height`` on the default board;
2. ``--objective height --design KEYS`` (the board's geometry free within
   ``trajopt.formulation.design.DESIGN_BOUNDS``),

with the same settings (``--set`` passes through to both), audits both
references, and writes ``results.json``, ``summary.md``, the two references
and a figure that draws both boards and their lower wheel's height over time.

    python benchmarks/board_design.py --set step_factor_max=1.5
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ollie_env import metrics  # noqa: E402
from ollie_env.atomic import write_text_atomic  # noqa: E402
from ollie_env.reference import ReferenceMotion  # noqa: E402

#: Heinen et al. (2024): best of nine optimised shapes, and the wheelbase alone
HEINEN_BEST_GAIN, HEINEN_WHEELBASE_GAIN = 0.111, 0.026


def solve(out: Path, design: str | None, sets: list[str]) -> list[str]:
    """Run one solve; returns its command (raises with the log on failure)."""
    cmd = ["python", "-m", "trajopt", "solve", "SO", "--objective", "height", "--quiet"]
    # the design is of a rigid-wheeled board: --design does not yet take springs
    cmd += ["--config", "configs/rigid_wheels.toml", "--out", str(out)]
    if design:
        cmd += ["--design", design]
    for item in sets:
        cmd += ["--set", item]
    proc = subprocess.run([sys.executable, *cmd[1:]], cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{shlex.join(cmd)} failed:\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return cmd


def audit(path: Path) -> bool:
    proc = subprocess.run(
        [sys.executable, "-m", "trajopt", "audit", str(path)], cwd=ROOT, capture_output=True
    )
    return proc.returncode == 0


def row(ref: ReferenceMotion) -> dict:
    p = ref.meta["params"]
    grf = metrics.peak_grf_bw(ref)
    return {
        "deck_length_m": round(p["deck_length"], 4),
        "wheelbase_m": round(p["wheelbase"], 4),
        "tail_m": round((p["deck_length"] - p["wheelbase"]) / 2, 4),
        "deck_mass_kg": round(p["deck_mass"], 3),
        "peak_wheel_height_m": round(metrics.peak_wheel_height(ref), 4),
        "airtime_s": round(metrics.airtime(ref), 4),
        "J_F": round(ref.meta["solver"]["J_F"], 4),
        "J_tau": round(ref.meta["solver"]["J_tau"], 4),
        "takeoff_grf_bw": round(grf.get("takeoff", float("nan")), 2),
        "landing_grf_bw": round(grf.get("landing", float("nan")), 2),
        "solved": bool(ref.meta["solver"]["solved"]),
        "contact_sequence": ref.meta["solver"]["contact_sequence"],
        "wall_time_s": ref.meta["solver"]["wall_time_s"],
    }


def draw(refs: dict[str, ReferenceMotion], path: Path) -> None:
    """Both boards side by side (deck, wheels, tail) and their wheel height."""
    fig, (ax_b, ax_h) = plt.subplots(1, 2, figsize=(11, 3.6), width_ratios=[1.1, 1])
    for offset, (label, ref) in zip((0.0, -0.25), refs.items()):
        p = ref.meta["params"]
        half, wb, c = p["deck_length"] / 2, p["wheelbase"] / 2, p["ground_clearance"]
        line = ax_b.plot([-half, half], [offset, offset], lw=5, solid_capstyle="round")[0]
        for x in (-wb, wb):
            ax_b.plot([x, x], [offset, offset - c + 0.027], color="grey", lw=2)
            ax_b.add_patch(plt.Circle((x, offset - c + 0.027), 0.027, color="k"))
        ax_b.text(
            -half,
            offset + 0.04,
            f"{label}: deck {p['deck_length']:.3f} m, wheelbase {p['wheelbase']:.3f} m, "
            f"tail {half - wb:.3f} m",
            fontsize=8,
            color=line.get_color(),
        )
        gaps = metrics.wheel_gaps(ref).min(axis=1)
        ax_h.plot(ref.t, gaps, color=line.get_color(), label=label)
    ax_b.set_aspect("equal")
    ax_b.set_xlim(-0.55, 0.55)
    ax_b.set_ylim(-0.42, 0.15)
    ax_b.axis("off")
    ax_b.set_title("boards (side view, to scale)")
    ax_h.set_xlabel("time [s]")
    ax_h.set_ylabel("lower wheel above ground [m]")
    ax_h.set_title("SO, height objective")
    ax_h.legend()
    ax_h.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", default="deck_length,wheelbase")
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/board_design")
    parser.add_argument("--figure", type=Path, default=ROOT / "docs/figures/board_design.png")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    runs = {"default board": None, "designed board": args.design}
    refs, commands = {}, {}
    for label, design in runs.items():
        path = args.out / ("so_default_board.npz" if design is None else "so_designed_board.npz")
        print(f"solving SO ({label}) ...", flush=True)
        commands[label] = shlex.join(solve(path, design, args.sets))
        refs[label] = ReferenceMotion.load(path)
    rows = {
        label: {**row(ref), "audit_ok": audit(args.out / name)}
        for (label, ref), name in zip(
            refs.items(), ("so_default_board.npz", "so_designed_board.npz")
        )
    }
    base = rows["default board"]["peak_wheel_height_m"]
    gain = rows["designed board"]["peak_wheel_height_m"] / base - 1
    results = {
        "command": shlex.join(["python", "benchmarks/board_design.py", *(argv or sys.argv[1:])]),
        "solves": commands,
        "boards": rows,
        "height_gain": round(gain, 4),
        "heinen_2024": {"best_shape": HEINEN_BEST_GAIN, "wheelbase_only": HEINEN_WHEELBASE_GAIN},
    }
    write_text_atomic(args.out / "results.json", json.dumps(results, indent=2) + "\n")
    keys = list(rows["default board"])
    lines = ["| | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys)]
    for label, values in rows.items():
        lines.append(f"| {label} | " + " | ".join(str(values[k]) for k in keys) + " |")
    summary = (
        f"# Board design, SO\n\n`{results['command']}`\n\n" + "\n".join(lines) + "\n\n"
        f"Height gain of the designed board: {100 * gain:+.1f} % "
        f"(Heinen et al. 2024: best shape +{100 * HEINEN_BEST_GAIN:.1f} %, "
        f"wheelbase alone +{100 * HEINEN_WHEELBASE_GAIN:.1f} %).\n"
    )
    write_text_atomic(args.out / "summary.md", summary)
    draw(refs, args.figure)
    print(summary)
    print(f"wrote {args.out} and {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
