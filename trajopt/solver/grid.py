"""Round what IPOPT is given to a coarser grid, so a solve's path is the
machine's no longer.

NumPy's BLAS picks its kernels for the CPU it runs on, and two kernels sum a
dot product in different orders: a start built with NumPy (the initial
guess's inverse kinematics and finite differences, the impact's hand
solution, the schedule read off a guess) then differs from one machine to
another in the last bits of some of its numbers (a few parts in 1e15), and
IPOPT's path from it can end in another local optimum
(``benchmarks/roundoff_spread.py``). IPOPT and MUMPS themselves run on
CasADi's own OpenBLAS build (fixed CORE2 kernels) with one thread, whose
sums do not depend on the CPU. What the grid cannot make equal is the
system's math library, whose sin and cos CasADi's functions call: two
machines with different libm builds may still part ways.

:func:`snap` rounds every number to ``bits`` significant bits, and every
number below 1 in magnitude to the grid of 1 (a step of 2^(1-bits)): a sum
that cancels to 0 on one machine and to 1e-17 on another then gives 0 on
both. Two starts that differ only in their last bits become the same start
unless a number lies within round-off of a grid cell's edge, which for 32
bits and differences of 1e-15 is about one number in 10^5. Rounding is half
to even and exact in floating point; zeros, infinities and numbers on the
grid (small integers, halves) are unchanged.

The grid is off by default (:func:`start_grid_bits` is None): the shipped
references were solved without it, and a solve with it takes another path.
``python -m trajopt solve ... --start-grid 32`` turns it on for one process
(:func:`set_start_grid_bits`); the reference records it in
``meta.solver.start_grid_bits``.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

#: the grid ``--start-grid`` suggests, in significand bits (float64 holds 53):
#: moves of at most 2^-32 of a number (about 2.3e-10; 2^-32 absolute below 1),
#: far below the solver's tolerances (1e-8 and coarser) and far above BLAS
#: round-off (1e-16)
START_GRID_BITS = 32

_bits: int | None = None  # this process's grid for IPOPT's inputs (None: off)


def check_bits(bits: int | None) -> int | None:
    """``bits`` if it is None or a whole number of bits 1-52, else ValueError."""
    if bits is not None and (
        isinstance(bits, bool) or not 1 <= int(bits) <= 52 or int(bits) != bits
    ):
        raise ValueError(f"the start grid must be 1 to 52 significand bits, not {bits!r}")
    return None if bits is None else int(bits)


def set_start_grid_bits(bits: int | None) -> None:
    """Round every later solve's IPOPT inputs in this process to ``bits``
    significand bits (None: no rounding, the default)."""
    global _bits
    _bits = check_bits(bits)


def start_grid_bits() -> int | None:
    """This process's grid (:func:`set_start_grid_bits`); None when off."""
    return _bits


@contextmanager
def start_grid(bits: int | None) -> Iterator[None]:
    """This process's grid set to ``bits`` inside the block, and put back after."""
    global _bits
    previous = _bits
    set_start_grid_bits(bits)
    try:
        yield
    finally:
        _bits = previous


def add_start_grid_argument(
    parser: argparse.ArgumentParser,
    help: str = "round IPOPT's inputs to BITS significand bits (trajopt solve --start-grid)",
) -> None:
    """The ``--start-grid BITS`` option (checked by :func:`check_bits` where it is used)."""
    parser.add_argument("--start-grid", type=int, metavar="BITS", help=help)


def snap(values: np.ndarray, bits: int | None = START_GRID_BITS) -> np.ndarray:
    """``values`` (float64) rounded to ``bits`` significant bits, and to the
    grid of 1 below 1 in magnitude (steps of 2^(1-bits)).

    ``bits=None`` returns a float64 copy unchanged. Non-finite entries are
    kept as they are.
    """
    a = np.array(values, dtype=np.float64, copy=True)
    if check_bits(bits) is None:
        return a
    finite = np.isfinite(a)
    x = a[finite]
    exponent = np.maximum(np.frexp(x)[1], 1)  # |x| < 2**exponent; 1 below 1
    a[finite] = np.ldexp(np.round(np.ldexp(x, bits - exponent)), exponent - bits)
    return a
