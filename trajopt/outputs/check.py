"""``python -m trajopt check``: does a reference hold up in the forward simulator?"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ollie_env import metrics
from ollie_env.atomic import atomic_path
from ollie_env.control import PHYSICS_RATE_GAINS
from ollie_env.model import JOINT_DOFS
from ollie_env.reference import ReferenceMotion
from ollie_env.replay import (
    Replay,
    TrackingGains,
    contact_events,
    event_errors,
    one_step_defects,
    reference_touching,
    replay,
    replay_touching,
)
from ollie_env.sim import SimConfig
from ollie_env.success import ollie_outcome
from trajopt.outputs.step_error import integration_defects

BOARD_RMS_TARGET = 0.03  # m
EVENT_TARGET = 2  # nodes
ONE_STEP_P90 = 0.2  # m/s, 90th percentile of the one-step defect away from the strike
ONE_STEP_MAX = 0.5  # m/s, its maximum away from the strike, and at the strike


@dataclass
class OneStepSummary:
    """The one-step defects of a reference (see :func:`ollie_env.replay.one_step_defects`)."""

    defects: np.ndarray  # (N-1,) m/s
    strike: int | None  # the tail strike's node
    #: (N-1, 4) m/s, :func:`ollie_env.metrics.resting_contact_speed`
    resting: np.ndarray | None = None
    #: (N-1,) m/s, the part of the defect that is the file's own integrator's
    #: (:func:`trajopt.outputs.step_error.integration_defects`)
    integration: np.ndarray | None = None
    #: (N-1,) m, how far a leg passes a hard stop within each step
    #: (:func:`ollie_env.metrics.stop_overshoot`)
    overshoot: np.ndarray | None = None
    #: (N-1, 4) m/s, :func:`ollie_env.metrics.grazing_contact_speed`
    grazing: np.ndarray | None = None

    def without_strike(self, values: np.ndarray) -> np.ndarray:
        """Per-node ``values`` (N-1,) but the tail strike's node."""
        mask = np.ones(values.size, bool)
        if self.strike is not None:
            mask[self.strike] = False
        return values[mask]

    @property
    def away(self) -> np.ndarray:
        return self.without_strike(self.defects)

    @property
    def p90(self) -> float:
        return float(np.percentile(self.away, 90))

    @property
    def worst_node(self) -> int:
        masked = self.defects.copy()
        if self.strike is not None:
            masked[self.strike] = -1.0
        return int(np.argmax(masked))

    @property
    def at_strike(self) -> float | None:
        return None if self.strike is None else float(self.defects[self.strike])

    @property
    def meets_targets(self) -> bool:
        strike_ok = self.at_strike is None or self.at_strike <= ONE_STEP_MAX
        return self.p90 <= ONE_STEP_P90 and float(self.away.max()) <= ONE_STEP_MAX and strike_ok


def one_step_summary(ref: ReferenceMotion, config: SimConfig | None = None) -> OneStepSummary:
    strike = int(ref["impact_nodes"][0]) if ref["impact_nodes"].size else None
    return OneStepSummary(
        one_step_defects(ref, config),
        strike,
        metrics.resting_contact_speed(ref),
        integration_defects(ref),
        metrics.stop_overshoot(ref),
        metrics.grazing_contact_speed(ref),
    )


def format_one_step(summary: OneStepSummary) -> str:
    """The one-step line, and how fast the resting contacts move along their normals."""
    strike = (
        "no strike" if summary.at_strike is None else f"at the strike {summary.at_strike:.2f} m/s"
    )
    text = (
        f"  one step: defect p90 {summary.p90:.2f} m/s, max {summary.away.max():.2f} m/s "
        f"(node {summary.worst_node}), {strike}"
        f"{'' if summary.meets_targets else '  <-- above target'}"
    )
    if summary.integration is not None:
        part = summary.without_strike(summary.integration)
        text += (
            f"\n  the file's step alone (its integrator against the continuous motion, forces "
            f"held): p90 {np.percentile(part, 90):.2f} m/s, max {part.max():.2f} m/s"
        )
    over = summary.overshoot
    if over is not None and over.max() > 0:
        text += (
            f"\n  legs past a hard stop within a step: max {1000 * over.max():.1f} mm "
            f"(node {int(np.argmax(over))}), {int(np.sum(over > 1e-3))} steps by more than 1 mm"
        )
    resting = summary.resting
    if resting is not None:
        moving = resting[resting > 0]
        p90 = float(np.percentile(moving, 90)) if moving.size else 0.0
        node, contact = np.unravel_index(int(np.argmax(resting)), resting.shape)
        name = metrics.RESTING_CONTACTS[contact].replace("_", " ")
        text += (
            f"\n  resting contacts: normal speed p90 {p90:.3f} m/s, max {resting.max():.3f} m/s "
            f"({name}, node {node + 1}); a rigid contact at rest has 0"
        )
    grazing = summary.grazing
    if grazing is not None and grazing.max() > 0:
        node, contact = np.unravel_index(int(np.argmax(grazing)), grazing.shape)
        name = metrics.RESTING_CONTACTS[contact].replace("_", " ")
        text += (
            f"\n  unloaded contacts at a closed gap: approach max {grazing.max():.3f} m/s "
            f"({name}, node {node + 1}), {int(np.sum(grazing > 0.02))} over 0.02 m/s; "
            "a rigid surface stops them"
        )
    return text


@dataclass
class CheckRow:
    mode: str
    board_rms: float
    board_max: float
    joint_rms: float
    worst_event: float  # nodes; inf when an event is missing
    peak_height_ratio: float
    success: bool
    worst_event_name: str = ""  # e.g. "back_foot touches"

    @property
    def meets_targets(self) -> bool:
        return (
            self.board_rms <= BOARD_RMS_TARGET and self.worst_event <= EVENT_TARGET and self.success
        )


def evaluate(ref: ReferenceMotion, run: Replay, mode: str, start: int = 0) -> CheckRow:
    """The check's measures of ``run`` against ``ref`` over the nodes from ``start`` on.

    ``start`` > 0 is for a replay that starts there (``replay(..., start=)``):
    the RMS errors are taken over nodes ``start`` to the end, and the contact
    events are those of the reference and the replay after ``start``.
    """
    board = ref.body("board")
    err = np.linalg.norm(run.body_pos[start:, 0] - ref["body_pos"][start:, board], axis=1)
    joints = list(JOINT_DOFS)
    joint_err = run.q[start:, joints] - ref["q"][start:, joints]
    joint_rms = float(np.sqrt(np.mean(joint_err**2)))
    ref_touch, sim_touch = reference_touching(ref), replay_touching(run)
    worst, worst_name = 0.0, ""
    for name in ref_touch:
        ref_series, sim_series = ref_touch[name][start:], sim_touch[name][start:]
        errors = event_errors(ref_series, sim_series)
        for (node, kind), error in zip(contact_events(ref_series), errors):
            node += start
            error = float("inf") if error is None else float(error)
            if error > worst:
                worst, worst_name = error, f"{name} {kind} (node {node})"
    outcome = ollie_outcome(
        run.wheel_gap, run.foot_gap[-1], run.q[-1, 5] + run.q[-1, 6], metrics.peak_wheel_height(ref)
    )
    return CheckRow(
        mode,
        float(np.sqrt(np.mean(err**2))),
        float(err.max()),
        joint_rms,
        worst,
        outcome.height_ratio,
        outcome.success,
        worst_name,
    )


def check_replays(
    ref: ReferenceMotion, gains: TrackingGains | None = None, config: SimConfig | None = None
) -> tuple[list[CheckRow], Replay]:
    """The rows of :func:`check_reference` and the tracking replay they were read off."""
    tracking = replay(ref, gains or PHYSICS_RATE_GAINS, config)
    rows = [evaluate(ref, replay(ref, None, config), "open loop")]
    return rows + [evaluate(ref, tracking, "tracking")], tracking


def check_reference(
    ref: ReferenceMotion, gains: TrackingGains | None = None, config: SimConfig | None = None
) -> list[CheckRow]:
    """The open-loop and tracking replays of ``ref`` (``config``: the check's ``SimConfig()``)."""
    return check_replays(ref, gains, config)[0]


def target_measures(ref: ReferenceMotion, config: SimConfig | None = None) -> dict:
    """A reference measured as the physical-fidelity targets are: the tracking
    replay (``board_rms`` [m], ``worst_event`` [nodes], ``ollie``, ``tracks``:
    the tracking targets met), the one-step defects away from the strike
    (``one_step_p90``, ``one_step_max`` [m/s]) and at it (``one_step_strike``
    [m/s], None without a strike), ``one_step_meets`` (the one-step targets
    met) and the peak take-off and landing GRFs (``takeoff_bw``,
    ``landing_bw`` [rider BW])."""
    tracking = check_reference(ref, config=config)[1]
    one_step = one_step_summary(ref, config)
    grf = metrics.peak_grf_bw(ref)
    return {
        "board_rms": tracking.board_rms,
        "worst_event": tracking.worst_event,
        "ollie": tracking.success,
        "tracks": tracking.meets_targets,
        "one_step_p90": one_step.p90,
        "one_step_max": float(one_step.away.max()),
        "one_step_strike": one_step.at_strike,
        "one_step_meets": one_step.meets_targets,
        "takeoff_bw": grf["takeoff"],
        "landing_bw": grf["landing"],
    }


def event_cell(worst_event: float) -> str:
    """A row's worst contact-event error as printed: nodes, or "missing"."""
    return "missing" if np.isinf(worst_event) else f"{worst_event:.0f}"


def format_rows(name: str, rows: list[CheckRow]) -> str:
    lines = [
        f"{name}",
        f"  {'mode':10s} {'board RMS':>10s} {'board max':>10s} "
        f"{'joint RMS':>10s} {'events':>7s} {'height':>7s}  ollie  worst event",
    ]
    for r in rows:
        events = event_cell(r.worst_event)
        lines.append(
            f"  {r.mode:10s} {r.board_rms:9.3f}m {r.board_max:9.3f}m {r.joint_rms:10.3f} "
            f"{events:>7s} {r.peak_height_ratio:6.0%}  "
            f"{'yes' if r.success else 'no ':5s}  {r.worst_event_name}"
        )
    return "\n".join(lines)


def write_replay_gif(ref: ReferenceMotion, run: Replay, path: Path, title: str) -> Path:
    """A GIF of the replay (left, the reference as a ghost) beside the reference (right).

    Written atomically: a failed write leaves no file behind.
    """
    import imageio.v3 as iio

    from ollie_env.ground import Ground
    from ollie_env.model import BODY_NAMES, SkaterParams
    from ollie_env.render import SceneRenderer

    params = SkaterParams.from_dict(ref.meta["params"])
    renderer = SceneRenderer(params, Ground.from_settings(ref.meta.get("settings", {})))
    order = [ref.body(name) for name in BODY_NAMES]
    ref_pos, ref_angle = ref["body_pos"][:, order], ref["body_angle"][:, order]
    frames = []
    for k in range(ref.nodes):
        left = renderer.draw(
            run.body_pos[k], run.body_angle[k], ref_pos[k], ref_angle[k], f"{title}  node {k}"
        )
        right = renderer.draw(ref_pos[k], ref_angle[k], caption="reference")
        frames.append(np.concatenate([left, right], axis=1))
    with atomic_path(path) as tmp:
        iio.imwrite(tmp, frames, duration=40, loop=0)
    return Path(path)
