"""Bookkeeping for an NLP: named matrix-shaped variable blocks and constraints.

CasADi's ``nlpsol`` wants one flat vector of variables and one of constraints;
this module keeps the names, shapes and bounds so a solution (or a violation)
can be read back by name and node.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np


@dataclass
class _Block:
    name: str
    symbol: ca.MX
    lower: np.ndarray
    upper: np.ndarray
    guess: np.ndarray


@dataclass
class DecisionVariables:
    """Named (rows, nodes) blocks of decision variables with bounds and a guess."""

    blocks: dict[str, _Block] = field(default_factory=dict)

    def add(self, name: str, rows: int, cols: int, lower=-np.inf, upper=np.inf, guess=0.0) -> ca.MX:
        if name in self.blocks:
            raise ValueError(f"variable block {name!r} defined twice")
        shape = (rows, cols)
        sym = ca.MX.sym(name, rows, cols)
        lo = np.broadcast_to(np.asarray(lower, dtype=float), shape).copy()
        hi = np.broadcast_to(np.asarray(upper, dtype=float), shape).copy()
        x0 = np.broadcast_to(np.asarray(guess, dtype=float), shape).copy()
        self.blocks[name] = _Block(name, sym, lo, hi, x0)
        return sym

    def __getitem__(self, name: str) -> ca.MX:
        return self.blocks[name].symbol

    def __contains__(self, name: str) -> bool:
        return name in self.blocks

    def fix(self, name: str, row: int | slice, col: int | slice, value) -> None:
        """Fix entries of a block by setting equal bounds (and the guess)."""
        b = self.blocks[name]
        b.lower[row, col] = value
        b.upper[row, col] = value
        b.guess[row, col] = value

    def bound(self, name: str, row, col, lower=None, upper=None) -> None:
        b = self.blocks[name]
        if lower is not None:
            b.lower[row, col] = np.maximum(b.lower[row, col], lower)
        if upper is not None:
            b.upper[row, col] = np.minimum(b.upper[row, col], upper)

    def set_guess(self, name: str, value) -> None:
        b = self.blocks[name]
        b.guess[...] = np.broadcast_to(np.asarray(value, dtype=float), b.guess.shape)

    def vector(self) -> ca.MX:
        return ca.vertcat(*[ca.vec(b.symbol) for b in self.blocks.values()])

    @staticmethod
    def _flat(arrays) -> np.ndarray:
        return np.concatenate([a.ravel(order="F") for a in arrays])

    def lower(self) -> np.ndarray:
        return self._flat(b.lower for b in self.blocks.values())

    def upper(self) -> np.ndarray:
        return self._flat(b.upper for b in self.blocks.values())

    def guess(self) -> np.ndarray:
        x0 = self._flat(b.guess for b in self.blocks.values())
        return np.clip(x0, self.lower(), self.upper())

    def pack(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """Flat vector from a dict of arrays (missing blocks take the guess)."""
        parts = {
            name: b.guess if values.get(name) is None else values[name]
            for name, b in self.blocks.items()
        }
        return np.clip(self.flat(parts), self.lower(), self.upper())

    def flat(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """Flat vector of every block's array in ``values`` (say, bounds from
        :meth:`unpack`), in the NLP's order, as given: no guess, no clipping."""
        return self._flat(
            np.broadcast_to(values[name], b.guess.shape) for name, b in self.blocks.items()
        )

    def unpack(self, x: np.ndarray) -> dict[str, np.ndarray]:
        out, offset = {}, 0
        x = np.asarray(x).ravel()
        for name, b in self.blocks.items():
            n = b.guess.size
            out[name] = x[offset : offset + n].reshape(b.guess.shape, order="F")
            offset += n
        return out

    @property
    def size(self) -> int:
        return sum(b.guess.size for b in self.blocks.values())


def _column(value, shape: tuple[int, int]) -> np.ndarray:
    """Broadcast a bound to ``shape``; a 1-D array of length ``rows`` is a column."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == shape[0] and shape[1] != shape[0]:
        arr = arr[:, None]
    return np.broadcast_to(arr, shape).copy()


@dataclass
class Constraints:
    """Named constraint groups ``lower <= g <= upper``, each (rows, cols) shaped."""

    groups: list[tuple[str, ca.MX, np.ndarray, np.ndarray]] = field(default_factory=list)

    def add(self, name: str, expr: ca.MX, lower=0.0, upper=0.0) -> None:
        shape = expr.shape
        lo, hi = _column(lower, shape), _column(upper, shape)
        self.groups.append((name, expr, lo, hi))

    def equal(self, name: str, expr: ca.MX, value=0.0) -> None:
        self.add(name, expr, value, value)

    def at_least(self, name: str, expr: ca.MX, value=0.0) -> None:
        self.add(name, expr, value, np.inf)

    def set_bounds(self, name: str, row, col, lower=None, upper=None) -> None:
        """Replace bounds of entries of group ``name`` (e.g. make a ``>= 0`` row an equality)."""
        for group, _, lo, hi in self.groups:
            if group == name:
                if lower is not None:
                    lo[row, col] = lower
                if upper is not None:
                    hi[row, col] = upper
                return
        raise KeyError(f"no constraint group {name!r}")

    def vector(self) -> ca.MX:
        return ca.vertcat(*[ca.vec(e) for _, e, _, _ in self.groups])

    def lower(self) -> np.ndarray:
        return np.concatenate([lo.ravel(order="F") for _, _, lo, _ in self.groups])

    def upper(self) -> np.ndarray:
        return np.concatenate([hi.ravel(order="F") for _, _, _, hi in self.groups])

    def slice_of(self, name: str) -> slice:
        """Where group ``name`` lies in the flat constraint vector."""
        offset = 0
        for group, _, lo, _ in self.groups:
            if group == name:
                return slice(offset, offset + lo.size)
            offset += lo.size
        raise KeyError(f"no constraint group {name!r}")

    def violations(self, g: np.ndarray, count: int = 10) -> list[tuple[str, int, int, float]]:
        """The ``count`` worst-violated entries as (group, row, column, violation)."""
        g = np.asarray(g).ravel()
        rows = []
        offset = 0
        for name, _, lo, hi in self.groups:
            n = lo.size
            vals = g[offset : offset + n].reshape(lo.shape, order="F")
            viol = np.maximum(lo - vals, 0) + np.maximum(vals - hi, 0)
            for r, c in zip(*np.nonzero(viol > 0)):
                rows.append((name, int(r), int(c), float(viol[r, c])))
            offset += n
        rows.sort(key=lambda item: -item[3])
        return rows[:count]

    @property
    def size(self) -> int:
        return sum(lo.size for _, _, lo, _ in self.groups)
