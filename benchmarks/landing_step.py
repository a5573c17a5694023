"""Inside a reference's landing step: what the simulator does within it, a Markdown table.

    python benchmarks/landing_step.py ollie_env/references/*.npz \
        --out benchmarks/results/landing_step_shipped.md

The one-step defect (``trajopt check --one-step``) of every shipped reference
peaks at its landing: the step in which its wheels touch the ground. For each
file this finds those steps (after the flight's peak, each in which a wheel goes
from above the ground to below it), then restarts the simulator from the
file's state at its first node with the file's efforts and steps through it in
``--slices`` equal parts, recording when each wheel and foot first touches and
the board's vertical velocity. It also sets the file's wheel forces over the
step beside the spring law's mean along the wheels' straight paths
(:func:`ollie_env.model.path_mean_wheel_spring_force`, what
``wheel_step_law = "path"`` solves with).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ollie_env.ground import Ground
from ollie_env.metrics import wheel_gaps
from ollie_env.model import SkaterParams, path_mean_wheel_spring_force_from_heights
from ollie_env.reference import ReferenceMotion
from ollie_env.replay import one_step_defects
from ollie_env.sim import OllieSim, SimConfig
from trajopt.outputs.files import emit_table

WHEELS = ("back_wheel", "front_wheel")
FEET = ("back_foot", "front_foot")


@dataclass
class LandingStep:
    """What happens inside one reference's landing step (times from its start [ms])."""

    node: int
    step_ms: float
    defect: float  # the one-step defect there [m/s]
    file_force: tuple[float, float]  # the file's wheel forces over the step [N]
    path_force: tuple[float, float]  # the law's mean along the wheels' paths [N]
    touch_ms: dict[str, float]  # first touch in the simulator, per wheel and foot (nan: none)
    board_vy_start: float  # m/s, the file's
    board_vy_least: float  # the simulator's, nearest zero inside the step [m/s]
    board_vy_end: float  # the simulator's, at the step's end [m/s]
    board_vy_file: float  # the file's, at the next node [m/s]


def landing_nodes(ref: ReferenceMotion) -> list[int]:
    """The steps after the flight's peak in which a wheel goes below the ground."""
    gaps = wheel_gaps(ref)
    start = int(np.argmax(gaps.min(axis=1)))
    nodes = [k for k in range(start, ref.nodes - 1) if ((gaps[k] > 0) & (gaps[k + 1] < 0)).any()]
    if not nodes:
        raise ValueError("no wheel lands after the flight's peak (rigid wheels or no flight?)")
    return nodes


def landing_step(
    ref: ReferenceMotion, k: int, slices: int = 24, defects: np.ndarray | None = None
) -> LandingStep:
    """Measure ``ref``'s step from node ``k`` (see the module's docstring);
    ``defects``: the file's one-step defects, where the caller has them."""
    p = SkaterParams.from_dict(ref.meta["params"])
    if not p.compliant_wheels:
        raise ValueError("the wheels are rigid: no spring law to compare with")
    dt = float(ref["t"][k + 1] - ref["t"][k])
    gaps = wheel_gaps(ref)
    path = path_mean_wheel_spring_force_from_heights(p, gaps[k], gaps[k + 1], dt)
    forces = ref["contact_force"][k][[ref.contact(w) for w in WHEELS], 1]
    sim = OllieSim(p, Ground.from_settings(ref.meta.get("settings", {})), SimConfig())
    sim.restart()
    sim.set_state_from_reference(ref, k)
    board = sim.bodies["board"]
    touch = {name: np.nan for name in WHEELS + FEET}
    vys = []
    for i in range(slices):
        sim.step(ref["u"][k], dt / slices)
        vys.append(board.velocity.y)
        for name, on in sim.touching().items():
            if on and name in touch and np.isnan(touch[name]):
                touch[name] = 1000 * dt * (i + 1) / slices
    vy = ref["body_vel"][:, ref.body("board"), 1]
    return LandingStep(
        node=k,
        step_ms=1000 * dt,
        defect=float((one_step_defects(ref) if defects is None else defects)[k]),
        file_force=tuple(float(f) for f in forces),
        path_force=tuple(float(f) for f in path),
        touch_ms=touch,
        board_vy_start=float(vy[k]),
        board_vy_least=float(min(vys, key=abs)),
        board_vy_end=float(vys[-1]),
        board_vy_file=float(vy[k + 1]),
    )


def _row(path: Path, s: LandingStep) -> str:
    forces = ", ".join(f"{f:.0f} / {g:.0f}" for f, g in zip(s.file_force, s.path_force))
    touch = ", ".join("-" if np.isnan(t) else f"{t:.1f}" for t in s.touch_ms.values())
    vys = f"{s.board_vy_start:+.2f}, {s.board_vy_least:+.2f}, {s.board_vy_end:+.2f}"
    row = (
        f"| {path} | {s.node} ({s.step_ms:.1f} ms) | {s.defect:.2f} | {forces} | {touch} "
        f"| {vys}, {s.board_vy_file:+.2f} |"
    )
    print(row, file=sys.stderr, flush=True)
    return row


def table(paths: list[Path], slices: int) -> str:
    head = (
        "| file | step | one-step defect [m/s] | wheel forces, file / along the path [N] "
        "| first touch in the simulator [ms]: back, front wheel; back, front foot "
        "| board vy [m/s]: start, slowest, end (simulator), file's end |\n"
    )
    text = head + "|---" * 6 + "|\n"
    for path in paths:
        ref = ReferenceMotion.load(path)
        defects = one_step_defects(ref)  # a simulator step from every node: once per file
        for k in landing_nodes(ref):
            text += _row(path, landing_step(ref, k, slices, defects)) + "\n"
    return text + (
        f"\nThe simulator restarts from the file's state at the step's first node and steps "
        f"through it in {slices} equal parts with the file's efforts; 'slowest' is the board's "
        "vertical velocity nearest zero inside the step. A contact touching from the step's start "
        "reads as the first part's end; '-': no touch inside the step.\n"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("references", nargs="+", type=Path)
    ap.add_argument("--slices", type=int, default=24, help="parts of the step (default 24)")
    ap.add_argument("--out", type=Path, help="Markdown file to write (default: print)")
    args = ap.parse_args(argv)
    if args.slices < 1:
        print("error: --slices must be at least 1", file=sys.stderr)
        return 2
    return emit_table(lambda: table(args.references, args.slices), args.out)


if __name__ == "__main__":
    sys.exit(main())
