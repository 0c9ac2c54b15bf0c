"""Extend a store whose config only adds values to grid axes: the new cases computed, the others copied.

Internal: not part of the public API (see :mod:`hte_sweep`).

A config extends a store when everything that its hash covers is the same
but the grid (the store's attribute ``extension_hash``: the hash without
the grid), its dims are the store's in the same order, every coordinate of
the store is one of the config's along every dim, and the models,
directions, frequencies, amplitudes and tool masses are the only axes that
gained values (waveforms, gloves, realisations and coefficient scales stay
as they are). The run then lays out the store of the new grid beside the
old one, copies every batch of the new plan whose cases the old store
holds computed, and puts it in place of the old store in one rename (a run
killed before leaves the old store whole): only the other batches run.
The plan of an extended grid cuts its batches where the old cases meet
the new (:func:`hte_sweep.sweep.plan.plan`'s ``separate``), so that no
batch mixes them but where a store chunk does (the amplitudes share a
chunk, and so may neighbouring tool masses). A case's numbers depend on
the case alone, so the extended store equals a fresh run of the new config
bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from hte_sweep.engine.names import is_text
from hte_sweep.results.variables import STATUS_NOT_COMPUTED, VARIABLES
from hte_sweep.store.batches import write_batches
from hte_sweep.store.layout import quiet_zarr

GROWING_DIMS = ("model", "direction", "frequency", "amplitude", "tool_mass")
COPY_BATCHES = 256  # batches copied in one write


@dataclass(frozen=True)
class Extension:
    """Where the cases of an old store sit in the new grid: per grid dim, the new index of every
    old coordinate."""

    positions: tuple[np.ndarray, ...]
    added: dict[str, int]  # dim -> values added

    def old_cases(self, shape: tuple[int, ...]) -> np.ndarray:
        """Grid-shaped: True where the case is one of the old store."""
        return old_cases(self.positions, shape)

    def describe(self) -> str:
        """``1 added frequency, 2 added tool_mass values``."""
        return ", ".join(f"{n} added {dim} value{'s' if n != 1 else ''}" for dim, n in self.added.items())


def old_cases(positions, shape: tuple[int, ...]) -> np.ndarray:
    """Grid-shaped: True at the cases of ``positions`` (per grid dim, the indices of the old coordinates)."""
    mask = np.zeros(shape, dtype=bool)
    mask[np.ix_(*(np.asarray(p, dtype=np.int64) for p in positions))] = True
    return mask


def _values(ds: xr.Dataset, dim: str) -> list:
    index = ds.indexes[dim]
    return [str(v) for v in index] if is_text(index.dtype) else [float(v) for v in index]


def extension(attrs: dict, sweep) -> Extension | None:
    """The :class:`Extension` that takes the store of ``attrs`` (read at ``sweep.output``) to ``sweep``'s
    grid, or None where the config does not only add values to its axes."""
    if attrs.get("extension_hash") is None or attrs.get("extension_hash") != sweep.extension_hash:
        return None
    with quiet_zarr():
        old = xr.open_zarr(sweep.output, consolidated=False, decode_times=False)
    grid = sweep.grid
    if tuple(old["status"].dims) != grid.dims:
        return None
    positions, added = [], {}
    axes = grid.axes
    for dim in grid.dims:
        before = _values(old, dim)
        now = [str(v) for v in axes[dim]] if is_text(np.asarray(axes[dim]).dtype) else [float(v) for v in axes[dim]]
        where = {value: k for k, value in enumerate(now)}
        if any(value not in where for value in before) or len(set(before)) != len(before):
            return None
        if len(now) != len(before):
            if dim not in GROWING_DIMS:
                return None
            added[dim] = len(now) - len(before)
        positions.append(np.array([where[value] for value in before], dtype=np.int64))
    if not added:
        return None
    return Extension(tuple(positions), added)


def copy_done_batches(sweep, sweep_plan, ext: Extension, building) -> tuple[int, int]:
    """Write into the new layout at ``building`` every batch of ``sweep_plan`` whose cases the old store
    (at ``sweep.output``) holds computed, with its completion flag; returns (the batches copied, the
    cases the old store holds computed)."""
    with quiet_zarr():
        old = xr.open_zarr(sweep.output, consolidated=False, decode_times=False)
        values = {name: old[name].values for name in VARIABLES if name in old.data_vars}
    made_by = old.attrs.get("hte_sweep_version")  # the copied batches keep the release of their store
    shape = sweep.grid.shape
    # The old store's index of every case of the new grid (-1: a new case), per dim.
    inverse = []
    for n, positions in enumerate(ext.positions):
        back = np.full(shape[n], -1, dtype=np.int64)
        back[positions] = np.arange(len(positions))
        inverse.append(back)
    copied, count = [], 0
    for batch in sweep_plan.batches:
        index = [inverse[d][batch.start[d] : batch.stop[d]] for d in range(len(shape))]
        if any(np.any(i < 0) for i in index):
            continue
        at = np.ix_(*index)
        if np.any(values["status"][at] == STATUS_NOT_COMPUTED):
            continue
        copied.append((batch, {name: array[at] for name, array in values.items()}))
        if len(copied) == COPY_BATCHES:
            write_batches(building, copied, sweep.output_key, made_by)
            count += len(copied)
            copied = []
    write_batches(building, copied, sweep.output_key, made_by)
    return count + len(copied), int(np.count_nonzero(values["status"] != STATUS_NOT_COMPUTED))
