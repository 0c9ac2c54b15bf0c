"""The zarr (format 3) store of a sweep: layout, batch writes, completion record.

Internal: not part of the public API (see :mod:`hte_sweep`).

The layout is written once, from the full grid, before any case runs: the
dataset of :func:`hte_sweep.results.dataset.template` (every case "not computed")
with chunks aligned to the batches, and a group ``sweep`` holding
``batch_done``, one int8 flag per batch in a chunk of its own. A finished
batch is written to its region, then its flag is set; a batch counts as done
only by its flag, never by which chunks exist (zarr skips chunks that hold
only the fill value).

Chunks are stored in shards (zarr's sharding codec): one file holds the
chunks of many batches (:func:`shard_shape`), so a store has a few files per
array instead of one per chunk. Writing a batch rewrites the shards it lies
in: zarr reads the shard, replaces the batch's chunks, keeps the others'
bytes as they were and writes the whole shard again.

A run killed at any moment leaves a store that the next run resumes: the
layout appears at its path complete or not at all, zarr's ``LocalStore``
writes every file (a shard too) to a temporary and renames it into place,
so a shard on disk is always one that was written whole, holding the chunks
of every batch recorded before it; the metadata is written (and
consolidated) once, by the layout, and a batch whose flag is not set is
simply computed and written again.

Every chunk is written with a CRC32C checksum after its compression
(zarr's ``crc32c`` codec), and so is the index of every shard, so damaged
data fails to decode instead of giving wrong numbers; :func:`damaged_chunks`
finds the chunks (or shard indices) that fail. A resumed run computes the
batches of damaged chunks again (a shard whose index is damaged is deleted
first: none of its chunks can be found). One run at a time writes a store:
:func:`writer_lock` holds an OS lock on a file next to it for the whole run.

``xr.open_zarr(path)`` gives the dataset of the schema; the ``sweep`` group
is not part of it.
"""

from __future__ import annotations

import errno
import fcntl
import itertools
import json
import math
import os
import platform
import shutil
import socket
import stat
import warnings
from collections.abc import Hashable
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import cast

import numpy as np
import zarr

from hte_sweep.errors import EnvironmentFailure, InputError
from hte_sweep.results.dataset import template
from hte_sweep.results.variables import STATUS_OK, VARIABLES, extra_sizes
from hte_sweep.study.cases import Grid
from hte_sweep.study.paths import ENVIRONMENT_ERRNOS
from hte_sweep.sweep import faults
from hte_sweep.sweep.plan import Batch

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
    flag_damage: tuple = ()  # Damage of completion flags that fail their checksum (counted not done)


def is_vacant(path: Path) -> bool:
    return not path.exists() or (path.is_dir() and not any(path.iterdir()))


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
        with _quiet_zarr():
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


# --- the metadata files ----------------------------------------------------------------

# The sweep group's attributes keep a copy of the store's (the root's): the root metadata file, which
# also holds the consolidated metadata, can then be rebuilt should it be damaged.
ATTRS_COPY = "store_attributes"


class DamagedStore(EnvironmentFailure):
    """A sweep store whose root metadata file is damaged."""


def _json(file: Path) -> dict | None:
    try:
        data = json.loads(file.read_bytes())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def root_metadata(path: Path) -> dict | None:
    """The root metadata of the store at ``path`` if it is whole: a group with a config hash and
    consolidated metadata; else None."""
    meta = _json(path / "zarr.json")
    if meta is None or meta.get("node_type") != "group" or not isinstance(meta.get("attributes"), dict):
        return None
    consolidated = meta.get("consolidated_metadata")
    if (
        "config_hash" not in meta["attributes"]
        or not isinstance(consolidated, dict)
        or not isinstance(consolidated.get("metadata"), dict)
    ):
        return None
    return meta


def is_sweep_store(path: Path) -> bool:
    """True if ``path`` holds what a sweep store's layout makes besides its root metadata: the flags
    of ``sweep/batch_done`` and the ``status`` array."""
    flags = _array_meta(path, BATCH_DONE)
    return (
        flags is not None
        and EVERY_CHUNK_STORED in flags.get("attributes", {})
        and _array_meta(path, "status") is not None
    )


def _attrs_copy(path: Path) -> dict | None:
    copy = (_json(path / SWEEP_GROUP / "zarr.json") or {}).get("attributes", {}).get(ATTRS_COPY)
    return copy if isinstance(copy, dict) and "config_hash" in copy else None


def describe_root_damage(path: Path, where: str = "zarr.json") -> str:
    """What is wrong with the root metadata of the sweep store at ``path``, and what mends it."""
    if _attrs_copy(path) is not None:
        return f"its metadata file {where} is damaged; the next run rebuilds it"
    return (
        f"its metadata file {where} is damaged and no copy of the store's attributes is kept to "
        "rebuild it; use --overwrite to compute the store again"
    )


def _write_json(file: Path, data: dict) -> None:
    """``file`` replaced whole (a temporary renamed into place), as zarr writes its files."""
    temporary = file.with_name(f".{file.name}.partial")
    temporary.write_text(json.dumps(data, indent=2))
    os.replace(temporary, file)


def repair_metadata(path: Path, key: str = "output", echo=print) -> None:
    """Mend the metadata files of the sweep store at ``path`` (whose writer's lock is held): a
    damaged root metadata file rebuilt from the copy of the store's attributes in ``sweep/zarr.json``
    and the arrays' metadata files, an array's missing or damaged one written again from the
    consolidated metadata. Each is named in a note. A store with neither is left to
    :func:`read_state` (which names it); DamagedStore if an array's metadata cannot be found at all."""
    path = Path(path)
    if is_vacant(path) or not is_sweep_store(path):
        return
    root = root_metadata(path)
    if root is None:
        copy = _attrs_copy(path)
        if copy is None:
            return
        _write_json(path / "zarr.json", {"attributes": copy, "zarr_format": 3, "node_type": "group"})
        consolidate(path)
        echo(
            f"note: the metadata file zarr.json of {str(path)!r} is damaged: rebuilt from the copy of the "
            f"store's attributes in {SWEEP_GROUP}/zarr.json and the arrays' metadata"
        )
        root = root_metadata(path)
        if root is None:  # the rebuilt file cannot be read either: left to the scan that names it
            return
    known = root["consolidated_metadata"]["metadata"]
    for name in sorted(set(VARIABLES) | {BATCH_DONE}):
        if name not in known:
            raise DamagedStore(
                f"{key}: {str(path)!r}: the metadata file {name}/zarr.json is missing (a lost "
                "file) and the store's consolidated metadata does not hold it; use --overwrite "
                "to compute the store again"
            )
    for name, meta in sorted(known.items()):
        if meta.get("node_type") != "array" or _json(path / name / "zarr.json") == meta:
            continue
        file = path / name / "zarr.json"
        what = "missing (a lost file)" if not file.exists() else "damaged"
        file.parent.mkdir(parents=True, exist_ok=True)
        _write_json(file, meta)
        echo(
            f"note: the metadata file {name}/zarr.json of {str(path)!r} is {what}: written again from the "
            "store's consolidated metadata"
        )


# --- chunks, shards and checksums ----------------------------------------------------

# A shard holds the chunks of about this many batches: writing a batch rewrites its shards, so
# a run writes each byte about half this many times over (at page cache speed), for a store of
# a few files per array.
SHARD_BATCHES = 8
MIN_SHARD_CASES = 1 << 14  # below this a shard is small enough to rewrite at every batch
MAX_SHARD_BYTES = 64 << 20  # of the largest variable, before compression
FLAG_SHARD = 1024  # completion flags per shard: a flag set rewrites about 30 kB


def case_bytes(n_point: int) -> int:
    """Bytes of one case in the largest variable, before compression."""
    sizes = extra_sizes(n_point)
    return max(np.dtype(var.dtype).itemsize * math.prod(sizes[d] for d in var.dims) for var in VARIABLES.values())


def shard_shape(dims, shape, chunks: dict[str, int], n_batches: int, case_bytes: int) -> dict[str, int]:
    """The shard of each grid dimension: whole chunks, grown from the last dimension to the first
    until a shard holds about :data:`SHARD_BATCHES` batches' cases (at least
    :data:`MIN_SHARD_CASES`, at most :data:`MAX_SHARD_BYTES` of ``case_bytes`` each).

    >>> shard_shape(("a", "b", "c"), (4, 10, 6), {"a": 1, "b": 1, "c": 3}, 80, 8)
    {'a': 4, 'b': 10, 'c': 6}
    >>> shard_shape(("a", "b", "c"), (4, 1000, 60), {"a": 1, "b": 1, "c": 30}, 1000, 8)
    {'a': 1, 'b': 273, 'c': 60}
    """
    cases = math.prod(shape)
    budget = max(MIN_SHARD_CASES, SHARD_BATCHES * cases / max(n_batches, 1))
    budget = max(1, min(budget, MAX_SHARD_BYTES // max(case_bytes, 1)))
    shard = {d: chunks[d] for d in dims}
    held = math.prod(shard.values())
    for d, n in reversed(tuple(zip(dims, shape))):
        n_chunks = -(-n // chunks[d])
        factor = max(1, min(n_chunks, int(budget // held)))
        # Whole chunks even where that passes the end of the grid: zarr needs a shard to be a
        # multiple of its chunk in every dim, not the array to be a multiple of its shard.
        shard[d] = chunks[d] * factor
        held *= factor
        if factor < n_chunks:
            break
    return shard


# Every chunk of a store is written with a CRC32C checksum after its compression (zarr's crc32c
# codec), and every shard index with one (the sharding codec's default): a damaged file fails
# to decode with "Stored and computed checksum do not match" instead of giving wrong numbers.
def _compressors():
    return [zarr.codecs.ZstdCodec(level=0), zarr.codecs.Crc32cCodec()]


@dataclass(frozen=True, order=True)
class Damage:
    """Stored data that fails its checksum: a chunk, or the index of a shard (whose chunks are
    then all lost), of the array ``array``; ``start``/``stop`` is the region of the array it held."""

    array: str  # e.g. "energy", "sweep/batch_done"
    file: str  # the file, relative to the array: "c/0/0/0/0/0/0"
    chunk: tuple[int, ...] | None  # the chunk's grid coordinates; None for a shard's index
    start: tuple[int, ...]
    stop: tuple[int, ...]
    sharded: bool = False

    def describe(self) -> str:
        """``chunk 0/1/0/0/0/0 in shard c/0/0/0/0/0/0 of variable energy``."""
        of = f"{'variable ' if self.array in VARIABLES else ''}{self.array}"
        if self.chunk is None:
            return f"the index of shard {self.file} of {of}"
        if not self.sharded:
            return f"chunk {self.file} of {of}"
        return f"chunk {'/'.join(map(str, self.chunk))} in shard {self.file} of {of}"


def _crc_ok(data) -> bool:
    import google_crc32c

    return len(data) >= 4 and google_crc32c.value(bytes(data[:-4])) == int.from_bytes(data[-4:], "little")


def _array_meta(path: Path, name: str) -> dict | None:
    """The metadata of the array ``name``: its file's, or (that file missing or damaged) the
    consolidated metadata's."""
    meta = _json(path / name / "zarr.json")
    if meta is None or meta.get("node_type") != "array":
        meta = ((root_metadata(path) or {}).get("consolidated_metadata") or {}).get("metadata", {}).get(name)
    return meta if isinstance(meta, dict) and meta.get("node_type") == "array" else None


def _codec_names(codecs) -> list:
    return [c.get("name") if isinstance(c, dict) else c for c in codecs or ()]


def _chunk_files(path: Path, name: str):
    """The chunk (or shard) files of the array ``name``: (file relative to the array, grid coordinates)."""
    chunks = path / name / "c"
    for file in sorted(chunks.rglob("*")) if chunks.is_dir() else ():
        if not file.is_file() or file.suffix == ".partial":  # a temporary of a write cut short
            continue
        rel = file.relative_to(chunks)
        try:
            yield file, f"c/{rel.as_posix()}", tuple(int(i) for i in rel.parts)
        except ValueError:
            continue


def _inspect(path: Path, name: str):
    """(Damage or None, coordinates, encoded bytes) of every stored chunk of the array ``name``
    written with the crc32c codec: a shard's chunks one by one, found by its index; a shard whose
    index fails its checksum once, with coordinates None."""
    meta = _array_meta(path, name)
    if meta is None:
        return
    shape = tuple(meta["shape"])
    outer = tuple(meta["chunk_grid"]["configuration"]["chunk_shape"])
    codecs = meta.get("codecs", [])
    sharding = codecs[0] if len(codecs) == 1 and _codec_names(codecs) == ["sharding_indexed"] else None
    if sharding is None:
        if _codec_names(codecs)[-1:] != ["crc32c"]:
            return
        for file, rel, coords in _chunk_files(path, name):
            data = file.read_bytes()
            start = tuple(c * s for c, s in zip(coords, outer))
            damage = None if _crc_ok(data) else Damage(name, rel, coords, start, _stop(start, outer, shape))
            yield damage, coords, data
        return
    config = sharding["configuration"]
    inner = tuple(config["chunk_shape"])
    if _codec_names(config.get("codecs"))[-1:] != ["crc32c"]:
        return
    per_shard = tuple(o // i for o, i in zip(outer, inner))
    index_size = 16 * math.prod(per_shard) + 4  # uint64 offset and length per chunk, then its crc32c
    at_start = config.get("index_location", "end") == "start"
    for file, rel, coords in _chunk_files(path, name):
        data = memoryview(file.read_bytes())
        index = data[:index_size] if at_start else data[len(data) - index_size :]
        start = tuple(c * s for c, s in zip(coords, outer))
        if len(data) < index_size or not _crc_ok(index):
            yield Damage(name, rel, None, start, _stop(start, outer, shape), True), None, None
            continue
        entries = np.frombuffer(index[:-4], dtype="<u8").reshape(per_shard + (2,))
        for local in np.ndindex(*per_shard):
            offset, length = (int(v) for v in entries[local])
            if offset == length == 2**64 - 1:  # not stored: the fill value
                continue
            chunk = tuple(c * p + i for c, p, i in zip(coords, per_shard, local))
            first = tuple(c * s for c, s in zip(chunk, inner))
            piece = data[offset : offset + length]
            ok = offset + length <= len(data) and _crc_ok(piece)
            yield (
                (None if ok else Damage(name, rel, chunk, first, _stop(first, inner, shape), True)),
                chunk,
                bytes(piece),
            )


def _stop(start, size, shape) -> tuple[int, ...]:
    return tuple(min(a + s, n) for a, s, n in zip(start, size, shape))


def _array_names(path: Path) -> list[str]:
    """The arrays of the store: those of its metadata files and of its consolidated metadata (which
    names an array whose file is lost)."""
    names = {meta.parent.relative_to(path).as_posix() for meta in path.rglob("zarr.json") if meta.parent != path}
    names |= set(((root_metadata(path) or {}).get("consolidated_metadata") or {}).get("metadata", {}))
    return sorted(names)


def damaged_chunks(path: Path, arrays=None) -> list[Damage]:
    """The chunks and shard indices of the store at ``path`` that fail their CRC32C checksum, in
    sorted order; only those of the arrays named in ``arrays`` if given.

    Reads every chunk file of those arrays (at disk speed; the checksum itself costs about a
    second per 10 GB); arrays written without the crc32c codec are skipped.
    """
    path = Path(path)
    found: list = []
    for name in arrays if arrays is not None else _array_names(path):
        found.extend(damage for damage, _, _ in _inspect(path, name) if damage is not None)
    return sorted(found)


def stored_chunks(path: Path, name: str) -> dict[tuple[int, ...], bytes]:
    """The encoded bytes of every intact stored chunk of the array ``name``, by grid coordinates."""
    return {coords: data for damage, coords, data in _inspect(Path(path), name) if damage is None}


# Set in the attributes of ``batch_done`` by a layout whose batch writes store every chunk, those
# that hold only the fill value included: in such a store a missing chunk of a batch recorded done
# is a lost file. In an earlier store only ``status`` (never the fill value once written) tells.
EVERY_CHUNK_STORED = "every_chunk_stored"


@dataclass(frozen=True, order=True)
class Missing:
    """A chunk of the array ``array`` that a batch recorded done wrote and that is not in the store:
    ``chunk`` (grid coordinates) in the shard ``file``, or the whole shard file if ``shard_lost``."""

    array: str
    file: str
    chunk: tuple[int, ...]
    shard_lost: bool

    def describe(self) -> str:
        of = f"{'variable ' if self.array in VARIABLES else ''}{self.array}"
        if self.shard_lost:
            return f"shard {self.file} of {of}"
        return f"chunk {'/'.join(map(str, self.chunk))} in shard {self.file} of {of}"


def missing_chunks(path: Path, batches, n_grid: int) -> dict[Missing, list[int]]:
    """The result chunks that ``batches`` (those recorded done) wrote and that are not in the store
    at ``path`` (a shard file deleted, say), each with the indices of the batches that wrote it; a
    chunk of a shard whose index fails its checksum is left to :func:`damaged_chunks`."""
    path = Path(path)
    every = zarr.open_array(path, path=BATCH_DONE, mode="r").attrs.get(EVERY_CHUNK_STORED) == 1
    found: dict[Missing, list[int]] = {}
    for name in VARIABLES if every else ["status"]:
        meta = _array_meta(path, name)
        if meta is None:  # a lost metadata file: named by the metadata check
            continue
        outer = tuple(meta["chunk_grid"]["configuration"]["chunk_shape"])
        codecs = meta.get("codecs", [])
        sharded = _codec_names(codecs) == ["sharding_indexed"]
        inner = tuple(codecs[0]["configuration"]["chunk_shape"]) if sharded else outer
        per_shard = tuple(o // i for o, i in zip(outer, inner))
        stored, lost_index = set(), set()
        for damage, coords, _ in _inspect(path, name):
            if coords is None:
                lost_index.add(damage.file)
            else:
                stored.add(coords)
        files = {rel for _, rel, _ in _chunk_files(path, name)}
        for batch in batches:
            ranges = [range(a // i, -(-b // i)) for a, b, i in zip(batch.start, batch.stop, inner)]
            ranges += [range(1)] * (len(inner) - n_grid)
            for chunk in itertools.product(*ranges):
                if chunk in stored:
                    continue
                shard = "c/" + "/".join(str(c // p) for c, p in zip(chunk, per_shard))
                if shard in lost_index:
                    continue
                key = Missing(name, shard, chunk, False) if shard in files else Missing(name, shard, (), True)
                found.setdefault(key, [])
                if batch.index not in found[key]:
                    found[key].append(batch.index)
    return found


def describe_damage(damage: list[Damage], limit: int = 3) -> str:
    """``chunk 0/1/0/0/0/0 in shard c/0/0/0/0/0/0 of variable energy`` (and how many more), for a message."""
    more = f" and {len(damage) - limit} more" if len(damage) > limit else ""
    return ", ".join(d.describe() for d in damage[:limit]) + more


def delete_shard(path: Path, damage: Damage) -> None:
    """Delete the shard file of ``damage`` (one whose index is lost): its region reads as not computed."""
    (Path(path) / damage.array / damage.file).unlink(missing_ok=True)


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


def lock_path(path: Path) -> Path:
    """The lock file of the store at ``path``: next to it, so that it outlives ``--overwrite``."""
    path = real_path(path)
    return path.with_name(f".{path.name}.lock")


# --- the writer's lock -----------------------------------------------------------------


@dataclass(frozen=True)
class Holder:
    """Who holds (or held) a store's lock, as its lock file says."""

    pid: int
    host: str
    since: str
    started: str | None = None  # the process's start time (where known), which a reused pid does not share

    def describe(self) -> str:
        return f"pid {self.pid} on host {self.host}, since {self.since}"

    def is_dead_here(self) -> bool:
        """True if this holder ran on this host and its process is gone (or its pid now belongs to
        a process that started at another time)."""
        if self.host != socket.gethostname():
            return False
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:  # alive, another user's
            pass
        now = process_start(self.pid)
        return self.started is not None and now is not None and now != self.started


def process_start(pid: int) -> str | None:
    """When the process ``pid`` started, as ``<boot id>:<clock ticks since boot>`` (Linux's /proc);
    None where that cannot be known."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as handle:
            fields = handle.read().rsplit(b")", 1)[1].split()
        with open("/proc/sys/kernel/random/boot_id") as handle:
            boot = handle.read().strip()
        return f"{boot}:{int(fields[19])}"  # starttime, the 22nd field of stat
    except (OSError, IndexError, ValueError):
        return None


def _read_holder(fd: int) -> Holder | None:
    try:
        data = json.loads(os.pread(fd, 4096, 0).decode() or "null")
        started = data.get("started")
        return Holder(
            int(data["pid"]), str(data["host"]), str(data["since"]), None if started is None else str(started)
        )
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return None


def _record() -> bytes:
    record = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "since": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    if (started := process_start(os.getpid())) is not None:
        record["started"] = started
    return (json.dumps(record) + "\n").encode()


def _write_holder(fd: int) -> None:
    os.ftruncate(fd, 0)
    os.pwrite(fd, _record(), 0)
    os.fsync(fd)


def _busy(path: Path, key: str, holder: Holder | None, lock: Path) -> InputError:
    who = holder.describe() if holder else "another process"
    return InputError(
        f"{key}: {str(path)!r} is being written by another hte-sweep run ({who}); "
        f"wait for it to end or stop it (its lock: {str(lock)!r})"
    )


@contextmanager
def writer_lock(path: Path, key: str = "output", echo=print):
    """Hold the exclusive lock of the store at ``path`` for the block: one writer at a time.

    The lock is an OS lock (``flock``) on the file :func:`lock_path`, which
    records the holder's pid, host and start time. The kernel releases it
    when its process ends however it ends, so a killed run never blocks the
    next; a record left by such a run is reported and taken over. A second
    writer is refused with a ValueError naming the holder. Where the file
    system has no ``flock`` (some network file systems), the lock file is
    created exclusively instead (:func:`_acquire_exclusive`), and a leftover
    of a process that is gone from this host (its pid free, or taken by a
    process that started at another time) is taken over; one of another host
    has to be deleted by hand. Readers never take the lock.
    """
    lock = lock_path(path)
    try:
        fd, record = _acquire_flock(path, key, lock, echo), None
    except _NoFlock:
        fd, record = None, _acquire_exclusive(path, key, lock, echo)
    try:
        yield
    finally:
        try:
            # While still holding it: a waiting opener then retries on a new file. Without flock,
            # only the file this run made (another run may have taken over a lock thought stale).
            if record is None or lock.read_bytes() == record:
                lock.unlink()
        except OSError:
            pass
        if fd is not None:
            os.close(fd)


class _NoFlock(Exception):
    """The file system of the lock file does not support flock."""


def _open_lock(path: Path, key: str, lock: Path, flags: int) -> int:
    """The lock file opened with ``flags``, never through a symbolic link (which would have the
    record written to whatever it points to); InputError if it is not a regular file."""
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)  # where the store goes
        fd = os.open(lock, flags | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0), 0o644)
    except (FileExistsError, FileNotFoundError):  # another run created or removed it: the caller retries
        raise
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise _not_a_lock(path, key, lock, "a symbolic link") from None
        raise _lock_failure(path, key, lock, exc, "create") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise _not_a_lock(path, key, lock, "not a regular file")
    return fd


def _lock_failure(path: Path, key: str, lock: Path, exc: OSError, what: str) -> Exception:
    """EnvironmentFailure (a full disk, an I/O error) or InputError (the place cannot be written)."""
    kind = EnvironmentFailure if exc.errno in ENVIRONMENT_ERRNOS else InputError
    return kind(f"{key}: cannot {what} the lock file {str(lock)!r} of {str(path)!r}: {exc.strerror or exc}")


def _not_a_lock(path: Path, key: str, lock: Path, what: str) -> InputError:
    return InputError(
        f"{key}: the lock file {str(lock)!r} of {str(path)!r} is {what}; remove it "
        "(it is no hte-sweep lock) and run again"
    )


def _acquire_flock(path: Path, key: str, lock: Path, echo) -> int:
    while True:
        try:
            fd, created = _open_lock(path, key, lock, os.O_RDWR | os.O_CREAT | os.O_EXCL), True
        except FileExistsError:
            try:
                fd, created = _open_lock(path, key, lock, os.O_RDWR), False
            except FileNotFoundError:  # removed by its holder in between
                continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_holder(fd)
            os.close(fd)
            raise _busy(path, key, holder, lock) from None
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL):
                if created:
                    lock.unlink(missing_ok=True)
                raise _NoFlock() from None
            raise
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # the holder removed the file as we opened it: lock the new one
            os.close(fd)
            continue
        left = _read_holder(fd)
        try:
            _write_holder(fd)
        except OSError as exc:  # a full disk: no run holds the lock, so none is left
            lock.unlink(missing_ok=True)
            os.close(fd)
            raise _lock_failure(path, key, lock, exc, "write") from None
        if left is not None:
            echo(
                f"note: taking over the lock of {str(path)!r} that an earlier run left ({left.describe()}; "
                "it is no longer running)"
            )
        return fd


def _acquire_exclusive(path: Path, key: str, lock: Path, echo) -> bytes:
    """The lock file made where the file system has no flock: created whole by ``link()`` of a
    written temporary, which fails if a lock is there. A stale lock is taken over by renaming it
    aside and checking that what was moved is the very record found stale (another run may have
    taken it over in between): otherwise it is put back. Returns the record of the lock made (an
    inode number may be reused at once, a record names its process and time)."""
    for _ in range(10):
        mine, record = lock.with_name(f"{lock.name}.{os.getpid()}.new"), _record()
        try:
            fd = _open_lock(path, key, mine, os.O_RDWR | os.O_CREAT | os.O_TRUNC)
            try:
                os.write(fd, record)
                os.fsync(fd)
            finally:
                os.close(fd)
            os.link(mine, lock)
            return record
        except FileExistsError:
            pass
        except OSError as exc:
            raise _lock_failure(path, key, lock, exc, "write") from None
        finally:
            mine.unlink(missing_ok=True)
        try:
            fd = _open_lock(path, key, lock, os.O_RDONLY)
        except FileNotFoundError:
            continue
        try:
            holder, stale = _read_holder(fd), os.pread(fd, 4096, 0)
        finally:
            os.close(fd)
        if holder is None or not holder.is_dead_here():
            raise _busy(path, key, holder, lock)
        aside = lock.with_name(f"{lock.name}.{os.getpid()}.stale")
        try:
            os.rename(lock, aside)
        except FileNotFoundError:  # taken over and released in between
            continue
        if aside.read_bytes() != stale:  # another run's fresh lock: back where it was
            try:
                os.link(aside, lock)
            except FileExistsError:
                pass
            aside.unlink(missing_ok=True)
            continue
        aside.unlink(missing_ok=True)
        echo(
            f"note: taking over the lock of {str(path)!r} that an earlier run left ({holder.describe()}; "
            "it is no longer running)"
        )
    raise _busy(path, key, None, lock)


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
    """``{"chunks", "shards"}`` of each result variable's array in the layout (the grid dims, then its own)."""
    sizes = extra_sizes(n_point)
    shards = shard_shape(grid.dims, grid.shape, chunks, n_batches, case_bytes(n_point))
    blocks = {}
    for name, var in VARIABLES.items():
        extra = tuple(sizes[d] for d in var.dims)
        blocks[name] = {
            "chunks": tuple(chunks[d] for d in grid.dims) + extra,
            "shards": tuple(shards[d] for d in grid.dims) + extra,
        }
    return blocks


def layout(
    path: Path, grid: Grid, n_point: int, attrs: dict, chunks: dict[str, int], n_batches: int, replace: bool = False
) -> None:
    """Write the store's metadata, coordinates and an all-zero ``batch_done``.

    The store is built next to ``path`` and renamed into place, so ``path``
    never holds half a layout; with ``replace``, the store at ``path`` is
    replaced only once the new layout is whole, and kept if it cannot be
    built. What a killed run left of an earlier layout or removal of this
    store is deleted first, and nothing is left of a layout that fails.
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
        with _quiet_zarr():
            ds.to_zarr(building, mode="w", compute=False, zarr_format=3, consolidated=False, encoding=encoding)
            faults.reached("layout")
            group = zarr.open_group(building, mode="r+").create_group(SWEEP_GROUP)
            # One chunk per flag, in shards of FLAG_SHARD: setting a flag replaces that flag's chunk only.
            done = group.create_array(
                "batch_done",
                shape=(n_batches,),
                chunks=(1,),
                shards=(min(max(n_batches, 1), FLAG_SHARD),),
                dtype="int8",
                fill_value=0,
                dimension_names=("batch",),
                compressors=_compressors(),
            )
            done.attrs.update({"long_name": "1 once the batch's results are written, else 0", EVERY_CHUNK_STORED: 1})
            group.attrs[ATTRS_COPY] = dict(zarr.open_group(building, mode="r").attrs)
        consolidate(building)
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


def write_batch(path: Path, batch: Batch, results: dict[str, np.ndarray], key: str = "output") -> None:
    """Write a finished batch to its region, then record it as done.

    ``status`` is written after the other variables: a reader of the dataset,
    which does not see the flags, can count on the results of every case
    whose status is set. A write that fails (a full disk) raises
    :class:`~hte_sweep.errors.EnvironmentFailure` naming ``key``.
    """
    region = tuple(slice(a, b) for a, b in zip(batch.start, batch.stop))
    # The arrays are written as zarr arrays: the values are stored as they are (every float
    # variable's fill value is NaN, status has none), which is what xarray would write.
    order = [name for name in VARIABLES if name != "status"] + ["status"]
    try:
        # Encoding the inner chunks in batches of 64 instead of one by one takes about a quarter
        # off the write of a batch of some 30 chunks per variable (measured with zarr 3.1.6).
        # Chunks that hold only the fill value are stored too: a missing chunk is then a lost file.
        with _quiet_zarr(), zarr.config.set({"codec_pipeline.batch_size": 64, "array.write_empty_chunks": True}):
            group = zarr.open_group(path, mode="r+")
            for name in order:
                cast(zarr.Array, group[name])[region] = np.asarray(results[name], dtype=VARIABLES[name].dtype)
            faults.reached("write")
            cast(zarr.Array, group[BATCH_DONE])[batch.index] = 1
    except OSError as exc:  # a full disk, a lost mount: the batch is not recorded, a resume writes it
        raise EnvironmentFailure(
            f"{key}: cannot write batch {batch.index} to {str(path)!r}: {exc.strerror or exc}"
        ) from None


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


def consolidate(path: Path) -> None:
    with _quiet_zarr():
        zarr.consolidate_metadata(path)
