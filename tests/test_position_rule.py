"""The position rule of a step (``position_rule``): the audit checks the
file's own rule."""

from __future__ import annotations

from ollie_env.reference import ReferenceMotion, shipped_reference_path
from trajopt.outputs.audit import audit


def test_audit_reads_the_position_rule_from_the_file():
    """A reference integrated with one rule fails the other rule's check."""
    ref = ReferenceMotion.load(shipped_reference_path("OD"))
    assert ref.meta["settings"]["position_rule"] == "trapezoid"
    assert audit(ref).errors["integrator"] < 1e-6
    meta = {**ref.meta, "settings": {**ref.meta["settings"], "position_rule": "euler"}}
    assert audit(ReferenceMotion(dict(ref.arrays), meta)).errors["integrator"] > 1e-3
