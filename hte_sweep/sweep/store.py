"""The zarr (format 3) store of a sweep: layout, batch writes, completion record.

Internal: not part of the public API (see :mod:`hte_sweep`).

The layout is written once, from the full grid, before any case runs: the
dataset of :func:`hte_sweep.dataset.template` (every case "not computed")
with chunks aligned to the batches, and a group ``sweep`` holding
``batch_done``, one int8 flag per batch in a chunk of its own. A finished
batch is written to its region, then its flag is set; a batch counts as done
only by its flag, never by which chunk files exist (zarr skips chunks that
hold only the fill value).

A run killed at any moment leaves a store that the next run resumes: the
layout appears at its path complete or not at all, zarr writes every file by
renaming a finished temporary file into place, the metadata is written (and
consolidated) once, by the layout, and a batch whose flag is not set is
simply computed and written again.

``xr.open_zarr(path)`` gives the dataset of the schema; the ``sweep`` group
is not part of it.
"""

from __future__ import annotations

import platform
import shutil
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np
import xarray as xr
import zarr

from ..cases import Grid
from ..dataset import template
from ..variables import STATUS_NONFINITE, VARIABLES
from . import faults
from .plan import Batch

SWEEP_GROUP = "sweep"
BATCH_DONE = f"{SWEEP_GROUP}/batch_done"
DEPENDENCIES = ("numpy", "scipy", "numba", "dask", "distributed", "xarray", "zarr", "pydantic", "pyyaml")


def dependency_versions() -> str:
    """``"python 3.11.7; numpy 2.4.6; ..."`` for the store's attributes."""
    found = [f"python {platform.python_version()}"]
    for name in DEPENDENCIES:
        try:
            found.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            found.append(f"{name} absent")
    return "; ".join(found)


@contextmanager
def _quiet_zarr():
    """Silence zarr's note that consolidated metadata is not in the format 3
    specification yet; xarray writes and reads it all the same."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Consolidated metadata is currently not part")
        yield


@dataclass(frozen=True)
class StoreState:
    """What an existing sweep store holds: its attributes and which batches are done."""

    attrs: dict
    done: np.ndarray  # bool, one per batch


def is_vacant(path: Path) -> bool:
    return not path.exists() or (path.is_dir() and not any(path.iterdir()))


def read_state(path: Path) -> StoreState | None:
    """The state of the sweep store at ``path``; None if nothing is there.

    Raises ValueError if ``path`` holds something else than a sweep store.
    """
    if is_vacant(path):
        return None
    try:
        with _quiet_zarr():
            root = zarr.open_group(path, mode="r")
            attrs = dict(root.attrs)
            done = np.asarray(root[BATCH_DONE][:]) == 1
    except (FileNotFoundError, KeyError, ValueError, TypeError):
        raise ValueError(f"output: {str(path)!r} exists and is not an hte-sweep store; "
                         "choose another output") from None
    if "config_hash" not in attrs:
        raise ValueError(f"output: {str(path)!r} is a zarr store but not an hte-sweep store; "
                         "choose another output")
    return StoreState(attrs, done)


def _building(path: Path) -> Path:
    """Where the layout of ``path`` is built before it is moved into place."""
    return path.with_name(f".{path.name}.partial")


def _removing(path: Path) -> Path:
    """Where a replaced store at ``path`` is moved to be deleted."""
    return path.with_name(f".{path.name}.removing")


def remove(path: Path) -> None:
    """Delete the sweep store at ``path`` (read_state has confirmed what it is).

    The store is first moved aside in one rename, so that a run killed while
    deleting leaves ``path`` empty, never half a store that would be refused
    as "not an hte-sweep store".
    """
    aside = _removing(path)
    shutil.rmtree(aside, ignore_errors=True)
    path.rename(aside)
    faults.reached("remove")
    shutil.rmtree(aside)


def layout(path: Path, grid: Grid, n_point: int, attrs: dict, chunks: dict[str, int], n_batches: int) -> None:
    """Write the store's metadata, coordinates and an all-zero ``batch_done``.

    The store is built next to ``path`` and renamed into place, so ``path``
    never holds half a layout. What a killed run left of an earlier layout or
    removal of this store is deleted first.
    """
    building = _building(path)
    for leftover in (building, _removing(path)):
        shutil.rmtree(leftover, ignore_errors=True)
    ds = template(grid, n_point, attrs, chunks=chunks)
    # The zarr fill value is what a never-written chunk reads as: "not computed".
    encoding = {name: {"fill_value": var.fill_value} for name, var in VARIABLES.items()}
    try:
        with _quiet_zarr():
            ds.to_zarr(building, mode="w", compute=False, zarr_format=3, consolidated=False, encoding=encoding)
            faults.reached("layout")
            group = zarr.open_group(building, mode="r+").create_group(SWEEP_GROUP)
            # One chunk per flag: setting a flag rewrites that flag's file only.
            done = group.create_array("batch_done", shape=(n_batches,), chunks=(1,), dtype="int8",
                                      fill_value=0, dimension_names=("batch",))
            done.attrs.update({"long_name": "1 once the batch's results are written, else 0"})
        consolidate(building)
        building.rename(path)
    except OSError as exc:
        shutil.rmtree(building, ignore_errors=True)
        raise ValueError(f"output: cannot create {str(path)!r}: {exc.strerror or exc}") from None


def write_batch(path: Path, batch: Batch, results: dict[str, np.ndarray]) -> None:
    """Write a finished batch to its region, then record it as done.

    ``status`` is written after the other variables: a reader of the dataset,
    which does not see the flags, can count on the results of every case
    whose status is set.
    """
    data = {name: (batch.dims + var.dims, np.asarray(results[name], dtype=var.dtype))
            for name, var in VARIABLES.items()}
    ds = xr.Dataset(data)
    region = batch.region()
    ds.drop_vars("status").to_zarr(path, region=region, mode="r+", consolidated=False)
    ds[["status"]].to_zarr(path, region=region, mode="r+", consolidated=False)
    faults.reached("write")
    zarr.open_array(path, path=BATCH_DONE, mode="r+")[batch.index] = 1


def failed_cases(path: Path) -> int:
    """Cases of the store at ``path`` whose state became non-finite (status 1)."""
    return int(np.count_nonzero(zarr.open_array(path, path="status", mode="r")[...] == STATUS_NONFINITE))


def consolidate(path: Path) -> None:
    with _quiet_zarr():
        zarr.consolidate_metadata(path)
