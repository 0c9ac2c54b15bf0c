"""Damage to a store: checksums that fail, chunks and files that are lost, metadata rebuilt.

Internal: not part of the public API (see :mod:`hte_sweep`).

Every chunk is written with a CRC32C checksum after its compression (zarr's
``crc32c`` codec), and so is the index of every shard, so damaged data fails
to decode instead of giving wrong numbers; :func:`damaged_chunks` finds the
chunks (or shard indices) that fail. A resumed run computes the batches of
damaged chunks again (a shard whose index is damaged is deleted first: none
of its chunks can be found), and of chunks lost from the store
(:func:`missing_chunks`). :func:`repair_metadata` mends a damaged or lost
metadata file.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zarr

from hte_sweep.errors import EnvironmentFailure
from hte_sweep.results.variables import VARIABLES
from hte_sweep.store.layout import ATTRS_COPY, BATCH_DONE, EVERY_CHUNK_STORED, SWEEP_GROUP, consolidate, is_vacant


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


def clear_chunk(path: Path, damage: Damage) -> None:
    """Write the fill value over the chunk of ``damage`` (one that fails its checksum, whose batches
    are recorded not done): a write that fills a chunk in part reads it first, and could not."""
    array = zarr.open_array(Path(path), path=damage.array, mode="r+")
    array[tuple(slice(a, b) for a, b in zip(damage.start, damage.stop))] = array.fill_value
