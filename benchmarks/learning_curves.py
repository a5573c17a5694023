"""Learning curves of the shipped policies, from their training evaluations.

Each policy folder's ``eval_log.csv`` holds the deterministic evaluations made
during training (episodes from the first node, seeds 10000+, disjoint from
the reported seeds 0-99 and 1000-1099); this draws success against training
steps for every shipped policy, with the zero-action baseline of its
``evaluation.json`` as a dashed line.

    python benchmarks/learning_curves.py
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
POLICIES = ROOT / "training" / "policies"


def read_log(path: Path) -> tuple[list[int], list[float]]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return [int(r["timesteps"]) for r in rows], [100 * float(r["success_rate"]) for r in rows]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs/figures/learning_curves.png")
    parser.add_argument(
        "--extra",
        action="append",
        default=[],
        metavar="LABEL=EVAL_LOG",
        help="also draw a run's eval_log.csv (dotted), e.g. 'SO no ff=runs/so_noff/eval_log.csv'",
    )
    args = parser.parse_args(argv)
    folders = sorted(p for p in POLICIES.iterdir() if (p / "eval_log.csv").is_file())
    if not folders:
        print(f"no policy with an eval_log.csv under {POLICIES}", file=sys.stderr)
        return 2
    fig, ax = plt.subplots(figsize=(7, 4))
    for folder in folders:
        steps, success = read_log(folder / "eval_log.csv")
        line = ax.plot([s / 1e6 for s in steps], success, marker=".", label=folder.name.upper())[0]
        evaluation = folder / "evaluation.json"
        if evaluation.is_file():
            baseline = json.loads(evaluation.read_text()).get("zero_action_baseline")
            if baseline:
                ax.axhline(100 * baseline["success_rate"], ls="--", color=line.get_color(), lw=1)
    for item in args.extra:
        label, _, path = item.partition("=")
        if not Path(path).is_file():
            print(f"--extra {item!r}: no such file", file=sys.stderr)
            return 2
        steps, success = read_log(Path(path))
        ax.plot([s / 1e6 for s in steps], success, ls=":", marker="x", label=label)
    ax.set_xlabel("training steps [millions]")
    ax.set_ylabel("success during training [%]")
    ax.set_ylim(0, 102)
    ax.grid(alpha=0.3)
    ax.legend(title="policy (dashed: zero action)")
    ax.set_title("learning curves (evaluation episodes per point: see each eval_log.csv)")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
