"""The setting files shipped in ``configs/``: each one loads, reaches the
problem for every manoeuvre, and is named in the docs that report it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from trajopt.formulation.config_file import load_config_file
from trajopt.formulation.problem import transcribe
from trajopt.formulation.settings import MANOEUVRES, build_settings

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.toml"))


def test_configs_are_shipped():
    assert CONFIGS, "configs/ holds no .toml file"


@pytest.mark.parametrize("manoeuvre", MANOEUVRES)
@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_config_builds_every_manoeuvre(path, manoeuvre):
    overrides = load_config_file(path)
    params, settings = build_settings(manoeuvre, overrides)
    for key, value in overrides.items():
        source = params if hasattr(params, key) else settings
        expected = None if isinstance(value, str) and value.lower() == "none" else value
        assert getattr(source, key) == expected, key
    transcribe(params, settings)


def test_rigid_wheels_take_away_the_spring_and_the_bounds():
    """The defaults are compliant; ``rigid_wheels.toml`` gives the rigid board
    back, without the spring's law and the bounds that came with it."""
    overrides = load_config_file(ROOT / "configs" / "rigid_wheels.toml")
    compliant = {g for g, *_ in transcribe(*build_settings("SO", {})).constraints.groups}
    params, settings = build_settings("SO", overrides)
    rigid = {g for g, *_ in transcribe(params, settings).constraints.groups}
    assert params.wheel_stiffness == 0 and build_settings("SO", {})[0].wheel_stiffness > 0
    assert {"wheel_law", "stop_path", "wheel_descent"} <= compliant - rigid
    # the defaults' tighter slip limit from the peak on, which the rigid file drops
    default_settings = build_settings("SO", {})[1]
    assert default_settings.landing_slip_max < default_settings.loaded_slip_max
    assert settings.landing_slip_max is None


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_config_is_documented(path):
    docs = (ROOT / "docs" / "physical_fidelity.md").read_text()
    assert f"configs/{path.name}" in docs


def test_the_ollie_down_pops_and_asks_for_a_height_over_the_top():
    """OD's default strikes its tail and must lift both wheels at the peak
    node, the back one while still over the step's top in its sketch (a pop
    with no height lifts only the nose); ``ollie_down_roll_off.toml`` gives
    the authors' roll-off back, with no pop and no height."""
    from ollie_env.kinematics import ground_points
    from trajopt.solver.guess import board_sketch

    params, settings = build_settings("OD", {})
    assert params.wheel_stiffness > 0 and settings.pop_node < settings.peak_node
    groups = {g: lo for g, _, lo, _ in transcribe(params, settings).constraints.groups}
    assert settings.min_wheel_height > 0
    assert np.all(groups["wheel_height"] == settings.min_wheel_height)
    # the sketch's back wheel is over the top there
    back_wheel = ground_points(board_sketch(params, settings)[settings.peak_node], params)[0]
    assert float(back_wheel[0]) < settings.step_edge_x
    # the roll-off asks for neither
    roll_off = load_config_file(ROOT / "configs" / "ollie_down_roll_off.toml")
    _, rolled = build_settings("OD", roll_off)
    assert rolled.pop_node is None and rolled.min_wheel_height is None
    rolled_groups = transcribe(*build_settings("OD", roll_off)).constraints.groups
    assert "wheel_height" not in {g for g, *_ in rolled_groups}
