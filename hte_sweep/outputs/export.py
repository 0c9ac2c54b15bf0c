"""A results dataset as a tidy CSV or Parquet table, or a NetCDF file.

Internal: not part of the public API (see :mod:`hte_sweep`); the command `hte-sweep export` writes with it.

:func:`tidy_columns` names the columns of the CSV table: one row per case,
the grid dims (with each model's human-readable label; a scale dim
``scale_<key>`` as its factor; ``sample`` as its number and the factor of
every parameter, ``scale_<parameter>``), then every result
variable of the registry (:mod:`hte_sweep.results.variables`), a column per kind for
``energy`` and per kind and point for ``energy_point``, each name ending in
its units (``energy_inertia_J``, ``weighted_acceleration_m_per_s2``), then
the energy input ``energy_input_J`` (the sum of the three kinds) and, with
the default denominator model among several, D_K of the row's model over it
at the row's grid point per kind and for the energy input (``dk_inertia_percent``
.. ``dk_input_percent``; 100 on the denominator's rows). A
value that is not there (a case not computed yet, a point a model does not
have) is an empty cell. :func:`write_csv` and :func:`write_parquet` (the same
table, typed, with pyarrow) write it a block of cases at a time, so a store
larger than memory exports too.

:func:`write_netcdf` writes the whole dataset with xarray's ``to_netcdf``,
with the first engine installed of netCDF4, h5netcdf (both NETCDF4) and
scipy (NETCDF3, 64-bit offsets; a dependency of hte-sweep, so always
there): labels become character arrays there, the point coordinate int32,
and ``status`` keeps its int8 codes with their CF ``flag_values``.

>>> import hte_sweep
>>> ds = hte_sweep.simulate(directions="z", integrator="harmonic")
>>> tidy_columns(ds)[:8]
['model', 'model_label', 'direction', 'forcing', 'frequency_Hz', 'amplitude_N', 'tool_mass_kg', 'energy_inertia_J']
>>> frame = tidy_frame(ds)
>>> frame.shape
(2, 35)
>>> float(round(frame.loc[1, "dk_input_percent"], 2))
184.94
>>> float(round(frame.loc[1, "energy_elasticity_J"], 2))
8906.23
"""

from __future__ import annotations

import csv
import importlib.util
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from hte_sweep.analysis.ratios import ALL_KINDS, energy_with_sums, model_labels
from hte_sweep.engine.names import is_text
from hte_sweep.errors import InputError
from hte_sweep.results.dataset import COORD_ATTRS
from hte_sweep.results.variables import KINDS, VARIABLES
from hte_sweep.study.cases import GRID_DIMS, NUMERIC_DIMS, SAMPLE_DIM, grid_dims_of, on_grid_dims, scale_dim
from hte_sweep.study.models import DEFAULT_DENOMINATOR
from hte_sweep.study.paths import written_whole

FORMATS = ("csv", "parquet", "netcdf")
SUFFIXES = {"csv": ".csv", "parquet": ".parquet", "netcdf": ".nc"}
DK_COLUMNS = {**{kind: f"dk_{kind}_percent" for kind in KINDS}, ALL_KINDS: "dk_input_percent"}
# (engine, module, format), in order of preference
NETCDF_ENGINES = (
    ("netcdf4", "netCDF4", "NETCDF4"),
    ("h5netcdf", "h5netcdf", "NETCDF4"),
    ("scipy", "scipy", "NETCDF3_64BIT"),
)
CELLS_PER_BLOCK = 2_000_000  # values read at once by write_csv


def units_suffix(units: str) -> str:
    """The units as the end of a column name.

    >>> units_suffix("m/s^2"), units_suffix("J"), units_suffix("1")
    ('_m_per_s2', '_J', '')
    """
    if units in ("", "1"):
        return ""
    return "_" + units.replace("/", "_per_").replace("^", "").replace(" ", "_")


def _value_columns(ds: xr.Dataset) -> list[tuple[str, str, dict]]:
    """(column, variable, selection) of every result value of a case, in the registry's order."""
    columns: list[tuple[str, str, dict]] = []
    for name, var in VARIABLES.items():
        if name not in ds.data_vars:
            continue
        suffix = units_suffix(var.units)
        if var.dims == ():
            columns.append((f"{name}{suffix}", name, {}))
        elif var.dims == ("kind",):
            columns += [(f"{name}_{k}{suffix}", name, {"kind": k}) for k in ds.indexes["kind"]]
        elif var.dims == ("kind", "point"):
            columns += [
                (f"{name}_{k}_{int(p)}{suffix}", name, {"kind": k, "point": p})
                for k in ds.indexes["kind"]
                for p in ds.indexes["point"]
            ]
        else:  # a registered variable of other dims: one column per combination
            for index in np.ndindex(*(ds.sizes[d] for d in var.dims)):
                where = {d: ds.indexes[d][i] for d, i in zip(var.dims, index)}
                columns.append(("_".join([name, *map(str, where.values())]) + suffix, name, where))
    return columns


def _scale_columns(ds: xr.Dataset) -> list[str]:
    """The columns of the scale dims: each ``scale_*`` dim; for ``sample``, the sample number and the
    scale factor of every parameter (``scale_`` and its key, as a ``parameters`` dim is named)."""
    columns = []
    for dim in grid_dims_of(ds)[len(GRID_DIMS) :]:
        columns.append(dim)
        if dim == SAMPLE_DIM:
            columns += [scale_dim(str(p)) for p in ds.indexes["parameter"]]
    return columns


def _has_dk(ds: xr.Dataset) -> bool:
    models = [str(m) for m in ds.indexes["model"]]
    return len(models) > 1 and DEFAULT_DENOMINATOR in models


@on_grid_dims
def tidy_columns(ds: xr.Dataset) -> list[str]:
    """The CSV table's column names (see the module docstring)."""
    grid = ["model", "model_label", "direction", "forcing"]
    grid += [f"{d}{units_suffix(COORD_ATTRS[d]['units'])}" for d in NUMERIC_DIMS]
    derived = ["energy_input_J"] + (list(DK_COLUMNS.values()) if _has_dk(ds) else [])
    return grid + _scale_columns(ds) + [column for column, _, _ in _value_columns(ds)] + derived


@on_grid_dims
def tidy_frame(ds: xr.Dataset, whole: xr.Dataset | None = None) -> pd.DataFrame:
    """The CSV table of ``ds`` (all of it, in memory) as a DataFrame, one row per case in C order;
    ``ds`` may be a block of ``whole``, whose denominator model gives the D_K columns."""
    whole = ds if whole is None else whole
    with_dk = _has_dk(whole)
    reference = None
    if with_dk:
        at = {d: ds.indexes[d] for d in grid_dims_of(ds) if d != "model"}
        reference = energy_with_sums(whole[["energy", "status"]].sel(at).sel(model=DEFAULT_DENOMINATOR)).compute()
    ds = ds.compute()
    labels = model_labels(ds)
    dims = grid_dims_of(ds)
    flat = {}
    grid_values = np.meshgrid(*(ds.indexes[d].to_numpy() for d in dims), indexing="ij")
    for dim, values in zip(dims, grid_values):
        flat[dim] = values.ravel()
    frame = {
        "model": flat["model"].astype(str),
        "model_label": [labels[str(m)] for m in flat["model"]],
        "direction": flat["direction"].astype(str),
        "forcing": flat["forcing"].astype(str),
    }
    for dim in NUMERIC_DIMS:
        frame[f"{dim}{units_suffix(COORD_ATTRS[dim]['units'])}"] = flat[dim].astype(float)
    for dim in dims[len(GRID_DIMS) :]:
        frame[dim] = flat[dim]
        if dim == SAMPLE_DIM:
            factors = ds["sample_scale"].sel(sample=flat[dim]).values
            for q, parameter in enumerate(ds.indexes["parameter"]):
                frame[scale_dim(str(parameter))] = factors[:, q]
    for column, name, where in _value_columns(ds):
        frame[column] = ds[name].sel(where).transpose(*dims).values.ravel()
    directions = list(ds.indexes["direction"])
    energy = energy_with_sums(ds).sel(direction=directions)  # NaN unless the case is ok
    frame["energy_input_J"] = energy.sel(kind=ALL_KINDS).transpose(*dims).values.ravel()
    if reference is not None:
        lower = reference.sel(direction=directions)
        ratio = 100.0 * energy / lower.where(lower != 0)
        for kind, column in DK_COLUMNS.items():
            frame[column] = ratio.sel(kind=kind).transpose(*dims).values.ravel()
    return pd.DataFrame(frame, columns=tidy_columns(whole))


def _blocks(ds: xr.Dataset):
    """Selections of ``ds`` along its leading grid dims, each of at most about CELLS_PER_BLOCK values."""
    per_case = sum(int(np.prod([ds.sizes[d] for d in VARIABLES[n].dims])) for n in VARIABLES if n in ds)
    selections: list[dict] = [{}]
    dims = grid_dims_of(ds)
    for dim in dims:
        size = int(np.prod([ds.sizes[d] for d in dims[dims.index(dim) :]])) * per_case
        if size <= CELLS_PER_BLOCK:
            break
        selections = [{**s, dim: [value]} for s in selections for value in ds.indexes[dim]]
    return selections


@on_grid_dims
def write_csv(ds: xr.Dataset, path) -> Path:
    """The tidy table of ``ds`` as CSV at ``path`` (:func:`~hte_sweep.paths.written_whole`)."""
    path = Path(path)
    with written_whole(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as handle:
        csv.writer(handle, lineterminator="\n").writerow(tidy_columns(ds))
        for selection in _blocks(ds):
            tidy_frame(ds.sel(selection), ds).to_csv(handle, header=False, index=False, lineterminator="\n")
    return path


@on_grid_dims
def write_parquet(ds: xr.Dataset, path) -> Path:
    """The tidy table of ``ds`` as a Parquet file at ``path``, a row group per block of cases; needs
    pyarrow (the extra ``hte-sweep[parquet]``)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise InputError("format parquet: needs pyarrow; pip install 'hte-sweep[parquet]'") from None
    path = Path(path)
    with written_whole(path) as tmp:
        writer = None
        try:
            for selection in _blocks(ds):
                table = pa.Table.from_pandas(tidy_frame(ds.sel(selection), ds), preserve_index=False)
                if writer is None:
                    writer = pq.ParquetWriter(tmp, table.schema)
                writer.write_table(table.cast(writer.schema))
        finally:
            if writer is not None:
                writer.close()
    return path


def netcdf_engine() -> tuple[Any, Any]:  # names that to_netcdf takes as engine and format
    """(engine, file format) of the first NetCDF writer installed; scipy's always is."""
    for engine, module, file_format in NETCDF_ENGINES:
        if importlib.util.find_spec(module) is not None:
            return engine, file_format
    raise InputError("format netcdf: no NetCDF writer installed (netCDF4, h5netcdf or scipy)")


@on_grid_dims
def netcdf_dataset(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` ready for ``to_netcdf``: no zarr encodings, labels as Python strings, the CF flags of
    ``status`` of its own dtype (CF asks flag_values to be of the variable's type)."""
    out = ds.drop_encoding()
    for name, coord in out.coords.items():
        if is_text(coord.dtype):
            text = np.array([str(v) for v in coord.values.ravel()], dtype=object).reshape(coord.shape)
            out = out.assign_coords({name: (coord.dims, text, coord.attrs)})
    if "status" in out and "flag_values" in out["status"].attrs:
        status = out["status"]
        out["status"] = status.assign_attrs(flag_values=np.asarray(status.attrs["flag_values"], dtype=status.dtype))
    return out


@on_grid_dims
def write_netcdf(ds: xr.Dataset, path) -> tuple[Path, str]:
    """``ds`` as a NetCDF file at ``path`` (:func:`~hte_sweep.paths.written_whole`); returns (path, engine)."""
    path = Path(path)
    engine, file_format = netcdf_engine()
    with written_whole(path) as tmp:
        netcdf_dataset(ds).to_netcdf(tmp, engine=engine, format=file_format)
    return path, engine


def default_path(store, output_format: str) -> Path:
    """Beside the store, its name with the format's suffix: results/grid.zarr -> results/grid.nc.

    >>> default_path("results/grid.zarr/", "csv")
    PosixPath('results/grid.csv')
    """
    store = Path(os.path.normpath(str(store)))
    return store.with_suffix(SUFFIXES[output_format])
