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


def run_sensitivity(sweep, *, scheduler=None, client=None, overwrite: bool = False, progress=None, echo=print):
    """Run the samples of ``sweep`` (a config with a ``sensitivity`` section) on the sweep engine,
    then, once every sample is in the store, compute and write the indices (unless the store holds
    those of this section already). Returns the run's summary and whether indices were written."""
    spec = sweep.sensitivity
    summary = run_sweep(sweep, scheduler=scheduler, client=client, overwrite=overwrite, progress=progress, echo=echo)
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


def sensitivity(config, store=None, *, client=None, progress: bool = True, overwrite: bool = False, verbose=False):
    """Run the Sobol sensitivity study of ``config`` into its store, resuming it, and return its indices.

    ``config`` is a path, YAML text or a mapping with a ``sensitivity`` section, as
    :func:`hte_sweep.run` takes it, and ``store``, ``client``, ``progress``, ``overwrite`` and
    ``verbose`` mean what they mean there. The samples run as a sweep; once every one is in the
    store, the indices are computed and written to its group ``sensitivity`` (unless it holds those
    of this section already) and returned: ``S1``, ``ST``, ``S2`` and their confidence intervals
    over the outputs and parameters, as ``hte-sweep report`` shows them.

    >>> import hte_sweep
    >>> indices = hte_sweep.sensitivity("configs/sensitivity.yaml")      # doctest: +SKIP
    >>> indices.ST.sel(output="dk_all").squeeze().to_series()            # doctest: +SKIP
    """
    from hte_sweep.errors import EnvironmentFailure, InputError
    from hte_sweep.sweep.python_api import ARGUMENT_KEYS, ARGUMENTS, echo, load_sweep, progress_bar

    try:
        sweep = load_sweep(config, store)
        if sweep.sensitivity is None:
            raise InputError(
                "sensitivity: missing; hte_sweep.sensitivity needs a config with a sensitivity section "
                "(hte_sweep.run runs the others)"
            )
        summary, _ = run_sensitivity(
            sweep, client=client, overwrite=overwrite, progress=progress_bar(progress), echo=echo(verbose)
        )
    except (InputError, EnvironmentFailure) as exc:
        raise type(exc)(exc.worded(ARGUMENT_KEYS, ARGUMENTS)) from None
    if summary.interrupted:
        raise KeyboardInterrupt(f"interrupted: {summary.describe()}; call sensitivity again to resume")
    found = read_indices(sweep.output)
    assert found is not None  # every sample is in the store, so its indices were written
    return found
