"""``python -m trajopt report STUDY_DIR``: a study's responses against its settings.

For every varied setting a row of panels (peak wheel height, airtime, peak
take-off and landing GRF, rider jump) against it, failed points marked with
crosses at the bottom; for a two-setting grid also a heat map of each
response; and ``summary.md`` with the counts and the table's extremes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ollie_env.atomic import atomic_path, write_text_atomic

from trajopt.studies.runner import RESULTS_FILE, STUDY_FILE, read_results

RESPONSES = {
    "peak_wheel_height_m": "lower wheel's peak [m]",
    "airtime_s": "airtime [s]",
    "takeoff_grf_bw": "peak take-off GRF [BW]",
    "landing_grf_bw": "peak landing GRF [BW]",
    "rider_jump_m": "rider's jump [m]",
}


def is_study(path: Path) -> bool:
    return path.is_dir() and (path / STUDY_FILE).is_file()


def write_study_report(study_dir: Path, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    study = json.loads((study_dir / STUDY_FILE).read_text())
    keys = [*study["space"]["grids"], *study["space"]["ranges"]]
    rows = read_results(study_dir)
    if not rows:
        raise ValueError(f"{study_dir / RESULTS_FILE}: no finished points yet")
    solved = np.array([r["solved"] == "True" for r in rows])
    values = {k: np.array([float(r[k]) for r in rows]) for k in keys}
    responses = {
        name: np.array([float(r[name]) if r[name] not in ("", None) else np.nan for r in rows])
        for name in RESPONSES
    }
    out.mkdir(parents=True, exist_ok=True)
    written = []
    fig, axes = plt.subplots(
        len(keys), len(RESPONSES), figsize=(3.2 * len(RESPONSES), 2.8 * len(keys)), squeeze=False
    )
    for i, key in enumerate(keys):
        for j, (name, label) in enumerate(RESPONSES.items()):
            ax = axes[i][j]
            y = responses[name]
            ax.plot(values[key][solved], y[solved], "o", ms=4, label="solved")
            if (~solved).any():
                low = np.nanmin(y) if np.isfinite(y).any() else 0.0
                ax.plot(
                    values[key][~solved],
                    np.full((~solved).sum(), low),
                    "x",
                    color="red",
                    label="failed",
                )
            ax.set_xlabel(key)
            if i == 0:
                ax.set_title(label, fontsize=9)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{study['manoeuvre']} study: {solved.sum()} of {len(rows)} points solved")
    fig.tight_layout()
    written.append(_save(fig, out / "responses.png"))
    plt.close(fig)
    grids = list(study["space"]["grids"])
    if len(keys) == 2 and len(grids) == 2:
        written.append(_heat_maps(plt, grids, values, responses, solved, out / "heat_maps.png"))
    written.append(_summary(study, rows, keys, responses, solved, out / "summary.md"))
    return written


def _heat_maps(plt, grids, values, responses, solved, path: Path) -> Path:
    xs, ys = (np.unique(values[k]) for k in grids)
    fig, axes = plt.subplots(1, len(RESPONSES), figsize=(3.6 * len(RESPONSES), 3.2))
    for ax, (name, label) in zip(axes, RESPONSES.items()):
        grid = np.full((ys.size, xs.size), np.nan)
        for x, y, v, ok in zip(values[grids[0]], values[grids[1]], responses[name], solved):
            if ok:
                grid[np.searchsorted(ys, y), np.searchsorted(xs, x)] = v
        image = ax.imshow(
            grid,
            origin="lower",
            aspect="auto",
            cmap="viridis",
            extent=(xs[0], xs[-1], ys[0], ys[-1]) if xs.size > 1 and ys.size > 1 else None,
        )
        fig.colorbar(image, ax=ax, shrink=0.8)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel(grids[0])
        ax.set_ylabel(grids[1])
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def _summary(study, rows, keys, responses, solved, path: Path) -> Path:
    failed = [r for r, ok in zip(rows, solved) if not ok]
    lines = [
        f"# {study['manoeuvre']} study",
        "",
        f"`{study['command']}`",
        "",
        f"{solved.sum()} of {len(rows)} points solved; varied: {', '.join(keys)}.",
        "",
        "| response | min | max | at max |",
        "|---|---|---|---|",
    ]
    for name, label in RESPONSES.items():
        y = np.where(solved, responses[name], np.nan)
        if not np.isfinite(y).any():
            continue
        best = int(np.nanargmax(y))
        at = ", ".join(f"{k} = {float(rows[best][k]):g}" for k in keys)
        lines.append(f"| {label} | {np.nanmin(y):.3f} | {np.nanmax(y):.3f} | {at} |")
    if failed:
        lines += ["", "Failed points:", ""]
        lines += [
            "- " + ", ".join(f"{k} = {float(r[k]):g}" for k in keys) + f": {r['status']}"
            for r in failed
        ]
    write_text_atomic(path, "\n".join(lines) + "\n")
    return path


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    return path
