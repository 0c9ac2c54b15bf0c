"""A sensitivity study on the sweep engine: its samples, then its Sobol indices in the store.

Internal: not part of the public API (see :mod:`hte_sweep`).

The samples are ordinary cases of an ordinary grid (:mod:`hte_sweep.study.sensitivity`),
so :func:`run_sensitivity` hands the sweep to :func:`hte_sweep.sweep.runner.run_sweep`
(dask batches, the resumable zarr store, progress, amplitude scaling), which
never needed to know. Once every batch is done, the indices
(:func:`hte_sweep.analysis.sobol.indices`) are written as the group ``sensitivity``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import xarray as xr

from hte_sweep.analysis.sobol import indices
from hte_sweep.store.layout import consolidate
from hte_sweep.study.sensitivity import NUM_RESAMPLES, Sensitivity, plural
from hte_sweep.sweep.runner import run_sweep

GROUP = "sensitivity"


def read_indices(path) -> xr.Dataset | None:
    """The indices in the store at ``path``, or None where they are not (complete) yet."""
    import zarr

    try:
        group = zarr.open_group(Path(path) / GROUP, mode="r")
    except (FileNotFoundError, KeyError, ValueError, OSError, TypeError):
        return None
    if not group.attrs.get("complete"):
        return None
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*consolidated metadata.*")
        return xr.open_zarr(path, group=GROUP, consolidated=False)


def write_indices(path, values: xr.Dataset) -> None:
    """Write the indices as the group ``sensitivity`` of the store at ``path`` (replacing any there),
    then mark them complete and consolidate the store's metadata again."""
    import zarr

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Consolidated metadata is currently not part")
        values.attrs["complete"] = 0
        values.to_zarr(path, group=GROUP, mode="w", zarr_format=3, consolidated=False)
        zarr.open_group(Path(path) / GROUP, mode="r+").attrs["complete"] = 1
    consolidate(Path(path))


def is_current(path, spec: Sensitivity) -> bool:
    """Whether the store at ``path`` holds complete indices of ``spec``."""
    found = read_indices(path)
    return found is not None and found.attrs.get("spec_digest") == spec.digest()


def run_sensitivity(sweep, *, scheduler=None, overwrite: bool = False, progress=None, echo=print):
    """Run the samples of ``sweep`` (a config with a ``sensitivity`` section) on the sweep engine,
    then, once every sample is in the store, compute and write the indices (unless the store holds
    those of this section already). Returns the run's summary and whether indices were written."""
    spec = sweep.sensitivity
    summary = run_sweep(sweep, scheduler=scheduler, overwrite=overwrite, progress=progress, echo=echo)
    if summary.interrupted:
        return summary, False
    if not overwrite and summary.work == 0 and is_current(sweep.output, spec):
        echo(f"indices: up to date in {sweep.output} (group {GROUP})")
        return summary, False
    echo(
        f"indices: {plural(len(spec.outputs), 'output')} x {plural(spec.n_parameters, 'parameter')}, "
        f"N = {spec.samples}, {NUM_RESAMPLES} bootstrap resamples ..."
    )
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*consolidated metadata.*")
        ds = xr.open_zarr(sweep.output)
    values = indices(ds, spec)
    write_indices(sweep.output, values)
    echo(f"indices: written to {sweep.output} (group {GROUP})")
    return summary, True
