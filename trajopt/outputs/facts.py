"""The manoeuvre's facts: what a reference must show to count as that ollie."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ollie_env import metrics
from ollie_env.model import SkaterParams
from ollie_env.reference import ReferenceMotion
from trajopt.formulation.settings import ProblemSettings

POSITION_TOL = 0.01  # m
VELOCITY_TOL = 0.02  # m/s or rad/s
GAP_TOL = 1e-3  # m


@dataclass(frozen=True)
class Fact:
    name: str
    holds: bool
    detail: str


def check_facts(ref: ReferenceMotion, s: ProblemSettings) -> list[Fact]:
    """Evaluate the manoeuvre's facts on a reference."""
    facts: list[Fact] = []

    def add(name: str, holds: bool, detail: str) -> None:
        facts.append(Fact(name, bool(holds), detail))

    dq = ref["dq"]
    gaps = metrics.wheel_gaps(ref)
    last = ref.nodes - 1
    moving = [0, 3]
    still = [i for i in range(dq.shape[1]) if i not in moving]
    if s.rolling:
        add(
            "starts rolling with the rider still on the board",
            np.abs(dq[0, still]).max() < VELOCITY_TOL and abs(dq[0, 0] - dq[0, 3]) < VELOCITY_TOL,
            f"initial speed {dq[0, 0]:.2f} m/s",
        )
    else:
        add(
            "starts at rest",
            np.abs(dq[0]).max() < VELOCITY_TOL,
            f"max |dq(0)| = {np.abs(dq[0]).max():.2e}",
        )
    if s.pop_node is not None:
        tail = ref["contact_gap"][:, ref.contact("tail")]
        k = s.pop_node
        add(
            "tail pops at the scheduled node",
            abs(tail[k]) < GAP_TOL
            and ref["impact_nodes"].tolist() == [k]
            and ref["impact_impulse"][0, ref.contact("tail"), 1] > 0,
            f"tail gap at node {k}: {tail[k]:.1e} m, impulse "
            f"{ref['impact_impulse'][0, ref.contact('tail'), 1]:.2f} N s",
        )
    if s.min_wheel_height is not None:
        peak = metrics.peak_wheel_height(ref)
        add(
            f"both wheels reach {s.min_wheel_height} m",
            peak >= s.min_wheel_height - GAP_TOL,
            f"lowest wheel peaks at {peak:.3f} m",
        )
    air = metrics.airborne_mask(ref)
    add("board airborne", air.any(), f"airtime {metrics.airtime(ref):.3f} s")
    compliant = SkaterParams.from_dict(ref.meta["params"]).compliant_wheels

    def on_ground(node: int) -> bool:
        """Both wheels down; a compliant wheel stands sunk in, on its spring."""
        return bool((gaps[node] if compliant else np.abs(gaps[node])).max() < GAP_TOL)

    add(
        "lands on both wheels",
        on_ground(last),
        f"final wheel gaps {gaps[last].round(4).tolist()} m",
    )
    along = _feet_along(ref)
    foot_gaps = ref["contact_gap"][last, [ref.contact("back_foot"), ref.contact("front_foot")]]
    add(
        "feet settle over the trucks",
        abs(along[0] + s.feet_final) < POSITION_TOL
        and abs(along[1] - s.feet_final) < POSITION_TOL
        and np.abs(foot_gaps).max() < GAP_TOL,
        f"feet at {along.round(3).tolist()} m along the deck",
    )
    torso = ref["body_angle"][last, ref.body("torso")]
    tilt = np.degrees(abs(torso - np.pi / 2))
    end_still = (
        np.abs(dq[last, still]).max() < VELOCITY_TOL
        and abs(dq[last, 0] - dq[last, 3]) < VELOCITY_TOL
    )
    add(
        "rider ends upright and still",
        tilt <= s.final_upright_tolerance_deg + 1e-6 and end_still,
        f"torso {tilt:.1f} deg from vertical",
    )
    wheel_x = ref["contact_point"][:, ref.contact("back_wheel"), 0]
    if s.final_back_wheel_x_min is not None:
        add(
            f"back wheel ends past x = {s.final_back_wheel_x_min} m",
            wheel_x[last] >= s.final_back_wheel_x_min - 1e-6,
            f"x = {wheel_x[last]:.3f} m",
        )
    if s.has_step:
        x = ref["contact_point"][:, :2, 0]
        add(
            "starts " + ("on top of the step" if s.step_down else "below the step"),
            (x[0] < s.step_edge_x).all() and on_ground(0),
            f"wheels at x = {x[0].round(3).tolist()} m",
        )
        add(
            ("lands below the step" if s.step_down else "lands on top of the step")
            + " with both wheels",
            (x[last] > s.step_edge_x).all() and on_ground(last),
            f"wheels at x = {x[last].round(3).tolist()} m",
        )
    return facts


def _feet_along(ref: ReferenceMotion) -> np.ndarray:
    """Along-deck coordinates of both feet at the last node [m]."""
    last = ref.nodes - 1
    board = ref.body("board")
    centre = ref["body_pos"][last, board]
    angle = ref["body_angle"][last, board]
    e = np.array([np.cos(angle), np.sin(angle)])
    feet = ref["contact_point"][last, [ref.contact("back_foot"), ref.contact("front_foot")]]
    return (feet - centre) @ e
