import numpy as np
import pytest

from ollie_env.model import SkaterParams
from trajopt.formulation.settings import build_settings


def test_defaults_match_design_numbers():
    p = SkaterParams()
    assert p.rider_mass == pytest.approx(73.0)
    assert p.total_mass == pytest.approx(75.0)
    assert p.body_weight == pytest.approx(73.0 * 9.81)
    assert p.deck_inertia == pytest.approx(2.0 * 0.8**2 / 12)
    assert p.leg_force_max == pytest.approx(3 * 73 * 9.81)


def test_derived_quantities_follow_overrides():
    p = SkaterParams().replace(torso_mass=40.0)
    assert p.rider_mass == pytest.approx(76.5)
    assert p.body_weight == pytest.approx(76.5 * 9.81)


@pytest.mark.parametrize(
    "field,value",
    [
        ("deck_mass", -1.0),
        ("torso_length", 0.0),
        ("tail_restitution", 1.5),
        ("gravity", float("nan")),
    ],
)
def test_invalid_values_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        SkaterParams(**{field: value})


def test_from_dict_rejects_unknown_keys():
    with pytest.raises(KeyError, match="deck_colour"):
        SkaterParams.from_dict({"deck_colour": 1})


def test_rider_mass_override_scales_links():
    p, _ = build_settings("SO", {"rider_mass": "60"})
    assert p.rider_mass == pytest.approx(60.0)
    assert p.torso_mass / p.pelvis_mass == pytest.approx(36.5 / 7.3)


def test_settings_reject_bad_input():
    with pytest.raises(KeyError, match="wheel_colour"):
        build_settings("SO", {"wheel_colour": "red"})
    with pytest.raises(ValueError, match="step_edge_x"):
        build_settings("OD", {"step_edge_x": "5.0"})
    with pytest.raises(ValueError, match="manoeuvre"):
        build_settings("KICKFLIP", {})
    with pytest.raises(ValueError, match="pop_node"):
        build_settings("SO", {"pop_node": "200"})
    with pytest.raises(ValueError, match="deck_mass"):
        build_settings("SO", {"deck_mass": "-2"})


def test_step_height_and_none_values_parse():
    _, s = build_settings("OD", {"step_height": "0.25", "min_wheel_height": "none"})
    assert s.step_height == 0.25 and s.min_wheel_height is None
    assert np.isclose(s.step_edge_x, 1.2)


def test_a_stored_mapping_without_the_wheel_springs_reads_rigid_wheels():
    """References written before ``wheel_stiffness`` existed have rigid wheels,
    although the default board's wheels are springs now."""
    stored = SkaterParams(wheel_stiffness=0.0, wheel_damping=0.0).to_dict()
    del stored["wheel_stiffness"], stored["wheel_damping"]
    old = SkaterParams.from_dict(stored)
    assert not old.compliant_wheels and old.wheel_damping == 0.0
    assert SkaterParams().compliant_wheels
    assert SkaterParams.from_dict(SkaterParams().to_dict()) == SkaterParams()
