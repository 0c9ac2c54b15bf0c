"""The grid of a sweep and its expansion into cases.

Internal: not part of the public API (see :mod:`hte_sweep`).

A :class:`Grid` holds one axis per grid dimension; its cases are the full
Cartesian product in C order over :data:`GRID_DIMS`.

>>> grid = Grid(models=("iso10068_2012_model1",), directions=("x", "z"),
...             frequency=[30.0], amplitude=[100.0, 200.0], tool_mass=[5.0])
>>> grid.shape
(1, 2, 1, 1, 2, 1)
>>> cases = grid.cases()
>>> cases.direction.tolist(), cases.amplitude.tolist(), cases.forcing[0].name
(['x', 'x', 'z', 'z'], [100.0, 200.0, 100.0, 200.0], 'sine')
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .forcing import SINE, Forcing
from .yamlio import brief

GRID_DIMS = ("model", "direction", "forcing", "frequency", "amplitude", "tool_mass")
NUMERIC_DIMS = ("frequency", "amplitude", "tool_mass")
LABEL_DIMS = ("model", "direction", "forcing")


def _axis(name: str, values, *, allow_zero: bool = False) -> np.ndarray:
    arr = np.atleast_1d(_numbers(name, values)).ravel()
    if arr.size == 0:
        raise ValueError(f"{name}: must not be empty")
    for x in arr:
        if not math.isfinite(x):
            raise ValueError(f"{name}: must be finite, got {float(x)!r}")
        if x < 0 or (x == 0 and not allow_zero):
            must = "zero or positive" if allow_zero else "positive"
            raise ValueError(f"{name}: must be {must}, got {float(x)!r}")
    if len(np.unique(arr)) != arr.size:
        raise ValueError(f"{name}: values must be distinct, got {brief(arr.tolist())}")
    return arr


def _numbers(name: str, values) -> np.ndarray:
    """``values`` as floats; ValueError naming ``name`` for anything that is not a real number (True too)."""
    arr = np.asarray(values, dtype=object if isinstance(values, (list, tuple)) else None)
    if arr.dtype.kind in "iuf":
        return arr.astype(float)
    for v in arr.ravel():
        v = v.item() if isinstance(v, np.generic) else v
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{name}: expected a number, got {brief(v)}")
    return arr.astype(float)


def _labels(name: str, values) -> tuple[str, ...]:
    items = (values,) if isinstance(values, str) else tuple(values)
    if not items:
        raise ValueError(f"{name}: must not be empty")
    for v in items:
        if not isinstance(v, str):
            raise ValueError(f"{name}: expected names, got {brief(v)}")
    if len(set(items)) != len(items):
        raise ValueError(f"{name}: names must be distinct, got {brief(list(items))}")
    return items


@dataclass(frozen=True)
class Grid:
    """Axes of a sweep. Amplitude may be zero (a valid, if trivial, case)."""

    models: tuple[str, ...]
    directions: tuple[str, ...]
    frequency: np.ndarray
    amplitude: np.ndarray
    tool_mass: np.ndarray
    forcings: tuple[Forcing, ...]
    model_labels: tuple[tuple[str, str], ...]  # (model, human-readable label) for the dataset's attributes

    def __init__(self, models, directions, frequency, amplitude, tool_mass, forcings=(SINE,), model_labels=None):
        object.__setattr__(self, "models", _labels("models", models))
        object.__setattr__(self, "directions", _labels("directions", directions))
        object.__setattr__(self, "frequency", _axis("frequency", frequency))
        object.__setattr__(self, "amplitude", _axis("amplitude", amplitude, allow_zero=True))
        object.__setattr__(self, "tool_mass", _axis("tool_mass", tool_mass))
        forcings = tuple(forcings)
        _labels("forcing", [f.name for f in forcings])
        object.__setattr__(self, "forcings", forcings)
        labels = dict(model_labels or {})
        object.__setattr__(self, "model_labels", tuple((m, str(labels[m])) for m in self.models if m in labels))

    @property
    def axes(self) -> dict[str, np.ndarray]:
        """The coordinate values of every grid dim (the forcings by name)."""
        return {
            "model": np.array(self.models, dtype=object),
            "direction": np.array(self.directions, dtype=object),
            "forcing": np.array([f.name for f in self.forcings], dtype=object),
            "frequency": self.frequency,
            "amplitude": self.amplitude,
            "tool_mass": self.tool_mass,
        }

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a) for a in self.axes.values())

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def cases(self, index=None) -> "Cases":
        """Cases of the grid, all of them or those at flat C-order ``index``."""
        flat = np.arange(self.size) if index is None else np.asarray(index, dtype=np.int64)
        sub = np.unravel_index(flat, self.shape)
        axes = self.axes
        axes["forcing"] = np.empty(len(self.forcings), dtype=object)
        axes["forcing"][:] = self.forcings
        return Cases(*(axes[dim][sub[d]] for d, dim in enumerate(GRID_DIMS)))


@dataclass(frozen=True)
class Cases:
    """One entry per case: model and direction names, the forcing (a :class:`~hte_sweep.forcing.Forcing`),
    frequency [Hz], amplitude [N], tool mass [kg]."""

    model: np.ndarray
    direction: np.ndarray
    forcing: np.ndarray
    frequency: np.ndarray
    amplitude: np.ndarray
    tool_mass: np.ndarray

    def __len__(self) -> int:
        return len(self.frequency)

    def take(self, index) -> "Cases":
        return Cases(*(np.asarray(getattr(self, d))[index] for d in GRID_DIMS))
