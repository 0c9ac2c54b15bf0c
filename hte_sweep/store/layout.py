"""The store's layout: its places, its groups, its shards, and laying it out.

Internal: not part of the public API (see :mod:`hte_sweep`).

A stored chunk holds about 1 MB of the largest variable, or the whole grid
if it is smaller (:func:`chunk_shape`): whole chunks of the plan, so that
often several batches share one, which only the runner's process writes.
Chunks are stored in shards (zarr's sharding codec): one file holds the
chunks of many batches (:func:`shard_shape`), so a store has a few files per
array instead of one per chunk. A write rewrites the shards its batches lie
in (the batches that finished since the last write, written together): zarr
reads the shard, replaces the chunks the batches write (decoding those they
fill in part), keeps the others' bytes as they were and writes the whole
shard again, so a shard on disk is always one that was written whole,
holding the chunks of every batch recorded before it.

Every chunk is written with a CRC32C checksum after its compression (zarr's
``crc32c`` codec), and so is the index of every shard
(:mod:`hte_sweep.store.integrity` finds those that fail).
"""

from __future__ import annotations

import math
import platform
import shutil
import warnings
from collections.abc import Hashable
from contextlib import contextmanager
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np
import zarr

from hte_sweep.errors import InputError
from hte_sweep.results.dataset import template
from hte_sweep.results.variables import VARIABLES, extra_sizes
from hte_sweep.store import faults
from hte_sweep.study.cases import Grid, with_grid_dims

SWEEP_GROUP = "sweep"
BATCH_DONE = f"{SWEEP_GROUP}/batch_done"
BATCH_VERSION = f"{SWEEP_GROUP}/batch_version"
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
def quiet_zarr():
    """Silence zarr's note that consolidated metadata is not in the format 3
    specification yet; xarray writes and reads it all the same."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Consolidated metadata is currently not part")
        yield


def is_vacant(path: Path) -> bool:
    return not path.exists() or (path.is_dir() and not any(path.iterdir()))


# The sweep group's attributes keep a copy of the store's (the root's): the root metadata file, which
# also holds the consolidated metadata, can then be rebuilt should it be damaged.
ATTRS_COPY = "store_attributes"


# --- chunks, shards and checksums ----------------------------------------------------

# A shard holds the chunks of about this many batches, for a store of a few files per array. A
# shard of many small batches is not rewritten once per batch: the runner writes the batches that
# finished together, at most about once a second.
SHARD_BATCHES = 8
MIN_SHARD_CASES = 1 << 14  # below this a shard is small enough to rewrite at every write
MAX_SHARD_BYTES = 64 << 20  # of the largest variable, before compression
FLAG_SHARD = 1024  # completion flags per shard: a flag set rewrites about 30 kB


def case_bytes(n_point: int) -> int:
    """Bytes of one case in the largest variable, before compression."""
    sizes = extra_sizes(n_point)
    return max(np.dtype(var.dtype).itemsize * math.prod(sizes[d] for d in var.dims) for var in VARIABLES.values())


CHUNK_BYTES = 1 << 20  # of the largest variable, before compression: what a stored chunk holds at least


def chunk_shape(dims, shape, chunks: dict[str, int], case_bytes: int) -> dict[str, int]:
    """The stored chunk of each grid dimension: the plan's ``chunks`` grown as a shard is
    (:func:`grown`) until a chunk holds :data:`CHUNK_BYTES` of ``case_bytes`` per case, or the grid.

    >>> chunk_shape(("a", "b", "c"), (4, 1000, 60), {"a": 1, "b": 1, "c": 30}, 192)
    {'a': 1, 'b': 92, 'c': 60}
    >>> chunk_shape(("a", "b", "c"), (4, 10, 6), {"a": 1, "b": 1, "c": 3}, 8)
    {'a': 4, 'b': 10, 'c': 6}
    """
    return grown(dims, shape, chunks, CHUNK_BYTES / max(case_bytes, 1), at_least=True)


def shard_shape(dims, shape, chunks: dict[str, int], n_batches: int, case_bytes: int) -> dict[str, int]:
    """The shard of each grid dimension: stored chunks (:func:`chunk_shape` of the plan's
    ``chunks``) grown until a shard holds about :data:`SHARD_BATCHES` batches' cases (at least
    :data:`MIN_SHARD_CASES`, at most :data:`MAX_SHARD_BYTES` of ``case_bytes`` each).

    >>> shard_shape(("a", "b", "c"), (4, 10, 6), {"a": 1, "b": 1, "c": 3}, 80, 8)
    {'a': 4, 'b': 10, 'c': 6}
    >>> shard_shape(("a", "b", "c"), (4, 1000, 60), {"a": 1, "b": 1, "c": 30}, 1000, 192)
    {'a': 1, 'b': 184, 'c': 60}
    """
    cases = math.prod(shape)
    budget = max(MIN_SHARD_CASES, SHARD_BATCHES * cases / max(n_batches, 1))
    budget = max(1, min(budget, MAX_SHARD_BYTES // max(case_bytes, 1)))
    return grown(dims, shape, chunk_shape(dims, shape, chunks, case_bytes), budget)


def grown(dims, shape, unit: dict[str, int], cases: float, at_least: bool = False) -> dict[str, int]:
    """Whole ``unit`` blocks of each grid dimension, grown from the last dimension to the first until
    the block holds about ``cases`` cases, at most (or with ``at_least``, at least) that many but
    never fewer than one unit or more than the grid."""
    block = {d: unit[d] for d in dims}
    held = math.prod(block.values())
    for d, n in reversed(tuple(zip(dims, shape))):
        n_units = -(-n // unit[d])
        factor = max(1, min(n_units, math.ceil(cases / held) if at_least else int(cases // held)))
        # Whole units even where that passes the end of the grid: zarr needs a shard to be a
        # multiple of its chunk in every dim, not the array to be a multiple of its shard.
        block[d] = unit[d] * factor
        held *= factor
        if factor < n_units:
            break
    return block


# Every chunk of a store is written with a CRC32C checksum after its compression (zarr's crc32c
# codec), and every shard index with one (the sharding codec's default): a damaged file fails
# to decode with "Stored and computed checksum do not match" instead of giving wrong numbers.
def _compressors():
    return [zarr.codecs.ZstdCodec(level=0), zarr.codecs.Crc32cCodec()]


# Set in the attributes of ``batch_done`` by a layout whose batch writes store every chunk, those
# that hold only the fill value included: in such a store a missing chunk of a batch recorded done
# is a lost file. In an earlier store only ``status`` (never the fill value once written) tells.
EVERY_CHUNK_STORED = "every_chunk_stored"


# --- where things are ----------------------------------------------------------------


def real_path(path: Path) -> Path:
    """``path`` with its symbolic links resolved: a store reached through a link is replaced and
    locked where it is, and the link keeps pointing to it."""
    return Path(path).resolve()


def _building(path: Path) -> Path:
    """Where the layout of ``path`` is built before it is moved into place."""
    path = real_path(path)
    return path.with_name(f".{path.name}.partial")


def _removing(path: Path) -> Path:
    """Where a replaced store at ``path`` is moved to be deleted."""
    path = real_path(path)
    return path.with_name(f".{path.name}.removing")


def clear_leftovers(path: Path) -> None:
    """Delete what a killed run left next to ``path``: a half-built layout, a replaced store."""
    for leftover in (_building(path), _removing(path)):
        shutil.rmtree(leftover, ignore_errors=True)


def _replace(building: Path, path: Path) -> None:
    """Put the layout ``building`` at ``path`` in place of the store there (read_state has confirmed
    what it is). The old store is moved aside in one rename and back should the second fail, so
    that a run killed or failing at any moment leaves one of the two stores whole at ``path``."""
    aside = _removing(path)
    shutil.rmtree(aside, ignore_errors=True)
    real_path(path).rename(aside)
    try:
        building.rename(real_path(path))
    except BaseException:
        aside.rename(real_path(path))
        raise
    faults.reached("remove")
    shutil.rmtree(aside, ignore_errors=True)


def variable_blocks(grid: Grid, n_point: int, chunks: dict[str, int], n_batches: int) -> dict[str, dict]:
    """``{"chunks", "shards"}`` of each result variable's array in the layout (the grid dims, then its
    own), for a plan of ``n_batches`` batches in ``chunks``."""
    sizes = extra_sizes(n_point)
    inner = chunk_shape(grid.dims, grid.shape, chunks, case_bytes(n_point))
    shards = shard_shape(grid.dims, grid.shape, chunks, n_batches, case_bytes(n_point))
    blocks = {}
    for name, var in VARIABLES.items():
        extra = tuple(sizes[d] for d in var.dims)
        blocks[name] = {
            "chunks": tuple(inner[d] for d in grid.dims) + extra,
            "shards": tuple(shards[d] for d in grid.dims) + extra,
        }
    return blocks


def layout(
    path: Path,
    grid: Grid,
    n_point: int,
    attrs: dict,
    chunks: dict[str, int],
    n_batches: int,
    replace: bool = False,
    fill=None,
) -> None:
    """Write the store's metadata, coordinates and an all-zero ``batch_done``.

    The store is built next to ``path`` and renamed into place, so ``path``
    never holds half a layout; with ``replace``, the store at ``path`` is
    replaced only once the new layout is whole, and kept if it cannot be
    built. ``fill(building)``, if given, writes batches into the layout
    before it is moved into place (the store being extended is still at
    ``path`` then). What a killed run left of an earlier layout or removal
    of this store is deleted first, and nothing is left of a layout that fails.
    """
    building = _building(path)
    clear_leftovers(path)
    shards = shard_shape(grid.dims, grid.shape, chunks, n_batches, case_bytes(n_point))
    ds = template(grid, n_point, attrs, chunks=shards)
    encoding: dict[Hashable, dict] = {
        name: {**blocks, "fill_value": VARIABLES[name].fill_value, "compressors": _compressors()}
        for name, blocks in variable_blocks(grid, n_point, chunks, n_batches).items()
    }
    encoding |= {name: {"compressors": _compressors()} for name in ds.coords}
    try:
        with quiet_zarr():
            ds.to_zarr(building, mode="w", compute=False, zarr_format=3, consolidated=False, encoding=encoding)
            faults.reached("layout")
            group = zarr.open_group(building, mode="r+").create_group(SWEEP_GROUP)
            # One chunk per batch, in shards of FLAG_SHARD: setting a flag replaces that flag's chunk only.
            done = _per_batch(group, "batch_done", n_batches, "int8", 0)
            done.attrs.update({"long_name": "1 once the batch's results are written, else 0", EVERY_CHUNK_STORED: 1})
            made_by = _per_batch(group, "batch_version", n_batches, "int32", -1)
            made_by.attrs.update(
                {"long_name": "the hte-sweep release that wrote the batch, as major * 10000 + minor * 100 + patch"}
            )
            group.attrs[ATTRS_COPY] = dict(zarr.open_group(building, mode="r").attrs)
        consolidate(building)
        if fill is not None:
            fill(building)
        if replace:
            _replace(building, path)
        else:
            building.rename(real_path(path))
    except OSError as exc:
        shutil.rmtree(building, ignore_errors=True)
        raise InputError(f"output: cannot create {str(path)!r}: {exc.strerror or exc}") from None
    except BaseException:
        shutil.rmtree(building, ignore_errors=True)
        raise


def _per_batch(group, name: str, n_batches: int, dtype: str, fill_value: int):
    """An array of one value per batch in the group ``sweep``, a chunk each, in shards of FLAG_SHARD."""
    return group.create_array(
        name,
        shape=(n_batches,),
        chunks=(1,),
        shards=(min(max(n_batches, 1), FLAG_SHARD),),
        dtype=dtype,
        fill_value=fill_value,
        dimension_names=("batch",),
        compressors=_compressors(),
    )


def open_results(path, dask: bool = True):
    """The results dataset of the store at ``path``, lazily: with ``dask``, in dask chunks of the store's
    shards (one file read per dask chunk) rather than its stored chunks (of about 1 MB, several to a
    shard); without, as xarray's lazy arrays."""
    import xarray as xr

    with quiet_zarr():
        ds = xr.open_zarr(path, chunks=None)
    if dask:
        shards = ds["status"].encoding.get("shards") or ds["status"].encoding.get("chunks")
        ds = ds.chunk(dict(zip(ds["status"].dims, shards))) if shards else ds.chunk()
    return with_grid_dims(ds)  # a dataset of ``simulate`` written by xarray may hold scalar grid coordinates


def consolidate(path: Path) -> None:
    with quiet_zarr():
        zarr.consolidate_metadata(path)
