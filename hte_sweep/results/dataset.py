"""The labelled results dataset shared by ``simulate``, the zarr store and analysis.

Internal: not part of the public API (see :mod:`hte_sweep`).

Results of a set of cases arrive as flat arrays with a leading case axis (in
the grid's C order); :func:`to_dataset` labels them, :func:`template` gives
the same dataset filled with "not computed" values for laying out a store.
Both follow the registry of :mod:`hte_sweep.results.variables`.
"""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime
from typing import Any

import numpy as np
import xarray as xr

from hte_sweep.engine.names import labels
from hte_sweep.results.variables import KINDS, STATUS_CODES, VARIABLES, extra_sizes
from hte_sweep.study.cases import PARAMETER_DIM, SAMPLE_DIM, Grid, ScaleAxis
from hte_sweep.study.gloves import GLOVE_DIM
from hte_sweep.study.models import COEFFICIENT_UNITS

COORD_ATTRS = {
    "model": {"long_name": "human-tool model"},
    "direction": {"long_name": "direction of vibration"},
    "forcing": {
        "long_name": "forcing waveform",
        "description": "each waveform's components are in the dataset attribute forcing_components",
    },
    "frequency": {"units": "Hz", "long_name": "forcing frequency"},
    "amplitude": {"units": "N", "long_name": "force amplitude F0"},
    "tool_mass": {"units": "kg", "long_name": "tool mass"},
    "glove": {
        "long_name": "glove between handle and hand",
        "description": "none: the bare hand; a glove's coefficients are glove_stiffness, glove_damping, "
        "glove_mass and glove_contact",
    },
    "realisation": {
        "long_name": "realisation of the random forces",
        "description": "record j of every random waveform, drawn from its seed and j alone; "
        "hte_sweep.ensemble() gives means and confidence intervals over this dim",
    },
    "kind": {"long_name": "kind of energy"},
    "point": {"long_name": "point of reduction"},
}


def _coords(grid: Grid, n_point: int) -> dict:
    # Labels as variable-length strings: zarr 3 stores those without the
    # warning it gives for fixed-length ones, which its specification lacks.
    values = dict(grid.axes)
    values["model"] = labels(grid.models)
    values["direction"] = labels(grid.directions)
    values["kind"] = labels(KINDS)
    values["point"] = np.arange(1, n_point + 1)
    attrs = {**COORD_ATTRS, **{a.dim: scale_attrs(a) for a in grid.scales}}
    coords = {d: (d, v, attrs[d]) for d, v in values.items()}
    for axis in grid.scales:
        if axis.dim == SAMPLE_DIM:
            coords.update(sample_coords(axis))
    if grid.gloves:
        coords.update(glove_coords(grid))
    return coords


def glove_coords(grid: Grid) -> dict:
    """The coefficients of the gloves along the glove dim (the bare hand: a rigid contact, stiffness
    infinite, no damper, no mass)."""
    gloves = [g for _, g in grid.gloves]
    return {
        "glove_stiffness": (GLOVE_DIM, [math.inf if g is None else g.stiffness for g in gloves], {"units": "N/m"}),
        "glove_damping": (GLOVE_DIM, [0.0 if g is None else g.damping for g in gloves], {"units": "N s/m"}),
        "glove_mass": (GLOVE_DIM, [0.0 if g is None else g.mass for g in gloves], {"units": "kg"}),
        "glove_contact": (
            GLOVE_DIM,
            labels(["none" if g is None else g.contact for g in gloves]),
            {"long_name": "contact of the glove: single, or split between palm and fingers"},
        ),
    }


def _targets_text(targets) -> str:
    return ", ".join(t.label() for t in targets)


def _unscaled(targets) -> tuple[float, str] | None:
    """(value, units) of the coefficients ``targets`` where they are one value, else None."""
    values = {t.value for t in targets}
    return (targets[0].value, COEFFICIENT_UNITS[targets[0].kind]) if len(values) == 1 else None


def scale_attrs(axis: ScaleAxis) -> dict:
    """The attributes of a scale dim's coordinate: what it scales and, where that is one value, the
    unscaled value."""
    if axis.dim == SAMPLE_DIM:
        return {
            "long_name": "sample of the sensitivity study",
            "description": "the scale factors of sample s are sample_scale[s, :], one per parameter",
        }
    (key,), (targets,) = axis.keys, axis.targets
    attrs: dict[str, Any] = {
        "units": "1",
        "long_name": f"scale factor of {key}",
        "key": key,
        "coefficients": _targets_text(targets),
        "description": "1.0 is the model's own value; the factor multiplies every coefficient listed",
    }
    unscaled = _unscaled(targets)
    if unscaled is not None:
        attrs["unscaled_value"], attrs["unscaled_units"] = unscaled
    return attrs


def sample_coords(axis: ScaleAxis) -> dict:
    """The coordinates of a sample dim: ``parameter`` (the keys), the sample matrix ``sample_scale``
    (sample, parameter), and per parameter the coefficients it scales and their unscaled value (NaN
    where they differ)."""
    unscaled = [_unscaled(t) for t in axis.targets]
    return {
        PARAMETER_DIM: (
            PARAMETER_DIM,
            labels(axis.keys),
            {"long_name": "parameter of the sensitivity study (a scale key)"},
        ),
        "sample_scale": (
            (SAMPLE_DIM, PARAMETER_DIM),
            axis.factors,
            {
                "units": "1",
                "long_name": "scale factor of each parameter in each sample",
                "description": "rows in the order of SALib.sample.sobol.sample; "
                "SALib.analyze.sobol.analyze needs the results in this order",
            },
        ),
        "parameter_coefficients": (
            PARAMETER_DIM,
            labels([_targets_text(t) for t in axis.targets]),
            {"long_name": "the coefficients that the parameter scales"},
        ),
        "parameter_unscaled_value": (
            PARAMETER_DIM,
            np.array([u[0] if u else np.nan for u in unscaled]),
            {"long_name": "unscaled value of the coefficients (NaN where they differ)"},
        ),
    }


def forcing_components(grid: Grid) -> str:
    """Every waveform's definition, as JSON: ``{name: {"components": [{ratio|hz, amplitude, phase}]}}``
    (phase in degrees)."""
    return json.dumps({f.name: f.definition() for f in grid.forcings})


CONVENTIONS = "CF-1.10"


def provenance(title: str, **extra) -> dict:
    """The attributes of every dataset the package returns or writes: CF ``Conventions``, its
    ``title``, the package version and the time it was made; ``extra`` adds more.

    >>> sorted(provenance("hte-sweep driving-point mechanical impedance"))
    ['Conventions', 'created', 'hte_sweep_version', 'title']
    """
    from hte_sweep import __version__

    return {
        "Conventions": CONVENTIONS,
        "title": title,
        "hte_sweep_version": __version__,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        **extra,
    }


def dataset_attrs(integrator: str, duration: float, grid: Grid, **extra) -> dict:
    """The dataset's attributes: CF ``Conventions``, the run, the waveforms (JSON), the models'
    labels (JSON, ``model_labels``), the version and the status codes; ``extra`` adds more."""
    attrs = provenance(
        "hte-sweep energy flow results",
        integrator=integrator,
        duration=float(duration),
        duration_units="s",
        forcing_components=forcing_components(grid),
        model_labels=json.dumps(dict(grid.model_labels)),
        status_codes="; ".join(f"{k}: {v}" for k, v in STATUS_CODES.items()),
    )
    attrs.update(extra)
    return attrs


def to_dataset(grid: Grid, results: dict[str, np.ndarray], attrs: dict) -> xr.Dataset:
    """Label flat per-case ``results`` (leading axis = cases of ``grid`` in C order)."""
    n_point = results["energy_point"].shape[-1]
    data_vars = {}
    for name, var in VARIABLES.items():
        arr: np.ndarray = np.asarray(results[name], dtype=var.dtype)
        data_vars[name] = (grid.dims + var.dims, arr.reshape(grid.shape + arr.shape[1:]), var.attrs())
    return xr.Dataset(data_vars, coords=_coords(grid, n_point), attrs=attrs)


def template(grid: Grid, n_point: int, attrs: dict, chunks: dict | None = None) -> xr.Dataset:
    """The dataset of ``grid`` with every case "not computed", dask-backed when ``chunks`` is given."""
    import dask.array as da

    sizes = extra_sizes(n_point)
    data_vars = {}
    for name, var in VARIABLES.items():
        dims = grid.dims + var.dims
        shape = grid.shape + tuple(sizes[d] for d in var.dims)
        if chunks is None:
            arr: np.ndarray = np.full(shape, var.fill_value, dtype=var.dtype)
        else:
            arr = da.full(
                shape, var.fill_value, dtype=var.dtype, chunks=tuple(chunks.get(d, s) for d, s in zip(dims, shape))
            )
        data_vars[name] = (dims, arr, var.attrs())
    return xr.Dataset(data_vars, coords=_coords(grid, n_point), attrs=attrs)
