"""``simulate``: the in-process Python entry point for notebooks and tests.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import xarray as xr

from . import integrators, study
from .dataset import dataset_attrs, to_dataset
from .engine import compute
from .integrators.base import explicit_dt_note
from .models import DIRECTIONS


def simulate(models=study.BUILTIN_MODELS, directions=DIRECTIONS, frequency=30.0, amplitude=200.0,
             tool_mass=5.0, duration: float = 300.0, integrator: str = integrators.DEFAULT, dt="auto",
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
    spec = study.build(models, directions, frequency, amplitude, tool_mass, duration=duration,
                       integrator=integrator, dt=dt, model_files=model_files)
    results = compute(spec, threads=threads)
    attrs = dataset_attrs(spec.integrator.name, spec.duration, dt_setting=str(spec.dt))
    note = dt_note(spec)
    if note:
        attrs["dt_note"] = note
    return to_dataset(spec.grid, results, attrs)


def dt_note(spec: study.Study) -> str | None:
    """The note of :func:`~hte_sweep.integrators.base.explicit_dt_note` for a time-stepping ``spec``."""
    if not isinstance(spec.integrator, integrators.TimeStepping):
        return None
    return explicit_dt_note(spec.dt, spec.duration)
