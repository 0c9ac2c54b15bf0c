"""Sobol indices of the energies and D_K from the results of a sensitivity study's samples.

Internal: not part of the public API (see :mod:`hte_sweep`).

Only once every sample is computed, :func:`indices` reads the outputs per
sample, in sample order, and analyses them with ``SALib.analyze.sobol``
(the bootstrap of the confidence intervals with ``seed + 1``: ``analyze``
ignores a seed of 0). The section itself is :mod:`hte_sweep.study.sensitivity`.
"""

from __future__ import annotations

import json
import warnings
from importlib.metadata import version

import numpy as np
import xarray as xr

from hte_sweep.analysis.ratios import TOTAL_DIRECTION, dk, energy_with_sums
from hte_sweep.engine.names import labels as text_labels
from hte_sweep.results.dataset import provenance
from hte_sweep.results.variables import STATUS_NOT_COMPUTED, STATUS_OK
from hte_sweep.study.cases import PARAMETER_DIM, SAMPLE_DIM, grid_dims_of
from hte_sweep.study.sensitivity import CONF_LEVEL, NUM_RESAMPLES, QUANTITIES, Sensitivity, check_order

DRIVER_THRESHOLD = 0.05  # a parameter "drives" an output where its total index ST is at least this
SECOND_DIM = "parameter_2"
INDICES = ("S1", "S1_conf", "ST", "ST_conf", "S2", "S2_conf")


def output_label(quantity: str, model: str | None) -> str:
    """``MODEL:QUANTITY`` for a quantity of one model, the quantity alone for D_K."""
    return f"{model}:{quantity}" if model is not None else quantity


def outputs(ds: xr.Dataset, spec: Sensitivity) -> dict[str, tuple[xr.DataArray, str | None, str]]:
    """Every output, lazily: label -> (values with dims direction (with "total" for several), the
    grid dims without model and direction, the sample dim last; the model or pair; the quantity)."""
    several = ds.sizes["direction"] > 1
    dims = ("direction",) + tuple(d for d in grid_dims_of(ds) if d not in ("model", "direction"))

    def with_total(values: xr.DataArray) -> xr.DataArray:
        if not several or TOTAL_DIRECTION in values.indexes["direction"]:
            return values
        total = values.sum("direction", skipna=False).expand_dims(direction=[TOTAL_DIRECTION])
        return xr.concat([values, total], dim="direction")

    found: dict[str, tuple[xr.DataArray, str | None, str]] = {}
    energy = None
    for quantity in spec.outputs:
        per_model = QUANTITIES[quantity][0]
        if per_model:
            if quantity.startswith("energy_"):
                energy = energy_with_sums(ds) if energy is None else energy
                values = energy.sel(kind=quantity[len("energy_") :], drop=True)
                if not several:
                    values = values.sel(direction=[d for d in values.indexes["direction"] if d != TOTAL_DIRECTION])
            elif quantity == "input_energy":
                values = with_total(ds["input_energy"].where(ds["status"] == STATUS_OK))
            else:
                # A measure of the steady state: only a case not computed yet has none.
                values = with_total(ds[quantity].where(ds["status"] != STATUS_NOT_COMPUTED))
            for model in (str(m) for m in ds.indexes["model"]):
                found[output_label(quantity, model)] = (
                    values.sel(model=model, drop=True).transpose(*dims),
                    model,
                    quantity,
                )
        else:
            assert spec.pair is not None, "D_K outputs come with a pair (the config checks it)"
            numerator, denominator = spec.pair
            values = dk(ds, numerator, denominator).sel(kind=quantity[len("dk_") :], drop=True)
            if not several:
                values = values.sel(direction=[d for d in values.indexes["direction"] if d != TOTAL_DIRECTION])
            found[output_label(quantity, None)] = (values.transpose(*dims), f"{numerator}/{denominator}", quantity)
    return found


def indices(ds: xr.Dataset, spec: Sensitivity) -> xr.Dataset:
    """First-order, total and second-order Sobol indices with their confidence intervals, per output
    and grid point, from the sample's results in ``ds`` (a store opened lazily, or ``simulate``'s
    dataset of the same grid).

    The dims are output, direction (and "total" for several), the grid dims without model,
    direction and sample, then ``parameter`` (``parameter_2`` for S2, upper triangle as SALib gives
    it). An output that no parameter changes (the same value in every sample) or that has a
    missing or failed sample gets NaN, with a note in the ``notes`` attribute.
    """
    from SALib.analyze import sobol as sobol_analyze  # the full path: SALib issue #663

    check_order(ds["sample_scale"].values, spec.samples)
    if list(ds.indexes[SAMPLE_DIM]) != list(range(spec.n_rows)):
        raise ValueError("sensitivity: the results are not in sample order; the results cannot be analysed")
    d = spec.n_parameters
    found = outputs(ds, spec)
    notes, labels, models, quantities = [], [], [], []
    per_output: dict[str, list[np.ndarray]] = {name: [] for name in INDICES}
    point_dims: tuple = ()
    point_coords: dict = {}
    for label, (values, model, quantity) in found.items():
        array = values.values  # (direction, grid point dims..., sample), in sample order
        point_dims, point_coords = values.dims[:-1], {dim: values.indexes[dim] for dim in values.dims[:-1]}
        flat = array.reshape(-1, array.shape[-1])
        result = {
            name: np.full((len(flat), d) if not name.startswith("S2") else (len(flat), d, d), np.nan)
            for name in INDICES
        }
        for row, y in enumerate(flat):
            where = _point_text(point_dims, point_coords, np.unravel_index(row, array.shape[:-1]))
            if not np.all(np.isfinite(y)):
                notes.append(
                    f"{label} at {where}: {int(np.sum(~np.isfinite(y)))} of {len(y)} samples missing "
                    "or failed; indices n/a"
                )
                continue
            if np.ptp(y) == 0:
                notes.append(f"{label} at {where}: the same in every sample (no parameter changes it); indices n/a")
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                si = sobol_analyze.analyze(
                    spec.problem(),
                    np.ascontiguousarray(y, dtype=float),
                    calc_second_order=True,
                    num_resamples=NUM_RESAMPLES,
                    conf_level=CONF_LEVEL,
                    seed=spec.seed + 1,
                )
            for name in INDICES:
                result[name][row] = si[name]
        shape = array.shape[:-1]
        for name in INDICES:
            per_output[name].append(result[name].reshape(shape + result[name].shape[1:]))
        labels.append(label)
        models.append(model)
        quantities.append(quantity)
    coords = {
        "output": ("output", text_labels(labels), {"long_name": "output: MODEL:QUANTITY, or D_K"}),
        "output_model": (
            "output",
            text_labels(models),
            {"long_name": "the model of the output, or the pair NUMERATOR/DENOMINATOR of D_K"},
        ),
        "output_quantity": ("output", text_labels(quantities), {"long_name": "quantity"}),
        "output_units": (
            "output",
            text_labels([QUANTITIES[q][1] for q in quantities]),
            {"long_name": "units of the output"},
        ),
        PARAMETER_DIM: (PARAMETER_DIM, text_labels(spec.keys), {"long_name": "parameter (a scale key)"}),
        SECOND_DIM: (
            SECOND_DIM,
            text_labels(spec.keys),
            {"long_name": "second parameter of a second-order index"},
        ),
        "parameter_low": (
            PARAMETER_DIM,
            spec.bounds[:, 0],
            {"units": "1", "long_name": "low bound of the scale factor"},
        ),
        "parameter_high": (
            PARAMETER_DIM,
            spec.bounds[:, 1],
            {"units": "1", "long_name": "high bound of the scale factor"},
        ),
    }
    for dim in point_dims:
        coords[dim] = (dim, np.asarray(point_coords[dim]), dict(ds[dim].attrs) if dim in ds.coords else {})
    base = ("output",) + tuple(point_dims)
    long_names = {
        "S1": "first-order Sobol index",
        "ST": "total Sobol index",
        "S2": "second-order Sobol index of (parameter, parameter_2)",
    }
    data_vars = {}
    for name in INDICES:
        dims = base + ((PARAMETER_DIM, SECOND_DIM) if name.startswith("S2") else (PARAMETER_DIM,))
        meaning = long_names[name.split("_")[0]]
        if name.endswith("_conf"):
            meaning = f"half-width of the {CONF_LEVEL:.0%} confidence interval of the {meaning}"
        data_vars[name] = (dims, np.stack(per_output[name]), {"units": "1", "long_name": meaning})
    attrs = {
        **provenance("hte-sweep Sobol sensitivity indices"),
        "method": "Saltelli sampling (SALib.sample.sobol), Sobol analysis (SALib.analyze.sobol), second order included",
        "samples": spec.samples,
        "n_parameters": d,
        "sample_rows": spec.n_rows,
        "seed": spec.seed,
        "bootstrap_seed": spec.seed + 1,
        "num_resamples": NUM_RESAMPLES,
        "conf_level": CONF_LEVEL,
        "salib_version": version("SALib"),
        "spec_digest": spec.digest(),
        "notes": json.dumps(notes),
    }
    if spec.pair is not None:
        attrs["dk_pair"] = "/".join(spec.pair)
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def _point_text(dims, coords, index) -> str:
    parts = []
    for dim, i in zip(dims, index):
        value = coords[dim][i]
        parts.append(f"{dim} {value:g}" if isinstance(value, (int, float, np.number)) else f"{dim} {value}")
    return ", ".join(parts)


def drivers(values: xr.Dataset, threshold: float = DRIVER_THRESHOLD) -> list[tuple[str, float, float]]:
    """The parameters that drive one output at one grid point (``values`` with dim parameter alone):
    (key, ST, S1) with ST >= ``threshold``, largest first."""
    st, s1 = values["ST"].values, values["S1"].values
    keys = [str(k) for k in values.indexes[PARAMETER_DIM]]
    order = np.argsort(-np.nan_to_num(st, nan=-1.0), kind="stable")
    return [(keys[j], float(st[j]), float(s1[j])) for j in order if np.isfinite(st[j]) and st[j] >= threshold]
