"""Every shipped reference still agrees with the current model."""

from dataclasses import fields

import pytest

from ollie_env.model import SkaterParams
from ollie_env.reference import ReferenceMotion, shipped_reference_path
from trajopt.formulation.settings import ProblemSettings, build_settings
from trajopt.outputs.audit import audit
from trajopt.outputs.facts import check_facts

MANOEUVRES = ["SO", "RO", "OD", "OU"]


def _shipped(m):
    try:
        return ReferenceMotion.load(shipped_reference_path(m))
    except FileNotFoundError:
        pytest.skip(f"no shipped {m} reference")


@pytest.mark.parametrize("manoeuvre", MANOEUVRES)
def test_shipped_reference_passes_audit_with_current_model(manoeuvre):
    ref = _shipped(manoeuvre)
    result = audit(ref, SkaterParams.from_dict(ref.meta["params"]))
    assert result.passed, result.failures
    # the file was made with today's default model numbers
    assert SkaterParams.from_dict(ref.meta["params"]) == SkaterParams()


@pytest.mark.parametrize("manoeuvre", MANOEUVRES)
def test_shipped_reference_shows_the_manoeuvre(manoeuvre):
    ref = _shipped(manoeuvre)
    _, settings = build_settings(manoeuvre, {})
    # the defaults, and the second pass's clearance: the pass that was written
    expected = {**settings.to_dict(), "foot_clearance": settings.polish_foot_clearance}
    stored = ref.meta["settings"]
    # a key added after a file was written is absent from it, and readers take
    # the key's field default, the behaviour before it: the file is the
    # defaults' only where the manoeuvre keeps that default
    field_defaults = {f.name: f.default for f in fields(ProblemSettings)}
    missing = {key: expected[key] for key in expected.keys() - stored.keys()}
    assert missing == {key: field_defaults[key] for key in missing}
    assert stored == {key: value for key, value in expected.items() if key not in missing}
    failed = [f"{f.name}: {f.detail}" for f in check_facts(ref, settings) if not f.holds]
    assert not failed
    assert ref.meta["solver"]["J_P"] < 1e-6


def test_audit_catches_a_broken_reference():
    ref = _shipped("RO")
    arrays = dict(ref.arrays)
    arrays["u"] = arrays["u"] * 1.05  # efforts no longer balance the dynamics
    broken = ReferenceMotion(arrays, ref.meta)
    assert not audit(broken).passed
    assert "eom" in audit(broken).failures
