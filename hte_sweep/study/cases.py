"""The grid of a sweep and its expansion into cases.

Internal: not part of the public API (see :mod:`hte_sweep`).

A :class:`Grid` holds one axis per grid dimension; its cases are the full
Cartesian product in C order over its :attr:`~Grid.dims`: the fixed
:data:`GRID_DIMS`, then its scale dims (:class:`ScaleAxis`), whose
coordinates multiply named model coefficients. Code that needs a grid's
dims asks the grid (or, for a dataset, :func:`grid_dims_of`); the positions
of the fixed dims, such as the amplitude axis, are the same in every grid.

>>> grid = Grid(models=("iso10068_2012_model1",), directions=("x", "z"),
...             frequency=[30.0], amplitude=[100.0, 200.0], tool_mass=[5.0])
>>> grid.shape
(1, 2, 1, 1, 2, 1)
>>> cases = grid.cases()
>>> cases.direction.tolist(), cases.amplitude.tolist(), cases.forcing[0].name
(['x', 'x', 'z', 'z'], [100.0, 200.0, 100.0, 200.0], 'sine')

With a scale dim (the config key ``parameters``, resolved against the
models by :func:`hte_sweep.study.build.build`):

>>> k2 = ScaleAxis.cartesian("iso10068_2012_model1:z:k2", [1.0, 1.3],
...                          (Target("iso10068_2012_model1", "z", "k2", "stiffness", 50000.0),))
>>> grid = Grid(("iso10068_2012_model1",), ("x", "z"), [30.0], [200.0], [5.0], scales=(k2,))
>>> grid.dims[-1], grid.shape
('scale_iso10068_2012_model1__z__k2', (1, 2, 1, 1, 1, 1, 2))
>>> cases = grid.cases()
>>> [grid.case_scales(m, d, row) for m, d, row in zip(cases.model, cases.direction, cases.scales)]
[(), (), (('k2', 1.0),), (('k2', 1.3),)]
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from hte_sweep.engine.forcing import SINE, Forcing
from hte_sweep.engine.names import labels
from hte_sweep.errors import InputError
from hte_sweep.study.gloves import BARE_HAND, GLOVE_DIM, Glove
from hte_sweep.study.yamlio import brief

GRID_DIMS = ("model", "direction", "forcing", "frequency", "amplitude", "tool_mass")  # first in every grid
NUMERIC_DIMS = ("frequency", "amplitude", "tool_mass")
LABEL_DIMS = ("model", "direction", "forcing")
SCALE_PREFIX = "scale_"
SAMPLE_DIM = "sample"  # the scale dim of a sensitivity study: one coordinate per sample
REALISATION_DIM = "realisation"  # the records of a study's random forces, 0, 1, ...
PARAMETER_DIM = "parameter"  # the parameters of the sample dim (not a grid dim)


def scale_dim(key: str) -> str:
    """The dataset dim of a ``parameters`` key: ``scale_`` and the key, each ``:`` written ``__``.

    >>> scale_dim("k2"), scale_dim("iso10068_2012_model1:z:k2")
    ('scale_k2', 'scale_iso10068_2012_model1__z__k2')
    """
    return SCALE_PREFIX + key.replace(":", "__")


def is_scale_dim(dim) -> bool:
    return isinstance(dim, str) and (dim.startswith(SCALE_PREFIX) or dim == SAMPLE_DIM)


def grid_dims_of(ds) -> tuple[str, ...]:
    """The grid dims of a results dataset (or of a variable): :data:`GRID_DIMS`, its ``glove`` and
    ``realisation`` dims if it has them, then its scale dims, in the order of its ``status`` variable
    where it has one."""
    dims = ds["status"].dims if hasattr(ds, "data_vars") and "status" in ds.data_vars else ds.dims
    return GRID_DIMS + tuple(d for d in dims if d in (GLOVE_DIM, REALISATION_DIM) or is_scale_dim(d))


# --- grid dims held as scalar coordinates ----------------------------------------------------
# ``simulate`` keeps a grid dim whose argument is a scalar as a scalar coordinate (as ``sel`` of one
# value would); the analysis runs on every grid dim, so those coordinates become dims of length 1
# while it runs, and scalar coordinates again in what it returns.


def is_one_value(value) -> bool:
    """Whether a grid argument is one value (a name, a number, a 0-d array), which gives a scalar
    coordinate, rather than a list of them (None, the default of some, is neither)."""
    if value is None or isinstance(value, (dict, list, tuple)):
        return False
    return isinstance(value, str) or np.ndim(value) == 0


def one_value(value):
    """A 0-d array (numpy's or xarray's) as the Python value it holds; anything else as it is."""
    return value.item() if hasattr(value, "item") and is_one_value(value) else value


def one_value_dims(given: dict) -> list[str]:
    """The dims of ``given`` (dim: argument) whose argument is one value: those a result holds as
    scalar coordinates."""
    return [dim for dim, value in given.items() if is_one_value(value)]


def _is_xarray(obj) -> bool:
    return hasattr(obj, "coords") and hasattr(obj, "sizes")


def _is_grid_dim(name) -> bool:
    return name in GRID_DIMS or name in (GLOVE_DIM, REALISATION_DIM) or is_scale_dim(name)


def scalar_grid_coords(obj) -> tuple[str, ...]:
    """The grid dims that the xarray object ``obj`` holds as scalar coordinates, in the order of its
    coordinates."""
    return tuple(name for name, c in obj.coords.items() if c.ndim == 0 and _is_grid_dim(name))


def with_grid_dims(obj):
    """``obj`` with its scalar grid coordinates as dims of length 1, every grid dim in the grid's order
    before the others.

    >>> import xarray as xr
    >>> ds = xr.Dataset({"e": (("model", "kind"), [[1.0, 2.0]])}, coords={"model": ["m"], "frequency": 30.0})
    >>> with_grid_dims(ds).e.dims
    ('model', 'frequency', 'kind')
    """
    scalar = scalar_grid_coords(obj)
    if not scalar:
        return obj
    expanded = obj.expand_dims(list(scalar))
    fixed = [d for d in (*GRID_DIMS, GLOVE_DIM, REALISATION_DIM) if d in expanded.dims]
    order = (
        fixed
        + [d for d in expanded.dims if is_scale_dim(d) and d != SAMPLE_DIM]
        + [SAMPLE_DIM] * (SAMPLE_DIM in expanded.dims)
    )
    return expanded.transpose(*order, ...)


def squeezed(obj, dims):
    """``obj`` (a result of the analysis, or anything else) with each of ``dims`` it has, of length
    1, as a scalar coordinate."""
    if not _is_xarray(obj):
        return obj
    present = [d for d in dims if d in obj.dims and obj.sizes[d] == 1]
    return obj.squeeze(present) if present else obj


def on_grid_dims(func):
    """``func(ds, ...)`` run on :func:`with_grid_dims` of ``ds``, its result :func:`squeezed` back."""

    @functools.wraps(func)
    def wrapper(ds, *args, **kwargs):
        scalar = scalar_grid_coords(ds) if _is_xarray(ds) else ()
        if not scalar:
            return func(ds, *args, **kwargs)
        return squeezed(func(with_grid_dims(ds), *args, **kwargs), scalar)

    return wrapper


@dataclass(frozen=True)
class Target:
    """A coefficient that a scale key multiplies: model, direction, coefficient name, its kind and value."""

    model: str
    direction: str
    coefficient: str
    kind: str  # "mass", "stiffness" or "damping"
    value: float

    def label(self) -> str:
        return f"{self.model}:{self.direction}:{self.coefficient}"


@dataclass(frozen=True)
class ScaleAxis:
    """A grid dimension whose coordinates scale model coefficients.

    Column q of ``factors`` (one row per coordinate) multiplies every
    coefficient of ``targets[q]``, those that ``keys[q]`` names. An axis of
    the config key ``parameters`` has one key, and its factors are its
    coordinates; the sample axis of a sensitivity study (dim ``sample``)
    has a column per parameter and the sample numbers 0, 1, ... as its
    coordinates.
    """

    dim: str
    keys: tuple[str, ...]
    factors: np.ndarray  # (coordinates, keys)
    targets: tuple[tuple[Target, ...], ...]  # per key

    @classmethod
    def cartesian(cls, key: str, values, targets) -> ScaleAxis:
        values = np.asarray(values, dtype=float).reshape(-1, 1)
        return cls(scale_dim(key), (key,), values, (tuple(targets),))

    @classmethod
    def samples(cls, keys, factors, targets) -> ScaleAxis:
        return cls(SAMPLE_DIM, tuple(keys), np.asarray(factors, dtype=float), tuple(tuple(t) for t in targets))

    @property
    def coordinate(self) -> np.ndarray:
        return np.arange(len(self.factors)) if self.dim == SAMPLE_DIM else self.factors[:, 0]

    def __len__(self) -> int:
        return len(self.factors)


def axis_values(name: str, values, *, allow_zero: bool = False) -> np.ndarray:
    arr = np.atleast_1d(_numbers(name, values)).ravel()
    if arr.size == 0:
        raise InputError(f"{name}: must not be empty")
    for x in arr:
        if not math.isfinite(x):
            raise InputError(f"{name}: must be finite, got {float(x)!r}")
        if x < 0 or (x == 0 and not allow_zero):
            must = "zero or positive" if allow_zero else "positive"
            raise InputError(f"{name}: must be {must}, got {float(x)!r}")
    if len(np.unique(arr)) != arr.size:
        raise InputError(f"{name}: values must be distinct, got {brief(arr.tolist())}")
    return arr


def _numbers(name: str, values) -> np.ndarray:
    """``values`` as floats; ValueError naming ``name`` for anything that is not a real number (True too)."""
    arr = np.asarray(values, dtype=object if isinstance(values, (list, tuple)) else None)
    if arr.dtype.kind in "iuf":
        return arr.astype(float)
    for v in arr.ravel():
        v = v.item() if isinstance(v, np.generic) else v
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{name}: expected a number, got {brief(v)}")
    return arr.astype(float)


def _labels(name: str, values) -> tuple[str, ...]:
    items = (values,) if isinstance(values, str) else tuple(values)
    if not items:
        raise InputError(f"{name}: must not be empty")
    for v in items:
        if not isinstance(v, str):
            raise InputError(f"{name}: expected names, got {brief(v)}")
    if len(set(items)) != len(items):
        raise InputError(f"{name}: names must be distinct, got {brief(list(items))}")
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
    scales: tuple[ScaleAxis, ...]
    # The glove dim: (name, glove) pairs, the bare hand (None) first; () for a grid without one.
    gloves: tuple[tuple[str, Glove | None], ...]
    # The realisation dim: the indices of the random forces' records; empty for a grid without one.
    realisations: np.ndarray
    # (model, direction) -> (column of a case's scale row, coefficient name) of the scales that apply
    _applying: dict[tuple[str, str], list[tuple[int, str]]] = field(init=False, repr=False, compare=False)

    def __init__(
        self,
        models,
        directions,
        frequency,
        amplitude,
        tool_mass,
        forcings=(SINE,),
        scales=(),
        model_labels=None,
        gloves=None,
        realisations=(),
    ):
        object.__setattr__(self, "models", _labels("models", models))
        object.__setattr__(self, "directions", _labels("directions", directions))
        object.__setattr__(self, "frequency", axis_values("frequency", frequency))
        object.__setattr__(self, "amplitude", axis_values("amplitude", amplitude, allow_zero=True))
        object.__setattr__(self, "tool_mass", axis_values("tool_mass", tool_mass))
        forcings = tuple(forcings)
        _labels("forcing", [f.name for f in forcings])
        object.__setattr__(self, "forcings", forcings)
        labels = dict(model_labels or {})
        object.__setattr__(self, "model_labels", tuple((m, str(labels[m])) for m in self.models if m in labels))
        scales = tuple(scales)
        if scales:
            _labels("scale dims", [a.dim for a in scales])
        object.__setattr__(self, "scales", scales)
        # ``gloves``: None (no glove dim), a mapping of names to gloves (the bare hand is put first),
        # or the (name, glove) pairs of a grid's dim.
        if isinstance(gloves, dict):
            gloves = ((BARE_HAND, None), *gloves.items())
        object.__setattr__(self, "gloves", tuple(gloves or ()))
        object.__setattr__(self, "realisations", np.asarray(realisations, dtype=np.int64).reshape(-1))
        # Per (model, direction): the columns of a case's scale row that apply, and the coefficients they scale.
        applying: dict[tuple[str, str], list[tuple[int, str]]] = {}
        column = 0
        for axis in scales:
            for targets in axis.targets:
                for t in targets:
                    applying.setdefault((t.model, t.direction), []).append((column, t.coefficient))
                column += 1
        object.__setattr__(self, "_applying", {k: sorted(v, key=lambda cv: cv[1]) for k, v in applying.items()})

    @property
    def fixed_dims(self) -> tuple[str, ...]:
        """The dims before the scale dims: :data:`GRID_DIMS`, ``glove`` if the grid has gloves and
        ``realisation`` if it has random forces."""
        return (
            GRID_DIMS + ((GLOVE_DIM,) if self.gloves else ()) + ((REALISATION_DIM,) if self.realisations.size else ())
        )

    @property
    def dims(self) -> tuple[str, ...]:
        """The grid dims: :attr:`fixed_dims`, then the scale dims."""
        return self.fixed_dims + tuple(a.dim for a in self.scales)

    def glove(self, name: str) -> Glove | None:
        """The glove of the name on the glove dim (None: the bare hand, and every case of a grid without gloves)."""
        return dict(self.gloves).get(name)

    @property
    def axes(self) -> dict[str, np.ndarray]:
        """The coordinate values of every grid dim (the forcings by name)."""
        return {
            "model": labels(self.models),
            "direction": labels(self.directions),
            "forcing": labels([f.name for f in self.forcings]),
            "frequency": self.frequency,
            "amplitude": self.amplitude,
            "tool_mass": self.tool_mass,
            **({GLOVE_DIM: labels([name for name, _ in self.gloves])} if self.gloves else {}),
            **({REALISATION_DIM: self.realisations} if self.realisations.size else {}),
            **{a.dim: a.coordinate for a in self.scales},
        }

    def region(self, where: dict[str, slice]) -> Grid:
        """The sub-grid of the dims of ``where``, each cut to its slice (a dim not named stays whole).

        >>> Grid(["m"], ["z"], [10.0, 20.0, 30.0], [1.0], [5.0]).region({"frequency": slice(1, 3)}).frequency
        array([20., 30.])
        """
        whole = slice(None)
        scales = tuple(ScaleAxis(a.dim, a.keys, a.factors[where.get(a.dim, whole)], a.targets) for a in self.scales)
        axes = self.axes
        models, directions, frequency, amplitude, tool_mass = (
            axes[d][where.get(d, whole)] for d in ("model", "direction", "frequency", "amplitude", "tool_mass")
        )
        return Grid(
            models,
            directions,
            frequency,
            amplitude,
            tool_mass,
            forcings=self.forcings[where.get("forcing", whole)],
            scales=scales,
            model_labels=dict(self.model_labels),
            gloves=self.gloves[where.get(GLOVE_DIM, whole)],
            realisations=self.realisations[where.get(REALISATION_DIM, whole)],
        )

    @property
    def scale_keys(self) -> tuple[str, ...]:
        """The key of every column of a case's scale row."""
        return tuple(k for a in self.scales for k in a.keys)

    def scaled_dims(self, model: str, direction: str) -> tuple[int, ...]:
        """Positions in :attr:`dims` of the scale dims that change the chain of (model, direction)."""
        out, column = [], 0
        columns = {c for c, _ in self._applying.get((model, direction), ())}
        for n, axis in enumerate(self.scales):
            if columns & set(range(column, column + len(axis.keys))):
                out.append(len(self.fixed_dims) + n)
            column += len(axis.keys)
        return tuple(out)

    def applied_columns(self, model: str, direction: str) -> tuple[tuple[int, str], ...]:
        """(column of a case's scale row, coefficient name) of every scale that applies to the chain of
        (model, direction), by coefficient name."""
        return tuple(self._applying.get((model, direction), ()))

    def case_scales(self, model: str, direction: str, row) -> tuple[tuple[str, float], ...]:
        """(coefficient, factor) pairs that a case's scale ``row`` applies to its chain, by name."""
        return tuple((name, float(row[c])) for c, name in self._applying.get((model, direction), ()))

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a) for a in self.axes.values())

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def cases(self, index=None) -> Cases:
        """Cases of the grid, all of them or those at flat C-order ``index``."""
        flat = np.arange(self.size) if index is None else np.asarray(index, dtype=np.int64)
        sub = np.unravel_index(flat, self.shape)
        axes = self.axes
        axes["forcing"] = np.empty(len(self.forcings), dtype=object)
        axes["forcing"][:] = self.forcings
        fixed = [axes[dim][sub[d]] for d, dim in enumerate(GRID_DIMS)]
        first = len(self.fixed_dims)
        rows = [axis.factors[sub[first + n]] for n, axis in enumerate(self.scales)]
        scales = np.hstack(rows) if rows else np.empty((len(flat), 0))
        if self.gloves:
            gloves = axes[GLOVE_DIM][sub[len(GRID_DIMS)]]
        else:
            gloves = np.full(len(flat), BARE_HAND, dtype=object)
        if self.realisations.size:
            # Each case's record: its waveform's realisation, one object per (waveform, realisation).
            records = axes[REALISATION_DIM][sub[self.fixed_dims.index(REALISATION_DIM)]]
            made: dict[tuple[int, int], Forcing] = {}
            forcing = np.empty(len(flat), dtype=object)
            for n, (w, r) in enumerate(zip(fixed[2], records.tolist())):
                key = (id(w), r)
                if key not in made:
                    made[key] = w.realisation(r)
                forcing[n] = made[key]
            fixed[2] = forcing
        return Cases(**dict(zip(GRID_DIMS, fixed)), scales=scales, glove=gloves)


@dataclass(frozen=True)
class Cases:
    """One entry per case: model and direction names, the forcing (a :class:`~hte_sweep.engine.forcing.Forcing`),
    frequency [Hz], amplitude [N], tool mass [kg], its row of scale factors (one column per key
    of the grid's scale dims; :meth:`Grid.case_scales` says which apply to the case's chain) and
    the name of its glove (:meth:`Grid.glove`; ``none``, the bare hand, in a grid without gloves)."""

    model: np.ndarray
    direction: np.ndarray
    forcing: np.ndarray
    frequency: np.ndarray
    amplitude: np.ndarray
    tool_mass: np.ndarray
    scales: np.ndarray  # (cases, keys)
    glove: np.ndarray

    def __len__(self) -> int:
        return len(self.frequency)

    def take(self, index) -> Cases:
        return Cases(
            **{d: np.asarray(getattr(self, d))[index] for d in GRID_DIMS},
            scales=self.scales[index],
            glove=np.asarray(self.glove)[index],
        )
