"""The labelled result schema shared by ``simulate``, the zarr store and analysis.

Results of a set of cases arrive as flat arrays with a leading case axis (in
the grid's C order); :func:`to_dataset` labels them, :func:`template` gives
the same dataset filled with "not computed" values for laying out a store.
"""

from __future__ import annotations

from datetime import datetime, timezone

import numpy as np
import xarray as xr

from .cases import GRID_DIMS, Grid

KINDS = ("inertia", "dissipation", "elasticity")

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_NOT_COMPUTED = -1
STATUS_CODES = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "the state became non-finite (unstable model or step); energies are NaN",
    STATUS_NOT_COMPUTED: "not computed yet",
}

# name -> (extra dims after the grid dims, units, long name, dtype)
VARIABLES = {
    "energy": (("kind",), "J", "energy of the direction (sum over points)", np.float64),
    "energy_point": (("kind", "point"), "J", "energy per point of reduction", np.float64),
    "input_energy": ((), "J", "energy input |F v_tool| integrated over time", np.float64),
    "work": ((), "J", "signed work of the force on the tool", np.float64),
    "dissipated": ((), "J", "energy dissipated in all dampers", np.float64),
    "stored_energy": ((), "J", "kinetic plus elastic energy stored at the end", np.float64),
    "balance_residual": ((), "1", "(work - dissipated - stored) / work", np.float64),
    "dt": ((), "s", "time step used", np.float64),
    "status": ((), "1", "case status code", np.int8),
}

COORD_ATTRS = {
    "model": {"long_name": "human-tool model"},
    "direction": {"long_name": "direction of vibration"},
    "frequency": {"units": "Hz", "long_name": "forcing frequency"},
    "amplitude": {"units": "N", "long_name": "force amplitude F0"},
    "tool_mass": {"units": "kg", "long_name": "tool mass"},
    "kind": {"long_name": "kind of energy"},
    "point": {"long_name": "point of reduction"},
}


def fill_value(name: str):
    return STATUS_NOT_COMPUTED if VARIABLES[name][3] is np.int8 else np.nan


def _coords(grid: Grid, n_point: int) -> dict:
    # Labels as variable-length strings: zarr 3 stores those without the
    # warning it gives for fixed-length ones, which its specification lacks.
    values = dict(grid.axes)
    values["model"] = np.array(grid.models, dtype=object)
    values["direction"] = np.array(grid.directions, dtype=object)
    values["kind"] = np.array(KINDS, dtype=object)
    values["point"] = np.arange(1, n_point + 1)
    return {d: (d, v, COORD_ATTRS[d]) for d, v in values.items()}


def dataset_attrs(integrator: str, duration: float, **extra) -> dict:
    from . import __version__

    attrs = {
        "title": "hte-sweep energy flow results",
        "integrator": integrator,
        "duration": float(duration),
        "duration_units": "s",
        "hte_sweep_version": __version__,
        "status_codes": "; ".join(f"{k}: {v}" for k, v in STATUS_CODES.items()),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    attrs.update(extra)
    return attrs


def to_dataset(grid: Grid, results: dict[str, np.ndarray], attrs: dict) -> xr.Dataset:
    """Label flat per-case ``results`` (leading axis = cases of ``grid`` in C order)."""
    n_point = results["energy_point"].shape[-1]
    data_vars = {}
    for name, (extra, units, long_name, dtype) in VARIABLES.items():
        arr = np.asarray(results[name], dtype=dtype)
        shape = grid.shape + arr.shape[1:]
        data_vars[name] = (GRID_DIMS + extra, arr.reshape(shape), {"units": units, "long_name": long_name})
    return xr.Dataset(data_vars, coords=_coords(grid, n_point), attrs=attrs)


def template(grid: Grid, n_point: int, attrs: dict, chunks: dict | None = None) -> xr.Dataset:
    """The dataset of ``grid`` with every case "not computed", dask-backed when ``chunks`` is given."""
    import dask.array as da

    data_vars = {}
    for name, (extra, units, long_name, dtype) in VARIABLES.items():
        dims = GRID_DIMS + extra
        shape = grid.shape + tuple({"kind": len(KINDS), "point": n_point}[d] for d in extra)
        if chunks is None:
            arr = np.full(shape, fill_value(name), dtype=dtype)
        else:
            arr = da.full(shape, fill_value(name), dtype=dtype,
                          chunks=tuple(chunks.get(d, s) for d, s in zip(dims, shape)))
        data_vars[name] = (dims, arr, {"units": units, "long_name": long_name})
    return xr.Dataset(data_vars, coords=_coords(grid, n_point), attrs=attrs)
