"""Ensemble statistics over the realisations of random forces: means and Student-t confidence intervals.

Internal: not part of the public API (see :mod:`hte_sweep`).

Under a random force every energy is a random variable; a study with
``realisations: R`` has a ``realisation`` dim of R independent records.
:func:`ensemble` reduces it: per variable the mean, the half-width of its
confidence interval, mean +- t(1 - alpha / 2, n - 1) s / sqrt(n), and the
count n of realisations that it is taken over (those whose case is ok;
the others, failed or not yet computed, are left out).

>>> import hte_sweep
>>> ds = hte_sweep.simulate(models="iso10068_2012_model2", directions="z", duration=2.0,
...                         forcing={"random": {"band": [25, 200], "realisations": 4, "seed": 1}})
>>> e = ensemble(ds)
>>> int(e["energy_count"].max()), e["energy"].dims[-1], e["energy_ci"].attrs["units"]
(4, 'kind', 'J')
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from scipy import stats

from hte_sweep.errors import InputError
from hte_sweep.results.dataset import provenance
from hte_sweep.results.variables import STATUS_OK
from hte_sweep.study.cases import REALISATION_DIM, on_grid_dims

DEFAULT_CONFIDENCE = 0.95


def t_quantile(count, confidence: float = DEFAULT_CONFIDENCE):
    """t(1 - alpha / 2, n - 1) of Student's t for ``count`` n (NaN below 2).

    >>> round(float(t_quantile(16)), 4)
    2.1314
    """
    count = np.asarray(count, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.where(count >= 2, stats.t.ppf(0.5 + confidence / 2, np.maximum(count - 1, 1)), np.nan)


def mean_and_half_width(values: xr.DataArray, confidence: float = DEFAULT_CONFIDENCE):
    """(mean, half-width, count) of ``values`` over the realisation dim, NaN values left out."""
    count = values.notnull().sum(REALISATION_DIM)
    mean = values.mean(REALISATION_DIM)
    spread = values.std(REALISATION_DIM, ddof=1)
    half = (
        xr.apply_ufunc(t_quantile, count, kwargs={"confidence": confidence}, dask="allowed")
        * spread
        / np.sqrt(count.where(count > 0))
    )
    return mean, half, count


@on_grid_dims
def ensemble(ds: xr.Dataset, confidence: float = DEFAULT_CONFIDENCE) -> xr.Dataset:
    """The ensemble statistics of ``ds`` (see the module docstring): for every variable with the
    realisation dim, ``<name>`` (the mean), ``<name>_ci`` (the half-width of its ``confidence``
    interval) and ``<name>_count``; the other variables as they are."""
    if REALISATION_DIM not in ds.dims:
        raise InputError("realisation: the dataset has no realisation dim (a study of random forces has one)")
    if not 0 < confidence < 1:
        raise InputError(f"confidence: must be between 0 and 1, got {confidence!r}")
    ok = ds["status"] == STATUS_OK if "status" in ds else None
    out = {}
    for name, var in ds.data_vars.items():
        if REALISATION_DIM not in var.dims or name == "status":
            out[name] = var
            continue
        values = var if ok is None or not np.issubdtype(var.dtype, np.floating) else var.where(ok)
        mean, half, count = mean_and_half_width(values.astype(float), confidence)
        out[name] = mean.assign_attrs(var.attrs)
        units = {"units": var.attrs["units"]} if "units" in var.attrs else {}
        out[f"{name}_ci"] = half.assign_attrs(
            long_name=f"half-width of the {confidence:.0%} confidence interval of the mean of {name}",
            description=f"Student t: t(1 - alpha/2, n - 1) s / sqrt(n) over the realisations, n = {name}_count",
            **units,
        )
        out[f"{name}_count"] = count.astype(np.int64).assign_attrs(
            long_name=f"realisations of the mean of {name}", units="1"
        )
    if "status" in ds:
        out["status"] = ds["status"].max(REALISATION_DIM).assign_attrs(ds["status"].attrs)
    coords = {k: v for k, v in ds.coords.items() if REALISATION_DIM not in v.dims}
    attrs = {**ds.attrs, **provenance("hte-sweep ensemble statistics", confidence=confidence)}
    return xr.Dataset(out, coords=coords, attrs=attrs)
