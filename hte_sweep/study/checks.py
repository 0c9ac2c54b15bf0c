"""Checks of single input values that every front door shares: numbers, frequencies, hours.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from hte_sweep.errors import InputError


def is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_non_negative(value, where: str) -> float:
    if not is_number(value) or not math.isfinite(float(value)):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    if value < 0:
        raise InputError(f"{where}: must be non-negative, got {value!r}")
    return float(value)


def check_frequencies(frequency, where: str = "frequency") -> np.ndarray:
    """``frequency`` as a float array (any shape), every value positive and finite."""
    try:
        f = np.asarray(frequency, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where}: expected a number or an array of numbers [Hz], got {frequency!r}") from None
    if f.size == 0:
        raise InputError(f"{where}: no values given")
    bad = ~(np.isfinite(f) & (f > 0))
    if bad.any():
        value = float(f[bad].flat[0])
        raise InputError(f"{where}: must be positive and finite [Hz], got {value!r}")
    return f


def check_hours(value, where: str = "hours") -> float:
    if not is_number(value) or not math.isfinite(float(value)) or float(value) <= 0:
        raise InputError(f"{where}: must be a positive, finite number of hours, got {value!r}")
    return float(value)
