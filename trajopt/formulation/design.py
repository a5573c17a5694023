"""Board design: board geometry as decision variables of the NLP.

``--design deck_length,wheelbase`` makes those :class:`SkaterParams` fields
variables of the optimisation, each within :data:`DESIGN_BOUNDS`. The board's
mass and inertia follow from its geometry through the model's own board model
(:meth:`SkaterParams.board_mass`, :meth:`SkaterParams.board_inertia`: a uniform
deck plus a point mass per truck and its wheels at each wheel's station), with
one design rule: the deck keeps the base board's mass per metre, so a longer
deck is heavier (``deck_mass = deck_mass_0 * deck_length / deck_length_0``).
The simulator builds its board from the same fields, so a designed reference
(its ``params`` carry the chosen geometry and the deck mass that follows)
replays on the board it was optimised for.

How the symbols reach the NLP: :class:`DesignParams` stands in for a
:class:`SkaterParams` whose design fields are CasADi symbols (SX inside the
per-node functions, whose extra input they become, see :func:`design_inputs`;
MX where the transcription writes expressions directly). Every other field,
and every derived quantity, is computed by the model's own code.
"""

from __future__ import annotations

import types
from typing import Any

import casadi as ca
import numpy as np

from ollie_env.model import SkaterParams

#: the board-geometry fields a design may vary, and their bounds [m]: decks of
#: street and cruiser boards, and trucks from short to long
DESIGN_BOUNDS: dict[str, tuple[float, float]] = {
    "deck_length": (0.70, 0.95),
    "wheelbase": (0.33, 0.55),
    "ground_clearance": (0.07, 0.11),
}
#: the tail and the nose each reach at least this far beyond their wheels [m]
MIN_OVERHANG = 0.10
_FIELDS = frozenset(SkaterParams.field_names())


def parse_design(text: str) -> tuple[str, ...]:
    """The design keys of a ``--design``/``design`` string ("" for none).

    Raises ValueError naming a key that is not board geometry.
    """
    keys = tuple(k.strip() for k in text.split(",") if k.strip())
    for key in keys:
        if key not in DESIGN_BOUNDS:
            kind = "a rider or model setting" if key in _FIELDS else "an unknown key"
            raise ValueError(
                f"design key {key!r} is not board geometry ({kind}); "
                f"choose from {', '.join(DESIGN_BOUNDS)}"
            )
    if len(set(keys)) != len(keys):
        raise ValueError(f"design keys repeat: {text!r}")
    return keys


class DesignParams:
    """A :class:`SkaterParams` with the design fields replaced by symbols.

    ``values`` maps each design key to a CasADi expression (SX or MX). Derived
    quantities (``body_masses()``, ``board_inertia`` ...) are the model's own
    methods evaluated on this object, so they follow the symbols.
    """

    def __init__(self, base: SkaterParams, values: dict[str, Any]):
        self.base = base
        self.overrides = dict(values)
        if "deck_length" in values:
            density = base.deck_mass / base.deck_length  # kg per metre of deck
            self.overrides["deck_mass"] = density * values["deck_length"]

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name in ("base", "overrides"):
            raise AttributeError(name)
        if name in self.overrides:
            return self.overrides[name]
        if name in _FIELDS:
            return getattr(self.base, name)
        attr = getattr(SkaterParams, name)
        if isinstance(attr, property):
            return attr.fget(self)
        if callable(attr):
            return types.MethodType(attr, self)
        raise AttributeError(name)


class BoardDesign:
    """The design variables of one problem: keys, symbols, bounds."""

    def __init__(self, base: SkaterParams, keys: tuple[str, ...]):
        self.base, self.keys = base, keys
        self.symbol = ca.SX.sym("design", len(keys))
        self.sx = DesignParams(base, {k: self.symbol[i] for i, k in enumerate(keys)})
        self.sx.__dict__["design_symbol"] = self.symbol  # see design_inputs

    def lower(self) -> np.ndarray:
        return np.array([DESIGN_BOUNDS[k][0] for k in self.keys])

    def upper(self) -> np.ndarray:
        return np.array([DESIGN_BOUNDS[k][1] for k in self.keys])

    def nominal(self) -> np.ndarray:
        """The base board's values, clipped into the bounds (the guess)."""
        values = np.array([getattr(self.base, k) for k in self.keys])
        return np.clip(values, self.lower(), self.upper())

    def mx(self, variable: ca.MX) -> DesignParams:
        """Params whose design fields are the NLP's variable ``variable``."""
        return DesignParams(self.base, {k: variable[i] for i, k in enumerate(self.keys)})

    def params(self, values: np.ndarray) -> SkaterParams:
        """The concrete board of a solution (validated like any SkaterParams)."""
        numbers = {k: float(v) for k, v in zip(self.keys, np.ravel(values))}
        designed = DesignParams(self.base, numbers)
        changes = {k: float(designed.overrides[k]) for k in designed.overrides}
        return self.base.replace(**changes)


def design_inputs(p: Any) -> list:
    """Extra inputs of a per-node function built from ``p``: the design symbol
    for :class:`DesignParams` made by :class:`BoardDesign`, else none."""
    symbol = getattr(p, "design_symbol", None)
    return [] if symbol is None else [symbol]
