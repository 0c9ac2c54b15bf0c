"""Comparison of models from a results dataset: D_K, sums, grid points, missing cases.

Everything here takes the dataset of :mod:`hte_sweep.results.dataset`, in memory
(from ``simulate``) or lazily from a store (``xr.open_zarr``). Results stay
dask arrays until the caller computes them, so a large store is never loaded
whole; only :func:`cases_with_status` reads a full variable, ``status``, at
one byte per case.

>>> import hte_sweep
>>> ds = hte_sweep.simulate(integrator="harmonic")
>>> d = dk(ds)
>>> round(float(d.sel(direction="total", kind="all")), 2)
146.85
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import xarray as xr

from hte_sweep.engine.names import with_labels
from hte_sweep.errors import InputError, hint
from hte_sweep.results.dataset import COORD_ATTRS
from hte_sweep.results.variables import STATUS_BRIEF, STATUS_CODES, STATUS_NOT_COMPUTED, STATUS_OK
from hte_sweep.study.cases import GRID_DIMS, NUMERIC_DIMS, REALISATION_DIM, SAMPLE_DIM, grid_dims_of, on_grid_dims
from hte_sweep.study.gloves import BARE_HAND, GLOVE_DIM
from hte_sweep.study.models import DEFAULT_DENOMINATOR, DEFAULT_NUMERATOR

# A grid point's value: a number, or a name for a categorical point dim (a glove's).
Coordinate = float | str
ALL_KINDS = "all"
TOTAL_DIRECTION = "total"
# kind "all" is Dobry's energy input, E_INE + E_DIS + E_ELA; the variable input_energy is another
# quantity, the integral of |F v_tool|. Reports and figures name them so that they cannot be confused.
SUM_OF_KINDS = "energy input (sum of the three kinds)"
SUM_OF_KINDS_SHORT = "sum of kinds"
INPUT_ENERGY_TEXT = "integral of |F v| dt"
# The article's grid point (30 Hz, 200 N, 5 kg): the figures' default where --at leaves a dim open.
ARTICLE_POINT = {"frequency": 30.0, "amplitude": 200.0, "tool_mass": 5.0}

# A value typed with three significant digits is within 0.5 % of the
# coordinate it means (31.6 for 31.6227...), so that is the match tolerance.
RELATIVE_TOLERANCE = 5e-3
ABSOLUTE_TOLERANCE = 1e-12

UNITS = {dim: COORD_ATTRS[dim]["units"] for dim in NUMERIC_DIMS}


def units(dim: str) -> str:
    """The units of a numeric grid dim ("" for a scale factor)."""
    return UNITS.get(dim, "")


@on_grid_dims
def point_dims(ds) -> tuple[str, ...]:
    """The dims of a grid point: frequency, amplitude, tool_mass, the ``glove`` dim and the scale dims
    of ``ds`` (a sensitivity study's samples are not grid points)."""
    return NUMERIC_DIMS + tuple(d for d in grid_dims_of(ds)[len(GRID_DIMS) :] if d != SAMPLE_DIM)


@on_grid_dims
def energy_with_sums(ds: xr.Dataset) -> xr.DataArray:
    """``ds.energy`` [J] with ``kind`` extended by "all" and ``direction`` by "total".

    kind="all" is E_INE + E_DIS + E_ELA, the energy input of a direction;
    direction="total" is the sum over the dataset's directions (x + y + z in
    a full study). Energies of cases whose status is not ok are NaN, and a
    sum is NaN when any of its terms is, never a partial sum.

    >>> import hte_sweep
    >>> ds = hte_sweep.simulate(models="iso10068_2012_model1", integrator="harmonic")
    >>> e = energy_with_sums(ds)
    >>> e.kind.values.tolist(), e.direction.values.tolist()
    (['inertia', 'dissipation', 'elasticity', 'all'], ['x', 'y', 'z', 'total'])
    >>> round(float(e.sel(direction="total", kind="all")), 1)
    21363.8
    """
    energy = ds["energy"]
    if "status" in ds:
        # Masking by status keeps a case that a run has not finished writing out of every sum.
        energy = energy.where(ds["status"] == STATUS_OK)
    by_kind = xr.concat([energy, energy.sum("kind", skipna=False).expand_dims(kind=[ALL_KINDS])], dim="kind")
    by_direction = xr.concat(
        [by_kind, by_kind.sum("direction", skipna=False).expand_dims(direction=[TOTAL_DIRECTION])], dim="direction"
    )
    by_direction = with_labels(by_direction.transpose(*energy.dims))
    by_direction.name = "energy"
    by_direction.attrs = {
        "units": "J",
        "long_name": "energy per kind and direction",
        "description": "kind 'all' is the energy input, the sum of the three kinds (not input_energy, the "
        "integral of |F v|); direction 'total' is the sum over the directions",
    }
    return by_direction


@on_grid_dims
def dk(ds: xr.Dataset, numerator: str = DEFAULT_NUMERATOR, denominator: str = DEFAULT_DENOMINATOR) -> xr.DataArray:
    """D_K = E(numerator) / E(denominator) * 100 [%], lazily on a dask-backed dataset.

    The result has the dataset's dims without ``model``: direction,
    forcing, frequency, amplitude, tool_mass, kind. Besides the three kinds per
    direction it holds, as in :func:`energy_with_sums`:

    - ``kind="all"``: D_K of the energy input of a direction;
    - ``direction="total"``: D_K of the sums over directions, so
      ``sel(direction="total", kind="all")`` is the D_K of the total energy input.

    D_K is NaN where either case is not computed or failed, and where the
    denominator's energy is zero (e.g. amplitude 0). Under random forces it is
    the ratio of the ensemble means over the ``realisation`` dim (NaN where
    a realisation is missing or failed).

    >>> import hte_sweep
    >>> ds = hte_sweep.simulate(directions="z", integrator="harmonic")
    >>> d = dk(ds)
    >>> d.dims, d.direction.values.tolist()  # the scalar arguments are scalar coordinates
    (('direction', 'kind'), ['z', 'total'])
    >>> [round(v, 2) for v in d.sel(direction="z").values.tolist()]
    [97.81, 148.64, 401.89, 184.94]
    """
    models = [str(m) for m in ds.indexes["model"]]
    for key, name in (("numerator", numerator), ("denominator", denominator)):
        if name not in models:
            raise InputError(
                f"{key}: model {name!r} is not in the dataset" + hint(name, models, f"models: {', '.join(models)}")
            )
    energy = energy_with_sums(ds)
    if REALISATION_DIM in energy.dims:
        energy = energy.mean(REALISATION_DIM, skipna=False)
    upper = energy.sel(model=numerator, drop=True)
    lower = energy.sel(model=denominator, drop=True)
    # Masking zero denominators gives NaN without a divide-by-zero warning at compute time.
    ratio = 100.0 * upper / lower.where(lower != 0)
    ratio.name = "dk"
    ratio.attrs = {
        "units": "%",
        "long_name": f"D_K of {numerator} over {denominator}",
        "description": f"D_K = E({numerator}) / E({denominator}) * 100",
        "numerator": numerator,
        "denominator": denominator,
    }
    return ratio


@on_grid_dims
def model_pairs(ds: xr.Dataset) -> list[tuple[str, str]]:
    """Every pair of the dataset's models as (numerator, denominator).

    The numerator is the name that sorts later, so the ISO 10068:2012 pair
    gives model 2 over model 1 as in the article, whatever the store's order.

    >>> import hte_sweep
    >>> model_pairs(hte_sweep.simulate(directions="z", integrator="harmonic"))
    [('iso10068_2012_model2', 'iso10068_2012_model1')]
    """
    names = sorted(str(m) for m in ds.indexes["model"])
    return [(names[j], names[i]) for i in range(len(names)) for j in range(i + 1, len(names))]


@on_grid_dims
def model_labels(ds: xr.Dataset, models=None) -> dict[str, str]:
    """Human-readable names of the dataset's models, for figures and reports.

    From the dataset's ``model_labels`` attribute (written since the models had labels), else the
    built-in models' labels, else the model's name; of the dataset's ``model`` index, or of ``models``
    (a dataset of sensitivity indices names its models in a coordinate of its outputs).

    >>> import hte_sweep
    >>> model_labels(hte_sweep.simulate(directions="z", integrator="harmonic"))
    {'iso10068_2012_model1': 'ISO 10068:2012 model 1', 'iso10068_2012_model2': 'ISO 10068:2012 model 2'}
    """
    from hte_sweep.study.models import builtin_library

    try:
        recorded = json.loads(ds.attrs.get("model_labels") or "{}")
    except (TypeError, ValueError):
        recorded = {}
    builtin = builtin_library()
    labels = {}
    for model in (str(m) for m in (ds.indexes["model"] if models is None else models)):
        label = recorded.get(model) if isinstance(recorded, dict) else None
        labels[model] = str(label) if label else (builtin.label(model) if model in builtin.models else model)
    return labels


def format_values(values, units: str = "", limit: int = 8) -> str:
    """Coordinate values for a message, shortened when there are many.

    >>> format_values([10.0, 30.0, 100.0], "Hz")
    '10, 30, 100 Hz'
    >>> format_values(range(1, 21), "N")
    '1, 2, 3, 4, 5, 6, ..., 19, 20 N (20 values)'
    """
    values = list(values)
    text = [v if isinstance(v, str) else f"{float(v):g}" for v in values]
    if len(text) > limit:
        text = text[: limit - 2] + ["..."] + text[-2:]
        suffix = f" ({len(values)} values)"
    else:
        suffix = ""
    return ", ".join(text) + (f" {units}" if units else "") + suffix


def point_label(point: dict[str, Coordinate]) -> str:
    """A grid point for a message.

    >>> point_label({"frequency": 30.0, "amplitude": 200.0, "scale_k2": 1.3})
    'frequency = 30 Hz, amplitude = 200 N, scale_k2 = 1.3'
    """
    return ", ".join(f"{dim} = {_text(value)} {units(dim)}".rstrip() for dim, value in point.items())


def _text(value) -> str:
    """A coordinate value as typed: a name (a glove's) as is, a number with %g."""
    return value if isinstance(value, str) else f"{value:g}"


@on_grid_dims
def match_coordinate(ds: xr.Dataset, dim: str, value: Coordinate) -> Coordinate:
    """The coordinate of ``dim`` nearest to ``value``, if within 0.5 %; else ValueError.

    >>> import hte_sweep
    >>> ds = hte_sweep.simulate(directions="z", frequency=[10.0, 31.6227766], integrator="harmonic")
    >>> match_coordinate(ds, "frequency", 31.6)
    31.6227766
    >>> match_coordinate(ds, "frequency", 20)
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: frequency=20: no such grid value (within 0.5 %); available: 10, 31.6228 Hz
    """
    if dim == GLOVE_DIM:  # names, matched exactly
        names = [str(name) for name in ds.indexes[dim]]
        if str(value) not in names:
            raise InputError(
                f"{dim}={value}: no such glove" + hint(str(value), names, f"available: {', '.join(names)}")
            )
        return str(value)
    if dim == REALISATION_DIM:  # record numbers, matched exactly
        records = [int(r) for r in ds.indexes[dim]]
        number = float(value)
        if not number.is_integer() or int(number) not in records:
            raise InputError(f"{dim}={value}: no such realisation; available: {format_values(records)}")
        return int(number)
    value = float(value)
    coords = ds.indexes[dim].to_numpy(dtype=float)
    nearest = int(np.argmin(np.abs(coords - value)))
    tolerance = RELATIVE_TOLERANCE * max(abs(value), abs(coords[nearest])) + ABSOLUTE_TOLERANCE
    if abs(coords[nearest] - value) > tolerance:
        raise InputError(
            f"{dim}={value:g}: no such grid value (within {RELATIVE_TOLERANCE * 100:g} %); "
            f"available: {format_values(coords, units(dim))}"
        )
    return float(coords[nearest])


@on_grid_dims
def match_point(ds: xr.Dataset, dims=None, **at: Coordinate) -> dict[str, Coordinate]:
    """Exact coordinates of the values ``at`` along ``dims`` (default :func:`point_dims`), each matched
    by :func:`match_coordinate`.

    >>> import hte_sweep
    >>> ds = hte_sweep.simulate(directions="z", integrator="harmonic")
    >>> match_point(ds, amplitude=200.4)
    {'amplitude': 200.0}
    >>> match_point(ds, mass=5)
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: mass: not a grid dimension here; did you mean 'tool_mass'? (use frequency, amplitude, tool_mass)
    """
    dims = point_dims(ds) if dims is None else dims
    for key in at:
        if key not in dims:
            raise InputError(f"{key}: not a grid dimension here" + hint(key, dims, f"use {', '.join(dims)}"))
    return {key: match_coordinate(ds, key, value) for key, value in at.items()}


@on_grid_dims
def grid_point(ds: xr.Dataset, dims=None, **at: Coordinate) -> dict[str, Coordinate]:
    """Exact coordinates of one grid point along ``dims`` (default :func:`point_dims`: frequency,
    amplitude, tool_mass and any scale dims), from values ``at`` and defaults.

    A dim not in ``at`` defaults to its only value; if it has several, a
    ValueError lists them. Values are matched by :func:`match_coordinate`.
    The ``realisation`` dim of random forces is no grid point: it stays out
    of the point unless ``at`` names a realisation.

    >>> import hte_sweep
    >>> ds = hte_sweep.simulate(directions="z", frequency=[10.0, 30.0], integrator="harmonic")
    >>> grid_point(ds, frequency=30)
    {'frequency': 30.0, 'amplitude': 200.0, 'tool_mass': 5.0}
    >>> grid_point(ds)
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: several grid points; choose frequency from 10, 30 Hz (e.g. frequency=10)
    """
    dims = point_dims(ds) if dims is None else dims
    matched = match_point(ds, dims, **at)
    point, open_dims = {}, []
    for dim in dims:
        if dim in matched:
            point[dim] = matched[dim]
        elif dim == REALISATION_DIM:
            continue
        elif ds.sizes[dim] == 1:
            point[dim] = _coordinate(ds.indexes[dim][0])
        else:
            open_dims.append(dim)
    if open_dims:
        choices = " and ".join(f"{d} from {format_values(ds.indexes[d], units(d))}" for d in open_dims)
        example = " ".join(f"{d}={_text(_coordinate(ds.indexes[d][0]))}" for d in open_dims)
        raise InputError(f"several grid points; choose {choices} (e.g. {example})")
    return point


def _coordinate(value):
    """A coordinate as a point holds it: a glove's name as str, a number as float."""
    return value if isinstance(value, str) else float(value)


@on_grid_dims
def default_point(ds: xr.Dataset, **at: Coordinate) -> tuple[dict[str, Coordinate], list[str]]:
    """One grid point: the values ``at`` (matched as in :func:`match_coordinate`), and for every other
    numeric dim the grid value nearest the article's (:data:`ARTICLE_POINT`; for the amplitude, the
    nearest nonzero one if there is one; for a coefficient scale, the one nearest 1), and the bare
    hand for a ``glove`` dim (its first glove if it has no bare hand). Returns (point, the dims that were defaulted).

    >>> import hte_sweep
    >>> ds = hte_sweep.simulate(directions="z", frequency=[10.0, 31.5, 100.0], tool_mass=[2.0, 4.0],
    ...                         integrator="harmonic")
    >>> default_point(ds, tool_mass=2)
    ({'frequency': 31.5, 'amplitude': 200.0, 'tool_mass': 2.0}, ['frequency'])
    """
    matched = match_point(ds, point_dims(ds), **at)
    point: dict[str, Coordinate] = {}
    defaulted: list[str] = []
    for dim in point_dims(ds):
        if dim in matched:
            point[dim] = matched[dim]
            continue
        if dim == REALISATION_DIM:  # the ensemble, unless a realisation is named
            continue
        if dim == GLOVE_DIM:  # the bare hand, or the first glove of a selection without it
            gloves = [str(g) for g in ds.indexes[dim]]
            point[dim] = BARE_HAND if BARE_HAND in gloves else gloves[0]
            if len(gloves) > 1:
                defaulted.append(dim)
            continue
        coords = ds.indexes[dim].to_numpy(dtype=float)
        if dim == "amplitude" and np.any(coords > 0):
            coords = coords[coords > 0]  # D_K is undefined at zero force
        with np.errstate(divide="ignore"):  # amplitudes all 0: any is as near as the others
            # A scale factor defaults to the one nearest 1, the model's own coefficient.
            distance = np.abs(np.log(coords / ARTICLE_POINT.get(dim, 1.0)))
        point[dim] = float(coords[int(np.argmin(distance))])
        if ds.sizes[dim] > 1:
            defaulted.append(dim)
    return point, defaulted


@on_grid_dims
def select_point(ds, **at: float):
    """``ds`` (a Dataset or DataArray) at one (frequency, amplitude, tool_mass and scale factors), as in
    :func:`grid_point`.

    The grid dims become scalar coordinates; nothing is loaded.

    >>> import hte_sweep
    >>> ds = hte_sweep.simulate(directions="z", amplitude=[100.0, 200.0], integrator="harmonic")
    >>> select_point(ds, amplitude=100).energy.dims
    ('model', 'kind')
    """
    return ds.sel(grid_point(ds, **at))


@on_grid_dims
def cases_with_status(ds: xr.Dataset, code: int) -> pd.DataFrame:
    """The cases whose ``status`` is ``code``, one row each, columns = grid dims, in C order.

    >>> import hte_sweep
    >>> ds = hte_sweep.simulate(directions=["y", "z"], integrator="harmonic")
    >>> ds["status"].loc[{"model": "iso10068_2012_model2", "direction": "z"}] = STATUS_NOT_COMPUTED
    >>> cases_with_status(ds, STATUS_NOT_COMPUTED).to_dict("records")
    [{'model': 'iso10068_2012_model2', 'direction': 'z', 'forcing': 'sine', 'frequency': 30.0, 'amplitude': 200.0, 'tool_mass': 5.0}]
    """
    return _cases_where(ds, np.asarray((ds["status"].transpose(*grid_dims_of(ds)) == code).values))


def _cases_where(ds: xr.Dataset, mask: np.ndarray) -> pd.DataFrame:
    """The cases where ``mask`` (grid shape, grid dims order) holds, as :func:`cases_with_status` gives them."""
    dims = grid_dims_of(ds)
    index = np.unravel_index(np.flatnonzero(mask), mask.shape)
    return pd.DataFrame({dim: ds.indexes[dim].to_numpy()[i] for dim, i in zip(dims, index)})


@on_grid_dims
def missing_cases(ds: xr.Dataset) -> pd.DataFrame:
    """Cases not in the store yet (status -1, an interrupted run); see :func:`cases_with_status`."""
    return cases_with_status(ds, STATUS_NOT_COMPUTED)


@on_grid_dims
def describe_cases(ds: xr.Dataset, cases: pd.DataFrame, limit: int = 6) -> str:
    """A compact list of ``cases``: per model and direction, its grid points or "all".

    At most ``limit`` grid points are spelled out; beyond them only counts.

    >>> import hte_sweep
    >>> ds = hte_sweep.simulate(directions=["y", "z"], amplitude=[100.0, 200.0], integrator="harmonic")
    >>> ds["status"].loc[{"model": "iso10068_2012_model2"}] = STATUS_NOT_COMPUTED
    >>> ds["status"].loc[{"model": "iso10068_2012_model1", "direction": "y", "amplitude": 200.0}] = STATUS_NOT_COMPUTED
    >>> describe_cases(ds, missing_cases(ds))
    'iso10068_2012_model1 y at 30 Hz/200 N/5 kg; iso10068_2012_model2 y, z at all 2 grid points'
    """
    point = NUMERIC_DIMS + grid_dims_of(ds)[len(GRID_DIMS) :]
    n_grid = int(np.prod([ds.sizes[d] for d in point]))
    by = ["model", "direction"] + (["forcing"] if ds.sizes.get("forcing", 1) > 1 else [])
    whole: dict = {}
    parts: list = []
    listed = 0
    for key, group in cases.groupby(by, sort=False):
        model, direction = key[0], " ".join(key[1:])
        if len(group) == n_grid:
            whole.setdefault(model, []).append(direction)
            continue
        if listed >= limit:
            parts.append(f"{model} {direction} at {len(group)} grid points")
            continue
        scales = point[len(NUMERIC_DIMS) :]
        points = [
            f"{r['frequency']:g} Hz/{r['amplitude']:g} N/{r['tool_mass']:g} kg"
            + "".join(f"/{d} {_text(r[d])}" for d in scales)
            for _, r in group.iterrows()
        ]
        shown = points[: limit - listed]
        listed += len(shown)
        more = f" and {len(points) - len(shown)} more" if len(points) > len(shown) else ""
        parts.append(f"{model} {direction} at {', '.join(shown)}{more}")
    everywhere = f" at all {n_grid} grid points" if n_grid > 1 else ""
    parts += [f"{model} {', '.join(directions)}{everywhere}" for model, directions in whole.items()]
    return "; ".join(parts)


@on_grid_dims
def status_notes(ds: xr.Dataset) -> list[str]:
    """One line per kind of unusable case (not computed, each failure status): count and compact list.

    >>> import hte_sweep
    >>> ds = hte_sweep.simulate(directions=["y", "z"], integrator="harmonic")
    >>> ds["status"].loc[{"model": "iso10068_2012_model2", "direction": "z"}] = STATUS_NOT_COMPUTED
    >>> status_notes(ds)
    ['1 of 4 cases not computed yet (status -1; an interrupted run?): iso10068_2012_model2 z']
    """
    dims = grid_dims_of(ds)
    n_cases = int(np.prod([ds.sizes[d] for d in dims]))
    status = ds["status"].transpose(*dims).values  # read once, one byte per case
    notes = []
    for code in (STATUS_NOT_COMPUTED, *sorted(c for c in STATUS_CODES if c > STATUS_OK)):
        if code == STATUS_NOT_COMPUTED:
            what = "not computed yet (status -1; an interrupted run?)"
        else:
            what = f"failed with status {code} ({STATUS_BRIEF[code]})"
        cases = _cases_where(ds, status == code)
        if len(cases):
            notes.append(f"{len(cases)} of {n_cases} cases {what}: {describe_cases(ds, cases)}")
    return notes
