"""Checks and clips of the 1 kHz tick on ``(5,)`` to ``(3, 5)`` arrays: the same results, to the
bit, as their plain numpy spellings, for a fraction of the cost.

On arrays this small numpy's Python layer dominates: ``np.clip`` spends ~3 us in argument
handling before it calls the ``clip`` ufunc (~0.4 us), and ``mask.all()`` costs ~4x
``np.count_nonzero(mask)``. A tick makes a dozen such calls.
"""

from __future__ import annotations

import numpy as np

from services.controller.control.filters import FloatArray

try:  # the ufunc np.clip ends in (numpy._core._methods._clip): same loop, same bits
    from numpy._core.umath import clip as clip_ufunc
except ImportError:  # numpy < 2
    from numpy.core.umath import clip as clip_ufunc  # type: ignore[no-redef]


def clip(value: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """``np.clip(value, lo, hi)`` of a float array (a new array; NaN stays NaN)."""
    return clip_ufunc(value, lo, hi)


def all_true(mask: np.ndarray) -> bool:
    """``bool(mask.all())``."""
    return np.count_nonzero(mask) == mask.size


def in_range(value: FloatArray, lo: FloatArray, hi: FloatArray) -> bool:
    """``((value >= lo) & (value <= hi)).all()``: every element in ``[lo, hi]`` (NaN is not)."""
    mask = (value >= lo) & (value <= hi)
    return np.count_nonzero(mask) == mask.size


def within(value: FloatArray, bound: FloatArray) -> bool:
    """``((value >= -bound) & (value <= bound)).all()``, as ``abs(value) <= bound``: negation
    and ``abs`` are exact, so the two agree on every input (NaN, inf, signed zeros)."""
    mask = np.abs(value) <= bound
    return np.count_nonzero(mask) == mask.size
