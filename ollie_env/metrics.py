"""Facts about a motion, computed from reference arrays alone.

Used by the optimizer's summary, the report, the simulator check, the
environment and training, so every consumer means the same thing by
"peak wheel height", "airtime" or "ground reaction force".
"""

from __future__ import annotations

import numpy as np

from .ground import Ground
from .reference import ReferenceMotion

CONTACT_TOL = 1e-3  # m: a gap below this counts as touching


def wheel_gaps(ref: ReferenceMotion) -> np.ndarray:
    """(N, 2) height of the back and front wheel above the ground beneath them [m]."""
    return ref["contact_gap"][:, [ref.contact("back_wheel"), ref.contact("front_wheel")]]


def peak_wheel_height(ref: ReferenceMotion) -> float:
    """Highest height reached by the lower of the two wheels [m]."""
    return float(np.max(np.min(wheel_gaps(ref), axis=1)))


def airborne_mask(ref: ReferenceMotion, tol: float = CONTACT_TOL) -> np.ndarray:
    """(N,) True where both wheels are off the ground."""
    return np.all(wheel_gaps(ref) > tol, axis=1)


def airtime(ref: ReferenceMotion, tol: float = CONTACT_TOL) -> float:
    """Duration [s] of the longest stretch with both wheels off the ground.

    Measured from the last node on the ground before the stretch to the first
    node on the ground after it (the board leaves and lands between nodes).
    """
    air = airborne_mask(ref, tol)
    t = ref["t"]
    best, n, i = 0.0, len(air), 0
    while i < n:
        if not air[i]:
            i += 1
            continue
        j = i
        while j < n and air[j]:
            j += 1
        start, end = max(i - 1, 0), min(j, n - 1)
        best = max(best, float(t[end] - t[start]))
        i = j
    return best


def vertical_grf(ref: ReferenceMotion) -> np.ndarray:
    """(N,) vertical ground reaction force on both wheels together [N]."""
    idx = [ref.contact("back_wheel"), ref.contact("front_wheel")]
    return ref["contact_force"][:, idx, 1].sum(axis=1)


def gravity(ref: ReferenceMotion) -> float:
    """The file's gravitational acceleration [m/s^2] (its model parameters; 9.81 without)."""
    return float(ref.meta.get("params", {}).get("gravity", 9.81))


def rider_body_weight(ref: ReferenceMotion) -> float:
    """BW of the rider [N] (board mass excluded), from the file's body masses."""
    masses = ref["body_mass"]
    rider = masses[[i for i, n in enumerate(ref["body_names"]) if n != "board"]].sum()
    return float(rider * gravity(ref))


def moving_average(x: np.ndarray, width: int = 3) -> np.ndarray:
    """Centred moving average (the paper's 3-point filter); ends use what exists."""
    kernel = np.ones(width)
    num = np.convolve(x, kernel, mode="same")
    den = np.convolve(np.ones_like(x), kernel, mode="same")
    return num / den


def peak_grf_bw(ref: ReferenceMotion) -> dict[str, float]:
    """Peak take-off and landing GRF in rider BW (definitions in docs/report.md).

    Take-off: maximum of the summed wheel GRF up to the tail strike, or, with no
    pop, up to the last node with ground contact before the airborne phase.
    Landing: maximum after the board first touches down again.
    """
    grf = vertical_grf(ref) / rider_body_weight(ref)
    air = airborne_mask(ref)
    n = len(grf)
    if ref["impact_nodes"].size:
        takeoff_end = int(ref["impact_nodes"][0])
    else:
        first_air = int(np.argmax(air)) if air.any() else n - 1
        takeoff_end = max(first_air - 1, 0)
    if air.any():
        first_air = int(np.argmax(air))
        after = np.nonzero(~air[first_air:])[0]
        touchdown = first_air + int(after[0]) if after.size else n - 1
    else:
        touchdown = takeoff_end + 1
    # the force at node n acts on the gap at node n+1: a touchdown at node k
    # shows up in the force at node k-1
    landing_start = max(touchdown - 1, takeoff_end + 1)
    return {
        "takeoff": float(grf[: takeoff_end + 1].max()),
        "landing": float(grf[landing_start:].max()) if landing_start < n else float("nan"),
        "takeoff_node": int(np.argmax(grf[: takeoff_end + 1])),
        "touchdown_node": int(touchdown),
    }


#: a contact force above this share of the rider's weight counts as a load
LOAD_TOL_BW = 0.01
#: the columns of :func:`resting_contact_speed`
RESTING_CONTACTS = ("back_wheel", "front_wheel", "back_foot", "front_foot")


def contact_loads(ref: ReferenceMotion) -> np.ndarray:
    """(N, C) each contact's normal force [N] in the frame where the file's
    force acts: the wheels' vertical, and for a foot the deck's normal at the
    node, or, where the file's equations hold at each step's midpoint
    (``meta.settings.eom_point``), at the mean of the step's two deck angles,
    into which its foot forces are rotated (docs/reference_format.md)."""
    from . import kinematics as kin

    normals = ref["contact_normal"].copy()
    if ref.meta.get("settings", {}).get("eom_point", "start") == "midpoint":
        angle = ref["q"][:, 2].copy()
        angle[:-1] = 0.5 * (angle[:-1] + angle[1:])
        _, deck_normal = kin.deck_axes_numeric(angle)
        feet = [i for i, s in enumerate(ref["contact_surface"]) if str(s) == "deck"]
        normals[:, feet] = deck_normal[:, None, :]
    return np.einsum("ncj,ncj->nc", ref["contact_force"], normals)


def _wheels_and_feet(ref: ReferenceMotion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per node, each of :data:`RESTING_CONTACTS`' normal speed off its surface
    [m/s] (world vertical for a wheel, the deck normal for a foot), its gap [m]
    and its load [rider BW]: three (N, 4) arrays."""
    from . import kinematics as kin
    from .model import SkaterParams

    p = SkaterParams.from_dict(ref.meta["params"])
    geo = kin.evaluate(p, ref["q"], ref["dq"])
    normal_speed = np.concatenate(
        [geo["ground_vel"][:, :2, 1], geo["feet_deck_vel"][:, :, 1]], axis=1
    )
    idx = [ref.contact(name) for name in RESTING_CONTACTS]
    gap = ref["contact_gap"][:, idx]
    load = contact_loads(ref)[:, idx] / rider_body_weight(ref)
    return normal_speed, gap, load


def resting_contact_speed(ref: ReferenceMotion) -> np.ndarray:
    """(N-1, 4) normal speed [m/s] of each resting wheel and foot at a step's end.

    Columns: :data:`RESTING_CONTACTS`. Entry ``k`` is the
    contact's speed off or into its surface (world vertical for a wheel, the
    deck normal for a foot) at node ``k+1``, where the contact was closed at
    both ends of step ``k`` and loaded over it; zero elsewhere. A rigid
    contact that rests and carries load does not move along its normal, so
    anything above zero is a transcription artefact: under the trapezoid rule a
    closed contact can ring, its normal velocity flipping sign node to node
    while its gap stays zero (docs/physical_fidelity.md).
    """
    normal_speed, gap, load = _wheels_and_feet(ref)
    closed = gap < CONTACT_TOL
    resting = closed[:-1] & closed[1:] & (load[:-1] > LOAD_TOL_BW)
    return np.where(resting, np.abs(normal_speed[1:]), 0.0)


def grazing_contact_speed(ref: ReferenceMotion) -> np.ndarray:
    """(N-1, 4) approach speed [m/s] of each unloaded wheel and foot at a closed gap.

    Columns: :data:`RESTING_CONTACTS`. Entry ``k`` is the contact's speed into
    its surface at node ``k+1`` where its gap is closed there and it carried
    no load over step ``k``; zero elsewhere (and where it moves off its
    surface). A rigid contact at a closed gap that moves into its surface is
    stopped by it, so a simulator applies a force the file does not have: the
    graze of an unloaded wheel that rings under the trapezoid rule
    (docs/physical_fidelity.md, "The back wheel's graze").
    """
    normal_speed, gap, load = _wheels_and_feet(ref)
    grazing = (gap[1:] < CONTACT_TOL) & (load[:-1] <= LOAD_TOL_BW)
    return np.where(grazing, np.maximum(-normal_speed[1:], 0.0), 0.0)


def step_start_velocity(ref: ReferenceMotion) -> np.ndarray:
    """(N, Q) generalised velocity each node's step starts from: the node's
    own, or at an impact node the one just after the impact (``impact_dq[:,
    1]``). Files without impact arrays and the paper's map (``--impact
    paper``, impact after the step) start every step from ``dq``."""
    start = np.array(ref["dq"], dtype=float)
    if "impact_dq" in ref.arrays and ref.meta.get("settings", {}).get("impact", "board") != "paper":
        for i, node in enumerate(np.atleast_1d(ref["impact_nodes"]).astype(int)):
            start[node] = ref["impact_dq"][i, 1]
    return start


def stop_overshoot(ref: ReferenceMotion) -> np.ndarray:
    """(N-1,) how far [m] either leg's extension passes a hard stop within each step.

    The path between two nodes is the one the file's position rule integrates:
    under the trapezoid rule a parabola (the step's constant acceleration,
    from the velocity the step starts with to the next node's), under Euler a
    straight line. A reference whose legs sit inside the stops at every node
    may still pass one between nodes; the simulator's stop then catches a leg
    the reference lets through (docs/physical_fidelity.md).
    """
    from .model import LEG_EXTENSIONS, SkaterParams

    p = SkaterParams.from_dict(ref.meta["params"])
    rule = ref.meta.get("settings", {}).get("position_rule", "euler")
    dt = np.diff(ref["t"])
    start = step_start_velocity(ref)[:-1]
    worst = np.zeros(len(dt))
    for j in LEG_EXTENSIONS:
        r0, r1 = ref["q"][:-1, j], ref["q"][1:, j]
        lo, hi = np.minimum(r0, r1), np.maximum(r0, r1)
        if rule == "trapezoid":
            v0, v1 = start[:, j], ref["dq"][1:, j]
            acc = (v1 - v0) / dt
            with np.errstate(divide="ignore", invalid="ignore"):
                turn = np.where(acc != 0, -v0 / acc, -1.0)
            inside = (turn > 0) & (turn < dt)
            extreme = np.where(inside, r0 + v0 * turn + acc * turn**2 / 2, r0)
            lo, hi = np.minimum(lo, extreme), np.maximum(hi, extreme)
        past = np.maximum(hi - p.leg_extension_max, 0.0) + np.maximum(-lo, 0.0)
        worst = np.maximum(worst, past)
    return worst


def board_descent(ref: ReferenceMotion) -> dict[str, float]:
    """How the board comes down from its highest point to the touchdown.

    From the node where the lower wheel is highest (:func:`peak_wheel_height`)
    to the node before :func:`peak_grf_bw`'s touchdown node: the time it
    takes [s], the time a free fall from that height would take [s], the
    board's vertical velocity at both ends [m/s, world frame, up positive],
    their mean acceleration [m/s^2] and each foot's mean load over the
    descent (the norm of its contact force, [N], back and front). A board
    that falls freely descends at ``-gravity``. A board whose feet drive it
    into the ground descends faster.
    """
    lower = np.min(wheel_gaps(ref), axis=1)
    peak = int(np.argmax(lower))
    touchdown = peak_grf_bw(ref)["touchdown_node"]
    if touchdown <= peak + 1:
        raise ValueError(f"no descent: the touchdown node {touchdown} follows the peak {peak}")
    t, vy = ref["t"], ref["body_vel"][:, ref.body("board"), 1]
    last = touchdown - 1
    g = gravity(ref)
    feet = [ref.contact("back_foot"), ref.contact("front_foot")]
    loads = np.linalg.norm(ref["contact_force"][peak:touchdown][:, feet], axis=2).mean(axis=0)
    return {
        "peak_node": peak,
        "touchdown_node": int(touchdown),
        "height": float(lower[peak]),
        "duration": float(t[touchdown] - t[peak]),
        "free_fall_duration": float(np.sqrt(2 * max(lower[peak], 0.0) / g)),
        "vy_peak": float(vy[peak]),
        "vy_touchdown": float(vy[last]),
        "acceleration": float((vy[last] - vy[peak]) / (t[last] - t[peak])),
        "back_foot_load": float(loads[0]),
        "front_foot_load": float(loads[1]),
    }


def step_corner_clearance(ref: ReferenceMotion) -> dict[str, float]:
    """Closest approach [m] of each ground point (wheels' lowest points, tail,
    nose; world frame) to the step's corner, over the straight chords between
    nodes; ``{}`` on flat ground. A deck end that crosses the edge between two
    nodes is checked against the ground under it at neither, and may pass the
    corner by millimetres."""
    ground = Ground.from_settings(ref.meta.get("settings", {}))
    if ground.height <= 0:
        return {}
    corner = np.array([ground.edge_x, ground.height])  # the top's edge, world frame
    out = {}
    for name in ("back_wheel", "front_wheel", "tail", "nose"):
        points = ref["contact_point"][:, ref.contact(name)]
        start, chord = points[:-1], points[1:] - points[:-1]
        length2 = np.maximum((chord**2).sum(axis=1), 1e-18)
        along = np.clip(((corner - start) * chord).sum(axis=1) / length2, 0.0, 1.0)
        closest = start + along[:, None] * chord
        out[name] = float(np.linalg.norm(closest - corner, axis=1).min())
    return out
