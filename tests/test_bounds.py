"""Which bounds a reference reaches (trajopt.outputs.bounds, `trajopt bounds`)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from ollie_env.model import SkaterParams
from ollie_env.reference import ReferenceMotion, shipped_reference_path
from trajopt.cli import main
from trajopt.outputs.bounds import bound_uses, bounds_markdown, reached_bounds


@pytest.fixture(scope="module")
def so() -> ReferenceMotion:
    return ReferenceMotion.load(shipped_reference_path("SO"))


def edited(ref: ReferenceMotion, **settings) -> ReferenceMotion:
    """A copy of ``ref`` whose arrays may be changed, with settings overridden."""
    meta = copy.deepcopy(ref.meta)
    meta["settings"].update(settings)
    return ReferenceMotion({k: v.copy() for k, v in ref.arrays.items()}, meta)


def use_of(ref: ReferenceMotion, name: str):
    return next(use for use in bound_uses(ref) if use.name == name)


def test_an_effort_at_its_bound_is_reached_at_that_node_only(so):
    ref = edited(so)
    torque_max = SkaterParams.from_dict(so.meta["params"]).torque_max
    i = list(ref["u_names"]).index("tau_b")
    assert not use_of(ref, "effort tau_b").reached
    ref["u"][12, i] = -torque_max
    ref["u"][13, i] = 0.99 * torque_max  # 1 % short: not at the bound
    use = use_of(ref, "effort tau_b")
    assert use.nodes == (12,)
    assert use.peak == pytest.approx(torque_max)
    assert use.unit == "N m"


def test_contact_force_share_is_the_load_over_the_bound(so):
    ref = edited(so)
    bw = SkaterParams.from_dict(so.meta["params"]).body_weight
    force_max = so.meta["settings"]["contact_force_max_bw"] * bw
    j = ref.contact("back_wheel")
    use = use_of(ref, "back_wheel force")
    assert use.share == pytest.approx(ref["contact_force"][:, j, 1].max() / force_max)
    k = int(np.argmax(ref["contact_force"][:, j, 1]))
    ref["contact_force"][k, j, 1] = force_max
    assert use_of(ref, "back_wheel force").nodes == (k,)


def test_a_tighter_speed_bound_is_reached_where_the_board_exceeds_it(so):
    fastest = float(np.abs(so["dq"][:, 1]).max())
    assert not use_of(so, "velocity y_s").reached
    ref = edited(so, speed_max=fastest)
    assert use_of(ref, "velocity y_s").reached
    assert "velocity y_s" in [use.name for use in reached_bounds(ref)]


def test_human_limits_are_read_only_where_the_settings_set_them(so):
    names = [use.name for use in bound_uses(so)]
    assert not any("rate" in n or "power" in n for n in names)
    assert "back_wheel descent" in names  # the defaults' touchdown bound
    unset = [use.name for use in bound_uses(edited(so, wheel_descent_max=None))]
    assert not any("descent" in n for n in unset)
    i = list(so["u_names"]).index("F_f")
    fastest = float(np.abs(np.diff(so["u"][:, i]) / np.diff(so["t"])).max())
    ref = edited(so, leg_force_rate_max=fastest, wheel_descent_max=100.0)
    rate = use_of(ref, "front leg force rate")
    assert rate.reached and rate.peak == pytest.approx(fastest)
    assert not use_of(ref, "back_wheel descent").reached


def test_cli_lists_reached_bounds_and_rejects_bad_input(capsys, tmp_path):
    assert main(["bounds", str(shipped_reference_path("RO")), "--near", "0"]) == 0
    out = capsys.readouterr().out
    assert "bound(s) reached" in out and "effort tau_t" in out
    assert main(["bounds", str(tmp_path / "missing.npz")]) == 2
    assert main(["bounds", str(shipped_reference_path("RO")), "--near", "1.5"]) == 2
    assert "--near" in capsys.readouterr().err


def test_report_table_has_a_row_per_reference(so):
    ref = edited(so)
    j = ref.contact("front_wheel")
    ref["contact_force"][30, j, 1] = 20 * SkaterParams.from_dict(so.meta["params"]).body_weight
    lines = bounds_markdown([so, ref])
    rows = [line for line in lines if line.startswith("| SO")]
    assert len(rows) == 2
    assert "front_wheel force (30)" in rows[1] and "200.0%" in rows[1]
