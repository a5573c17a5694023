"""Where tracking replays lose their references, phase by phase: a Markdown table.

    python benchmarks/replay_phases.py ollie_env/references/*.npz \
        --out benchmarks/results/replay_phases_shipped.md
    python benchmarks/replay_phases.py --group "RO, seeds" keep/ro_*.npz \
        --group "SO, seeds" keep/so_*.npz --out phases.md

Each reference is replayed with the check's tracking gains from its own state
at the first node of each phase (``trajopt.outputs.replay_phases``: start,
wheel lift, before and after the tail strike, peak, before touchdown) and
measured as ``trajopt check`` measures a replay, over the nodes from there on.
The table has a row per file (board RMS per phase, ``*`` where the tracking
targets are met) and, for each ``--group``, how many of its files meet the
targets from each phase with their median board RMS. Files named before any
``--group`` form one group, "files".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ollie_env.reference import ReferenceMotion
from trajopt.outputs.files import emit_table
from trajopt.outputs.replay_phases import PhaseRow, phase_replays

PHASES = ("start", "wheel lifts", "before strike", "after strike", "peak", "before touchdown")


def file_cells(rows: list[PhaseRow]) -> list[str]:
    """One cell per phase: board RMS [cm], ``*`` where the targets are met, ``-`` where absent."""
    by_phase = {r.phase: r.row for r in rows}
    cells = []
    for phase in PHASES:
        row = by_phase.get(phase)
        if row is None:
            cells.append("-")
        else:
            cells.append(f"{100 * row.board_rms:.1f}{'*' if row.meets_targets else ''}")
    return cells


def group_cells(files: list[list[PhaseRow]]) -> list[str]:
    """Per phase: files meeting the targets from there / files with the phase (median RMS)."""
    cells = []
    for phase in PHASES:
        have = [r.row for rows in files for r in rows if r.phase == phase]
        if not have:
            cells.append("-")
            continue
        met = sum(row.meets_targets for row in have)
        median = 100 * float(np.median([row.board_rms for row in have]))
        cells.append(f"{met}/{len(have)} ({median:.1f} cm)")
    return cells


def table(groups: dict[str, list[Path]]) -> str:
    head = "| " + " | ".join(PHASES) + " |"
    rule = "|---" * (len(PHASES) + 2) + "|\n"
    per_file = f"| file | group {head}\n{rule}"
    summary = f"| group | files {head}\n{rule}"
    for name, paths in groups.items():
        measured = []
        for path in paths:
            rows = phase_replays(ReferenceMotion.load(path))
            measured.append(rows)
            per_file += f"| {path} | {name} | " + " | ".join(file_cells(rows)) + " |\n"
            print(f"{path}: " + " ".join(file_cells(rows)), file=sys.stderr, flush=True)
        summary += f"| {name} | {len(paths)} | " + " | ".join(group_cells(measured)) + " |\n"
    note = (
        "\nBoard RMS [cm] of the tracking replay from each phase's first node, over the "
        "nodes from there on; `*`: the tracking targets met from there (board RMS <= 3 cm, "
        "events within 2 nodes, ollie). Summary: files meeting the targets / files with "
        "the phase (median board RMS).\n"
    )
    return summary + "\n" + per_file + note


def parse_groups(argv: list[str]) -> dict[str, list[Path]]:
    """``FILES... [--group NAME FILES...]...`` -> name -> files, in order."""
    groups: dict[str, list[Path]] = {}
    name = "files"
    it = iter(argv)
    for item in it:
        if item == "--group":
            name = next(it, None)
            if name is None:
                raise ValueError("--group needs a name")
            groups.setdefault(name, [])
        else:
            groups.setdefault(name, []).append(Path(item))
    groups = {k: v for k, v in groups.items() if v}
    if not groups:
        raise ValueError("no reference files given")
    return groups


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="Markdown file to write (default: print)")
    args, rest = ap.parse_known_args(argv)
    return emit_table(lambda: table(parse_groups(rest)), args.out)


if __name__ == "__main__":
    sys.exit(main())
