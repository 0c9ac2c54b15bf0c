"""Small results stores for the analysis, report, plot and README tests (harmonic: instant)."""

import warnings

import numpy as np

import hte_sweep
from hte_sweep.results.variables import VARIABLES
from hte_sweep.study.cases import with_grid_dims

SEED_POINT = dict(frequency=30.0, amplitude=200.0, tool_mass=5.0)


def seed_dataset(**grid):
    """Both models, x/y/z, at the seed study's grid point unless ``grid`` says otherwise, with every
    grid dim as a store has them."""
    return with_grid_dims(hte_sweep.simulate(integrator="harmonic", **{**SEED_POINT, **grid}))


def write_store(ds, path):
    with warnings.catch_warnings():
        # zarr 3 notes that consolidated metadata is not in its v3 specification yet.
        warnings.simplefilter("ignore")
        ds.to_zarr(path, zarr_format=3)
    return str(path)


def mark_not_computed(ds, **where):
    """``ds`` with the cases at ``where`` as an interrupted run leaves them: status -1, results NaN."""
    ds = ds.copy(deep=True)
    mask = cases_mask(ds, where)
    for name in VARIABLES:
        ds[name] = ds[name].where(~mask, VARIABLES[name].fill_value).astype(ds[name].dtype)
    return ds


def cases_mask(ds, where):
    """Boolean (grid dims) array, True at the cases selected by ``where``."""
    mask = ds.status.copy(data=np.zeros(ds.status.shape, dtype=bool))
    mask.loc[where] = True
    return mask
