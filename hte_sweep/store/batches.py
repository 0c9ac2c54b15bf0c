"""A store's batches: its state (attributes and completion flags), batch writes, flags reset.

Internal: not part of the public API (see :mod:`hte_sweep`).

A finished batch is written to its region, then its flag in
``sweep/batch_done`` is set; a batch counts as done only by its flag, never
by which chunks exist. A completion flag that fails its checksum counts as
not done.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, cast

import numpy as np
import zarr

from hte_sweep.errors import EnvironmentFailure, InputError
from hte_sweep.results.variables import STATUS_OK, VARIABLES
from hte_sweep.store import faults
from hte_sweep.store.integrity import DamagedStore, damaged_chunks, describe_root_damage, is_sweep_store, root_metadata
from hte_sweep.store.layout import BATCH_DONE, BATCH_VERSION, SWEEP_GROUP, is_vacant, quiet_zarr


class BatchRegion(Protocol):
    """What the store needs of a batch (:class:`hte_sweep.sweep.plan.Batch`): its index and its
    region of the grid, ``start[d] <= index[d] < stop[d]``."""

    @property
    def index(self) -> int: ...
    @property
    def start(self) -> tuple[int, ...]: ...
    @property
    def stop(self) -> tuple[int, ...]: ...


@dataclass(frozen=True)
class StoreState:
    """What an existing sweep store holds: its attributes and which batches are done."""

    attrs: dict
    done: np.ndarray  # bool, one per batch
    flag_damage: tuple = ()  # Damage of completion flags that fail their checksum (counted not done)


def read_state(path: Path, key: str = "output", overwrite: bool = False) -> StoreState | None:
    """The state of the sweep store at ``path``; None if nothing is there.

    Raises ValueError naming ``key`` if ``path`` holds something else than a
    sweep store, :class:`DamagedStore` if it is a sweep store whose root
    metadata is damaged (:func:`repair_metadata` rebuilds it), unless
    ``overwrite``: the state is then one of no batch. A completion flag whose chunk (or shard index) fails its
    checksum counts as not done (and is in ``flag_damage``): its batch is
    computed again.
    """
    if is_vacant(path):
        return None
    if root_metadata(path) is None and is_sweep_store(path):
        if overwrite:  # nothing to read, and --overwrite replaces it
            return StoreState({}, np.zeros(0, dtype=bool))
        raise DamagedStore(f"{key}: {str(path)!r}: {describe_root_damage(path)}")
    try:
        with quiet_zarr():
            root = zarr.open_group(path, mode="r")
            attrs = dict(root.attrs)
            flags = cast(zarr.Array, root[BATCH_DONE])
    except (FileNotFoundError, KeyError, ValueError, TypeError):
        raise InputError(f"{key}: {str(path)!r} exists and is not an hte-sweep store; choose another output") from None
    if "config_hash" not in attrs:
        raise InputError(f"{key}: {str(path)!r} is a zarr store but not an hte-sweep store; choose another output")
    try:
        return StoreState(attrs, np.asarray(flags[:]) == 1)
    except ValueError:  # a flag's chunk or shard index fails its checksum
        damage = tuple(damaged_chunks(path, [BATCH_DONE]))
        if not damage:
            raise
    lost = np.zeros(flags.shape, dtype=bool)
    for d in damage:
        lost[d.start[0] : d.stop[0]] = True
    done = np.zeros(flags.shape, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate(([True], lost, [True])).astype(np.int8)))
    for start, stop in zip(edges[::2], edges[1::2]):  # read around the damaged flags
        done[start:stop] = np.asarray(flags[start:stop]) == 1
    return StoreState(attrs, done, damage)


def write_batch(path: Path, batch: BatchRegion, results: dict[str, np.ndarray], key: str = "output") -> None:
    """Write a finished batch to its region, then record it as done (:func:`write_batches` of one)."""
    write_batches(path, [(batch, results)], key)


def write_batches(
    path: Path,
    finished: Sequence[tuple[BatchRegion, dict[str, np.ndarray]]],
    key: str = "output",
    version: str | None = None,
) -> None:
    """Write finished batches, each ``(batch, results)``, to their regions, then record them as done.

    The batches that start in one shard are written together: each variable's box around them is
    written once, where one write per batch would rewrite the whole shard each time. Where the
    batches do not fill their box, its other cases are read first and written back as they were.
    ``status`` is written after the other variables: a reader of the dataset, which does not see the
    flags, can count on the results of every case whose status is set. A write that fails (a full
    disk) raises :class:`~hte_sweep.errors.EnvironmentFailure` naming ``key``. The batches are recorded
    as written by ``version`` (default this package's) where the store keeps versions.
    """
    if not finished:
        return
    # The arrays are written as zarr arrays: the values are stored as they are (every float
    # variable's fill value is NaN, status has none), which is what xarray would write.
    order = [name for name in VARIABLES if name != "status"] + ["status"]
    try:
        # Encoding the inner chunks in batches of 64 instead of one by one takes about a quarter
        # off the write of a batch of some 30 chunks per variable (measured with zarr 3.1.6).
        # Chunks that hold only the fill value are stored too: a missing chunk is then a lost file.
        with quiet_zarr(), zarr.config.set({"codec_pipeline.batch_size": 64, "array.write_empty_chunks": True}):
            group = zarr.open_group(path, mode="r+")
            for name in order:
                array = cast(zarr.Array, group[name])
                for together in _by_shard(array, finished):
                    _write_together(array, name, together)
            faults.reached("write")
            flags = cast(zarr.Array, group[BATCH_DONE])
            # Runs of whole flags (a chunk each): what a write replaces whole, it does not read first.
            done = np.array(sorted(batch.index for batch, _ in finished))
            runs = np.split(done, np.flatnonzero(np.diff(done) != 1) + 1)
            _record_version(group, runs, version)
            for run in runs:
                flags[int(run[0]) : int(run[-1]) + 1] = 1
    except OSError as exc:  # a full disk, a lost mount: the batches are not recorded, a resume writes them
        indexes = sorted(batch.index for batch, _ in finished)
        which = (
            f"batch {indexes[0]}" if len(indexes) == 1 else f"{len(indexes)} batches ({indexes[0]} to {indexes[-1]})"
        )
        raise EnvironmentFailure(f"{key}: cannot write {which} to {str(path)!r}: {exc.strerror or exc}") from None


def _by_shard(array: zarr.Array, finished) -> list[list]:
    """``finished`` in groups of the batches that start in one shard of ``array``."""
    n_grid = len(finished[0][0].start)
    shard = array.shards or array.chunks
    groups: dict[tuple, list] = {}
    for item in finished:
        groups.setdefault(tuple(a // s for a, s in zip(item[0].start, shard[:n_grid])), []).append(item)
    return list(groups.values())


def _write_together(array: zarr.Array, name: str, together: list) -> None:
    """Write variable ``name`` of the batches ``together`` as one box of ``array``."""
    dtype = VARIABLES[name].dtype
    if len(together) == 1:
        batch, results = together[0]
        array[tuple(slice(a, b) for a, b in zip(batch.start, batch.stop))] = np.asarray(results[name], dtype=dtype)
        return
    lo = np.min([batch.start for batch, _ in together], axis=0)
    hi = np.max([batch.stop for batch, _ in together], axis=0)
    box = tuple(slice(int(a), int(b)) for a, b in zip(lo, hi))
    filled = sum(math.prod(np.subtract(batch.stop, batch.start)) for batch, _ in together)
    if filled == math.prod(hi - lo):  # batches never overlap: they fill the box
        data = np.empty(tuple(hi - lo) + array.shape[len(lo) :], dtype=dtype)
    else:
        try:
            data = np.asarray(array[box])
        except ValueError:  # a damaged chunk of a batch yet to be computed again: write one by one
            for item in together:
                _write_together(array, name, [item])
            return
    for batch, results in together:
        data[tuple(slice(a - o, b - o) for a, b, o in zip(batch.start, batch.stop, lo))] = results[name]
    array[box] = data


def version_code(version: str) -> int:
    """A release as one number, major * 10000 + minor * 100 + patch (-1 if it is none such).

    >>> version_code("0.3.0"), version_code("1.12.3"), version_code("0.3.0.dev1"), version_code("x")
    (300, 11203, 300, -1)
    """
    parts = re.match(r"(\d+)\.(\d+)\.(\d+)", version)
    if parts is None:
        return -1
    major, minor, patch = (int(x) for x in parts.groups())
    return major * 10000 + minor * 100 + patch if minor < 100 and patch < 100 else -1


def _record_version(group, runs, version: str | None) -> None:
    """Record the batches of ``runs`` (runs of consecutive indices) as written by ``version``."""
    if "batch_version" not in cast(zarr.Group, group[SWEEP_GROUP]):  # a store of an earlier release
        return
    from hte_sweep import __version__

    array = cast(zarr.Array, group[BATCH_VERSION])
    code = version_code(version or __version__)
    for run in runs:
        array[int(run[0]) : int(run[-1]) + 1] = code


def batch_versions(path: Path) -> dict[str, int]:
    """``{release: batches}``: how many of the store's batches each hte-sweep release wrote (empty for
    a store of a release before 0.3.0, which kept none; ``?`` for a release of no number)."""
    with quiet_zarr():
        group = zarr.open_group(path, mode="r")
        if "batch_version" not in cast(zarr.Group, group[SWEEP_GROUP]):
            return {}
        codes = np.asarray(cast(zarr.Array, group[BATCH_VERSION])[:])
        done = np.asarray(cast(zarr.Array, group[BATCH_DONE])[:]) == 1
    found, counts = np.unique(codes[done], return_counts=True)
    return {
        (f"{c // 10000}.{c // 100 % 100}.{c % 100}" if c >= 0 else "?"): int(n) for c, n in zip(found.tolist(), counts)
    }


def reset_batches(path: Path, batches) -> None:
    """Record ``batches`` as not done (their results are computed and written again)."""
    flags = zarr.open_array(path, path=BATCH_DONE, mode="r+")
    for index in batches:
        flags[index] = 0


def failed_cases(path: Path) -> dict[int, int]:
    """Cases of the store at ``path`` that failed, by status code (codes above 0 that occur)."""
    status = np.asarray(zarr.open_array(path, path="status", mode="r")[...])
    codes, counts = np.unique(status[status > STATUS_OK], return_counts=True)
    return {int(c): int(n) for c, n in zip(codes, counts)}
