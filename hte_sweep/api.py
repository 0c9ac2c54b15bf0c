"""``simulate``: the in-process Python entry point for notebooks and tests."""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from .cases import Grid
from .dataset import dataset_attrs, to_dataset
from .engine import check_dt, compute
from .kernels import INTEGRATORS
from .models import DIRECTIONS, library

BUILTIN_MODELS = ("iso10068_2012_model1", "iso10068_2012_model2")


def check_duration(duration) -> float:
    if isinstance(duration, bool) or not isinstance(duration, (int, float, np.floating)):
        raise ValueError(f"duration: expected a number of seconds, got {duration!r}")
    if not math.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration: must be a positive number of seconds, got {duration!r}")
    return float(duration)


def simulate(models=BUILTIN_MODELS, directions=DIRECTIONS, frequency=30.0, amplitude=200.0,
             tool_mass=5.0, duration: float = 300.0, integrator: str = "rk4", dt="auto",
             model_files=(), threads: int | None = None) -> xr.Dataset:
    """Energies of every combination of the grid arguments, as a labelled dataset.

    Each grid argument takes a scalar or a list; the result is their full
    Cartesian product with the dims model, direction, frequency, amplitude,
    tool_mass (see README, "Dataset schema"). Runs in this process on
    ``threads`` threads (default: all cores).

    >>> ds = simulate(models="iso10068_2012_model1", directions="z", duration=1.0,
    ...               integrator="harmonic")
    >>> ds.energy.sel(kind="dissipation").item() > 0
    True
    """
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator: unknown {integrator!r}; choose one of {', '.join(INTEGRATORS)}")
    duration = check_duration(duration)
    dt = check_dt(dt)
    lib = library(model_files)
    grid = Grid(models, directions, frequency, amplitude, tool_mass)
    for m in grid.models:
        if m not in lib.models:
            raise ValueError(f"models: unknown model {m!r}; known: {', '.join(lib.names())}")
        for d in grid.directions:
            if d not in DIRECTIONS:
                raise ValueError(f"directions: unknown direction {d!r}; use x, y, z")
            lib.chain(m, d)
    n_point = max(lib.n_points(m) for m in grid.models)
    results = compute(grid.cases(), lib, integrator=integrator, duration=duration, dt=dt,
                      n_point=n_point, threads=threads)
    attrs = dataset_attrs(integrator, duration, dt_setting=str(dt))
    return to_dataset(grid, results, attrs)
