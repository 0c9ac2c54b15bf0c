"""The zarr store of a sweep: layout, regions, completion flags, schema as read by xarray."""

import json
import math
import re
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import zarr
from click.testing import CliRunner
from zarr.storage import LocalStore

from hte_sweep.cli import main
from hte_sweep.results.variables import KINDS, STATUS_NOT_COMPUTED, STATUS_OK, VARIABLES
from hte_sweep.store.batches import read_state, write_batch, write_batches
from hte_sweep.store.integrity import damaged_chunks, stored_chunks
from hte_sweep.store.layout import layout
from hte_sweep.store.lock import lock_path, writer_lock
from hte_sweep.study.cases import GRID_DIMS
from hte_sweep.study.config import load, parse
from hte_sweep.sweep.runner import make_plan, store_attrs

from .conftest import TINY_SWEEP


def laid_out(config):
    sweep = load(config)
    plan = make_plan(sweep, amplitude_scaling=True)
    layout(sweep.output, sweep.grid, sweep.n_point, store_attrs(sweep, True), plan.chunks, len(plan.batches))
    return sweep, plan


def test_layout_reads_as_not_computed_in_chunks_of_whole_plan_chunks(write_config):
    sweep, plan = laid_out(write_config(batch_size=4))
    ds = xr.open_zarr(sweep.output)
    assert json.loads((sweep.output / "zarr.json").read_text())["zarr_format"] == 3
    assert bool((ds.status == STATUS_NOT_COMPUTED).all())
    for name, var in VARIABLES.items():
        extra, dtype = var.dims, var.dtype
        assert ds[name].dims == GRID_DIMS + extra and ds[name].dtype == dtype
        assert ds[name].attrs["units"] == var.units
        stored = ds[name].encoding["chunks"]
        assert stored[len(GRID_DIMS) :] == ds[name].shape[len(GRID_DIMS) :]
        assert all(c % plan.chunks[d] == 0 or c >= n for c, d, n in zip(stored, GRID_DIMS, ds[name].shape))
        if dtype == np.float64:
            assert bool(ds[name].isnull().all())
    flags = zarr.open_array(sweep.output / "sweep" / "batch_done", mode="r")
    assert flags.shape == (len(plan.batches),) and flags.chunks == (1,) and not flags[:].any()
    assert not list(sweep.output.parent.glob(".*partial"))


def test_a_written_batch_fills_its_region_and_its_flag_only(write_config):
    sweep, plan = laid_out(write_config(batch_size=4))
    batch = plan.batches[1]
    results = {}
    for name, var in VARIABLES.items():
        shape = batch.shape + tuple({"kind": 3, "point": sweep.n_point}[d] for d in var.dims)
        results[name] = np.full(shape, STATUS_OK if var.dtype == np.int8 else 1.5, dtype=var.dtype)
    write_batch(sweep.output, batch, results)
    ds = xr.open_zarr(sweep.output)
    inside = ds.isel(batch.region())
    assert bool((inside.status == STATUS_OK).all()) and bool((inside.energy == 1.5).all())
    written = np.zeros(sweep.grid.shape, bool)
    written[tuple(batch.region().values())] = True
    assert bool((ds.status.values[~written] == STATUS_NOT_COMPUTED).all())
    assert np.isnan(ds.work.values[~written]).all()
    state = read_state(sweep.output)
    assert state.done.tolist() == [b.index == batch.index for b in plan.batches]


def test_a_batch_is_written_results_first_then_status_then_flag(write_config, monkeypatch):
    # A reader of the dataset that finds a case's status set must find its results written,
    # and a resumed run that finds a batch's flag set must find the whole batch.
    sweep, plan = laid_out(write_config(batch_size=4))
    batch = plan.batches[0]
    results = {
        name: np.ones(batch.shape + tuple({"kind": 3, "point": sweep.n_point}[d] for d in var.dims), var.dtype)
        for name, var in VARIABLES.items()
    }
    written = []
    set_key = LocalStore.set

    async def recording_set(self, key, value):
        written.append(key.split("/")[0])
        return await set_key(self, key, value)

    monkeypatch.setattr(LocalStore, "set", recording_set)
    write_batch(sweep.output, batch, results)
    assert set(written) == set(VARIABLES) | {"sweep"}
    first_status = written.index("status")
    last_status = len(written) - 1 - written[::-1].index("status")
    assert set(written[:first_status]) == set(VARIABLES) - {"status"}
    # After the status, the sweep group alone: the release that wrote the batch, then its flag.
    assert set(written[first_status : last_status + 1]) == {"status"} and set(written[last_status + 1 :]) == {"sweep"}


def batch_results(sweep, batch, seed):
    """Results of ``batch`` that differ from case to case (and from batch to batch)."""
    rng = np.random.default_rng(seed)
    results = {}
    for name, var in VARIABLES.items():
        shape = batch.shape + tuple({"kind": 3, "point": sweep.n_point}[d] for d in var.dims)
        results[name] = (rng.integers(0, 3, shape) if var.dtype == np.int8 else rng.random(shape)).astype(var.dtype)
    return results


@pytest.mark.slow
@pytest.mark.parametrize("chosen", [slice(None), slice(None, None, 2), slice(1, None, 3)])
def test_batches_written_together_equal_batches_written_one_by_one(write_config, chosen):
    # Every batch, every other (boxes the batches do not fill: the rest is read and kept), every third.
    together, plan = laid_out(write_config("together", batch_size=2))
    alone, _ = laid_out(write_config("alone", batch_size=2))
    finished = [(b, batch_results(together, b, b.index)) for b in plan.batches[chosen]]
    assert len(finished) > 2
    for batch, results in finished:
        write_batch(alone.output, batch, results)
    write_batches(together.output, finished)
    a, b = xr.open_zarr(together.output), xr.open_zarr(alone.output)
    for name in VARIABLES:
        assert a[name].values.tobytes() == b[name].values.tobytes(), name
    assert read_state(together.output).done.tolist() == read_state(alone.output).done.tolist()


def test_what_read_state_accepts(tmp_path):
    assert read_state(tmp_path / "absent.zarr") is None
    (tmp_path / "empty").mkdir()
    assert read_state(tmp_path / "empty") is None
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "a.txt").write_text("x")
    with pytest.raises(ValueError, match=r"^output: .* is not an hte-sweep store"):
        read_state(tmp_path / "notes")
    zarr.open_group(tmp_path / "plain.zarr", mode="w", zarr_format=3).attrs["title"] = "someone else's"
    with pytest.raises(ValueError, match=r"^output: .* not an hte-sweep store"):
        read_state(tmp_path / "plain.zarr")


ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_store_of_a_run_has_the_schema_and_provenance(write_config, dask_scheduler):
    config = write_config("schema")
    result = CliRunner().invoke(main, ["run", str(config), "--scheduler", dask_scheduler])
    assert result.exit_code == 0, result.output
    assert f"running on a scheduler {dask_scheduler}; dashboard http" in result.stdout
    assert "done: 32 cases; " in result.stdout and "case-steps/s; store " in result.stdout
    sweep = load(config)
    root = json.loads((sweep.output / "zarr.json").read_text())
    assert "consolidated_metadata" in root
    ds = xr.open_zarr(sweep.output, consolidated=True)
    assert set(ds.data_vars) == set(VARIABLES)  # the completion flags stay in their own group
    assert dict(ds.sizes) == {
        "model": 2,
        "direction": 2,
        "forcing": 1,
        "frequency": 2,
        "amplitude": 2,
        "tool_mass": 2,
        "kind": 3,
        "point": 3,
    }
    for dim in ("frequency", "amplitude", "tool_mass"):
        assert ds[dim].values.tolist() == TINY_SWEEP[dim]
    assert ds.model.values.tolist() == TINY_SWEEP["models"] and ds.kind.values.tolist() == list(KINDS)
    assert bool((ds.status == STATUS_OK).all())
    attrs = ds.attrs
    assert attrs["config_text"] == config.read_text()
    assert attrs["config_hash"] == sweep.config_hash and attrs["config_name"] == "schema"
    assert attrs["integrator"] == "rk4" and attrs["duration"] == 0.5 and attrs["amplitude_scaling"] == 1
    assert "zarr 3." in attrs["dependency_versions"] and "numba " in attrs["dependency_versions"]
    assert attrs["hte_sweep_version"]
    datetime.fromisoformat(attrs["created"])
    assert zarr.open_array(sweep.output / "sweep" / "batch_done", mode="r")[:].all()


def test_the_sweep_and_store_examples(write_config, dask_scheduler, tmp_path, monkeypatch, capsys):
    from .docs_text import python_blocks, section, yaml_blocks

    (example_config,) = yaml_blocks(section("sweep"))
    assert parse(example_config, name="grid").grid.shape == (2, 3, 1, 18, 4, 8)
    monkeypatch.chdir(tmp_path)
    config = write_config("grid", output="results/grid.zarr")
    assert CliRunner().invoke(main, ["run", str(config), "--scheduler", dask_scheduler]).exit_code == 0
    (code,) = python_blocks(section("store"))
    exec(compile(code, "docs (store)", "exec"), {})
    assert "duration: 0.5" in capsys.readouterr().out


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs a procfs, where nothing can be created")
def test_a_store_that_cannot_be_created_is_a_one_line_error():
    from hte_sweep.study.cases import Grid

    grid = Grid(["iso10068_2012_model1"], ["x"], [30.0], [1.0], [1.0])
    with pytest.raises(ValueError, match=r"^output: cannot create '/proc/hte-sweep-test.zarr': "):
        layout(Path("/proc/hte-sweep-test.zarr"), grid, 2, {}, dict.fromkeys(GRID_DIMS, 1), 1)


# --- one writer at a time --------------------------------------------------------------


def dead_pid() -> int:
    """The pid of a process that has ended (and been reaped)."""
    import subprocess
    import sys

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_a_second_writer_is_refused_naming_the_holder_and_readers_need_no_lock(write_config):
    import os

    sweep, _ = laid_out(write_config())
    with writer_lock(sweep.output, "--out", echo=pytest.fail):
        lock = lock_path(sweep.output)
        holder = json.loads(lock.read_text())
        assert holder["pid"] == os.getpid()
        with pytest.raises(
            ValueError,
            match=rf"^--out: '{re.escape(str(sweep.output))}' is being written by another "
            rf"hte-sweep run \(pid {os.getpid()} on host [^ ]+, since 20",
        ):
            with writer_lock(sweep.output, "--out"):
                pass
        assert bool((xr.open_zarr(sweep.output).status == STATUS_NOT_COMPUTED).all())  # lock-free reader
        assert read_state(sweep.output) is not None
    assert not lock.exists()  # released: nothing is left next to the store
    with writer_lock(sweep.output, echo=pytest.fail):
        pass


def test_a_lock_left_by_a_killed_run_is_taken_over_with_a_note(write_config):
    import socket

    sweep, _ = laid_out(write_config())
    lock = lock_path(sweep.output)
    pid = dead_pid()
    lock.write_text(json.dumps({"pid": pid, "host": socket.gethostname(), "since": "2026-01-01T00:00:00+00:00"}))
    notes = []
    with writer_lock(sweep.output, echo=notes.append):
        assert json.loads(lock.read_text())["pid"] != pid
    assert notes == [
        f"note: taking over the lock of '{sweep.output}' that an earlier run left (pid {pid} on "
        f"host {socket.gethostname()}, since 2026-01-01T00:00:00+00:00; it is no longer running)"
    ]


def test_without_flock_the_lock_file_is_created_exclusively(write_config, monkeypatch):
    import errno
    import fcntl
    import socket

    def no_flock(fd, operation):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", no_flock)
    sweep, _ = laid_out(write_config())
    lock = lock_path(sweep.output)
    with writer_lock(sweep.output):
        with pytest.raises(ValueError, match=r"is being written by another hte-sweep run \(pid \d+ on host"):
            with writer_lock(sweep.output):
                pass
    assert not lock.exists()
    # A record of a process gone from this host is taken over; one of another host is not.
    lock.write_text(json.dumps({"pid": dead_pid(), "host": socket.gethostname(), "since": "then"}))
    notes = []
    with writer_lock(sweep.output, echo=notes.append):
        pass
    assert len(notes) == 1 and "no longer running" in notes[0]
    lock.write_text(json.dumps({"pid": 1, "host": "elsewhere.example", "since": "then"}))
    with pytest.raises(ValueError, match=r"\(pid 1 on host elsewhere.example, since then\); wait for it"):
        with writer_lock(sweep.output):
            pass


@pytest.mark.slow
@pytest.mark.parametrize("options", [(), ("--overwrite",)], ids=["resume", "overwrite"])
def test_a_second_run_on_a_store_being_written_is_refused_and_the_first_completes(
    options, tmp_path, tmp_path_factory, killable_reference, dask_scheduler
):
    from hte_sweep.store.faults import PAUSE_VARIABLE

    from .reliability import (
        HTE_SWEEP,
        KILLABLE_NAME,
        assert_same_store,
        batches_done,
        run_sweep,
        started,
        wait_until,
        write_killable_config,
    )

    out = tmp_path / f"{KILLABLE_NAME}.zarr"
    release = tmp_path_factory.mktemp("release") / "go"
    command = ("run", write_killable_config(tmp_path), "--out", out, "--scheduler", dask_scheduler)
    # The first run holds at its first batch write until the second run has been refused.
    with started(HTE_SWEEP + command, env={PAUSE_VARIABLE: f"write:{release}"}) as first:
        wait_until(lambda: (out / "zarr.json").exists(), first, what="the store's layout")
        code, stdout, stderr = run_sweep(*command, *options, timeout=60)
        assert first.running() and not batches_done(out).any()
        release.touch()
        assert code == 2 and stdout == "", (stdout, stderr)
        assert re.fullmatch(
            rf"error: --out: '{re.escape(str(out))}' is being written by another hte-sweep run "
            rf"\(pid {first.pid} on host [^ ]+, since [^)]+\); wait for it to end or stop it "
            r"\(its lock: '.*'\)\n",
            stderr,
        ), stderr
        code, stdout, stderr = first.finish(180)
    assert code == 0, stderr
    assert "done: 48 cases;" in stdout
    assert_same_store(out, killable_reference)
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{KILLABLE_NAME}.yaml", f"{KILLABLE_NAME}.zarr"]


# --- checksums -------------------------------------------------------------------------


def flip_a_byte(path: Path, at: int | None = None) -> None:
    """Flip a bit of the byte at ``at`` (default: the middle one) of the file at ``path``."""
    data = bytearray(path.read_bytes())
    data[len(data) // 2 if at is None else at] ^= 0x10
    path.write_bytes(bytes(data))


def the_file_of(store_path: Path, name: str) -> Path:
    """The first chunk or shard file of ``name``: for a result, that of the first grid point."""
    return sorted(p for p in (store_path / name / "c").rglob("*") if p.is_file())[0]


def damage_a_chunk(store_path: Path, name: str) -> tuple[str, str]:
    """Flip a byte inside the first stored chunk of ``name`` (found by its bytes in its shard file):
    the chunk's coordinates ``i/j/...`` and its shard file ``c/...``."""
    coords, data = sorted(stored_chunks(store_path, name).items())[0]
    shard = the_file_of(store_path, name)
    offset = shard.read_bytes().find(data)
    assert offset >= 0
    flip_a_byte(shard, offset + len(data) // 2)
    return "/".join(map(str, coords)), shard.relative_to(store_path / name).as_posix()


@pytest.fixture(scope="module")
def finished_killable(tmp_path_factory, dask_scheduler):
    """A finished store of the reliability tests' sweep; each test copies it."""
    from .reliability import KILLABLE_NAME, run_sweep, write_killable_config

    directory = tmp_path_factory.mktemp("finished")
    out = directory / f"{KILLABLE_NAME}.zarr"
    code, _, err = run_sweep("run", write_killable_config(directory), "--out", out, "--scheduler", dask_scheduler)
    assert code == 0, err
    return out


def copy_of(store_path: Path, tmp_path: Path) -> Path:
    import shutil

    from .reliability import write_killable_config

    target = tmp_path / store_path.name
    shutil.copytree(store_path, target)
    write_killable_config(tmp_path)
    return target


def codec_names(codecs) -> list[str]:
    return [c["name"] for c in codecs]


@pytest.mark.slow
def test_every_chunk_and_shard_index_carries_a_crc32c_checksum(finished_killable):
    sharded = set()
    for meta in finished_killable.rglob("zarr.json"):
        info = json.loads(meta.read_text())
        if info.get("node_type") != "array":
            continue
        codecs = info["codecs"]
        if codec_names(codecs) == ["sharding_indexed"]:
            sharded.add(meta.parent.relative_to(finished_killable).as_posix())
            codecs, index = codecs[0]["configuration"]["codecs"], codecs[0]["configuration"]["index_codecs"]
            assert codec_names(index)[-1] == "crc32c", meta
        assert codec_names(codecs)[-2:] == ["zstd", "crc32c"], meta
    assert sharded == set(VARIABLES) | {"sweep/batch_done", "sweep/batch_version"}  # coordinates: one chunk each
    assert damaged_chunks(finished_killable) == []


def count_files(path: Path) -> int:
    return sum(1 for p in path.rglob("*") if p.is_file())


@pytest.mark.slow
@pytest.mark.parametrize("config", ["seed", "grid"])
def test_a_store_has_a_few_tens_of_files(config, tmp_path):
    # Every batch of the repository's configs written (with made-up results), as a run does.
    sweep = load(ROOT / "configs" / f"{config}.yaml", out=tmp_path / f"{config}.zarr")
    plan = make_plan(sweep, amplitude_scaling=True)
    layout(sweep.output, sweep.grid, sweep.n_point, store_attrs(sweep, True), plan.chunks, len(plan.batches))
    for batch in plan.batches:
        write_batch(sweep.output, batch, made_up_results(batch, sweep.n_point))
    n_arrays = len(list(sweep.output.rglob("zarr.json")))
    assert (config == "grid") == (len(plan.batches) > 10)
    assert count_files(sweep.output) <= 2 * n_arrays <= 50  # metadata and one shard (or chunk) each
    assert bool((xr.open_zarr(sweep.output).status == STATUS_OK).all())
    assert read_state(sweep.output).done.all()


def made_up_results(batch, n_point: int, value: float = 1.5) -> dict[str, np.ndarray]:
    results = {}
    for name, var in VARIABLES.items():
        shape = batch.shape + tuple({"kind": 3, "point": n_point}[d] for d in var.dims)
        results[name] = np.full(shape, STATUS_OK if var.dtype == np.int8 else value, dtype=var.dtype)
    return results


@pytest.mark.slow
@pytest.mark.parametrize("name", ["energy", "status", "sweep/batch_done"])
def test_a_damaged_chunk_is_named_by_report_and_plot(name, finished_killable, tmp_path):
    damaged = copy_of(finished_killable, tmp_path)
    coords, shard = damage_a_chunk(damaged, name)
    (found,) = damaged_chunks(damaged)
    assert (found.array, found.file, "/".join(map(str, found.chunk))) == (name, shard, coords)
    if name == "sweep/batch_done":
        return  # no reader of the dataset reads the flags
    for command in (
        ["report", str(damaged), "--at", "frequency=20", "amplitude=100", "tool_mass=2"],
        [
            "plot",
            str(damaged),
            "--out",
            str(tmp_path / "figures"),
            "--at",
            "frequency=20",
            "amplitude=100",
            "tool_mass=2",
        ],
    ):
        result = CliRunner().invoke(main, command)
        assert result.exit_code == 1, result.output
        assert isinstance(result.exception, SystemExit)
        assert result.stderr == (
            f"error: STORE: {damaged}: chunk {coords} in shard {shard} of variable {name} fails "
            "its checksum (a damaged file); running the store's sweep again computes it anew\n"
        )


@pytest.mark.slow
def test_a_damaged_shard_index_is_named_by_report(finished_killable, tmp_path):
    damaged = copy_of(finished_killable, tmp_path)
    shard = the_file_of(damaged, "energy")
    flip_a_byte(shard, shard.stat().st_size - 10)  # the index is at the end of the shard
    file = shard.relative_to(damaged / "energy").as_posix()
    (found,) = damaged_chunks(damaged)
    assert (found.array, found.file, found.chunk) == ("energy", file, None)
    result = CliRunner().invoke(main, ["report", str(damaged), "--at", "frequency=20", "amplitude=100", "tool_mass=2"])
    assert result.exit_code == 1, result.output
    assert result.stderr == (
        f"error: STORE: {damaged}: the index of shard {file} of variable energy fails its "
        "checksum (a damaged file); running the store's sweep again computes it anew\n"
    )


@pytest.mark.parametrize("masses", [3, 4000])
def test_a_stored_chunk_holds_about_a_megabyte_or_the_whole_grid(write_config, masses):
    config = write_config(
        batch_size=2, frequency={"third_octave": [10, 500]}, tool_mass={"start": 1, "stop": 8, "num": masses}
    )
    sweep, plan = laid_out(config)
    ds = xr.open_zarr(sweep.output)
    largest = max(VARIABLES, key=lambda name: ds[name].nbytes)
    stored = ds[largest].encoding["chunks"]
    chunk_bytes = math.prod(min(c, n) for c, n in zip(stored, ds[largest].shape)) * ds[largest].dtype.itemsize
    assert chunk_bytes >= min(1e6, ds[largest].nbytes)
    assert chunk_bytes < 4 << 20
    assert len(plan.batches) > 1  # and batches share the chunks
    shards = ds[largest].encoding["shards"]
    assert all(s % c == 0 for s, c in zip(shards, stored))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["energy", "status", "work", "sweep/batch_done"])
def test_a_resumed_run_names_a_damaged_chunk_and_computes_its_batches_again(
    name, finished_killable, tmp_path, killable_reference, dask_scheduler
):
    from hte_sweep.study.config import load
    from hte_sweep.sweep.runner import make_plan

    from .reliability import KILLABLE_NAME, assert_same_store, run_sweep

    damaged = copy_of(finished_killable, tmp_path)
    coords, shard = damage_a_chunk(damaged, name)
    (damage,) = damaged_chunks(damaged)
    config = tmp_path / f"{KILLABLE_NAME}.yaml"
    plan = make_plan(load(config, out=damaged), amplitude_scaling=True)
    n_batches = len(plan.batches)
    code, out, err = run_sweep("run", config, "--out", damaged, "--scheduler", dask_scheduler)
    assert code == 0, err
    if name == "sweep/batch_done":
        assert (
            f"note: the completion flag of batch {coords} fails its checksum (a damaged file): the batch is "
            "computed again"
        ) in out
        redone = 1
    else:
        assert re.search(
            rf"note: chunk {coords} in shard {shard} of variable {name} fails its checksum \(a damaged "
            r"file\): (batch \d+ is|batches [\d, -]+ are) computed again\n",
            out,
        ), out
        n_grid = len(GRID_DIMS)
        redone = sum(
            all(a < z and lo < b for a, b, lo, z in zip(batch.start, batch.stop, damage.start[:n_grid], damage.stop))
            for batch in plan.batches
        )
    if redone < n_batches:
        assert f"resuming: {n_batches - redone} of {n_batches} batches" in out
    else:  # a store of one stored chunk
        assert "resuming:" not in out
    assert damaged_chunks(damaged) == []
    assert_same_store(damaged, killable_reference)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["energy", "sweep/batch_done"])
def test_a_resumed_run_computes_the_batches_of_a_shard_whose_index_is_damaged_again(
    name, finished_killable, tmp_path, killable_reference, dask_scheduler
):
    from .reliability import KILLABLE_NAME, assert_same_store, run_sweep

    damaged = copy_of(finished_killable, tmp_path)
    shard = the_file_of(damaged, name)
    flip_a_byte(shard, shard.stat().st_size - 10)
    file = shard.relative_to(damaged / name).as_posix()
    n_batches = len(read_state(damaged).done)
    code, out, err = run_sweep(
        "run", tmp_path / f"{KILLABLE_NAME}.yaml", "--out", damaged, "--scheduler", dask_scheduler
    )
    assert code == 0, err
    if name == "sweep/batch_done":
        assert (
            f"note: the index of shard {file} of sweep/batch_done fails its checksum (a damaged file): the "
            f"completion flags of batches 0-{n_batches - 1} are lost, those batches are computed again\n"
        ) in out
    else:  # the sweep's one shard of energy holds every batch
        assert (
            f"note: the index of shard {file} of variable energy fails its checksum (a damaged file): batches "
            f"0-{n_batches - 1} are computed again\n"
        ) in out
    assert "resuming" not in out and "done: 48 cases;" in out
    assert damaged_chunks(damaged) == []
    assert_same_store(damaged, killable_reference)


@pytest.mark.slow
def test_repair_recomputes_only_the_batches_of_a_damaged_shard(write_config, monkeypatch):
    from hte_sweep.sweep import runner

    monkeypatch.setattr("hte_sweep.store.layout.MIN_SHARD_CASES", 1)
    monkeypatch.setattr("hte_sweep.store.layout.SHARD_BATCHES", 2)
    monkeypatch.setattr("hte_sweep.store.layout.FLAG_SHARD", 4)
    monkeypatch.setattr("hte_sweep.store.layout.CHUNK_BYTES", 1)  # a stored chunk per chunk of the plan
    sweep, plan = laid_out(write_config(batch_size=1))
    for batch in plan.batches:
        write_batch(sweep.output, batch, made_up_results(batch, sweep.n_point, value=float(batch.index)))
    shards = sorted(p for p in (sweep.output / "energy" / "c").rglob("*") if p.is_file())
    assert len(shards) > 2 and len(list((sweep.output / "sweep" / "batch_done" / "c").iterdir())) > 1
    energy = xr.open_zarr(sweep.output).energy.values
    # A chunk inside one shard, the index of another.
    coords, _ = damage_a_chunk(sweep.output, "work")
    flip_a_byte(shards[-1], shards[-1].stat().st_size - 10)
    damage = damaged_chunks(sweep.output)
    assert [(d.array, d.chunk is None) for d in damage] == [("energy", True), ("work", False)]
    in_shard = [
        b.index
        for b in plan.batches
        if all(a < z and lo < b_ for a, b_, lo, z in zip(b.start, b.stop, damage[0].start, damage[0].stop))
    ]
    in_chunk = [
        b.index
        for b in plan.batches
        if all(
            a <= c < z
            for a, c, z in zip(b.start, (int(i) * plan.chunks[d] for i, d in zip(coords.split("/"), GRID_DIMS)), b.stop)
        )
    ]
    assert 0 < len(in_shard) < len(plan.batches) and len(in_chunk) == 1
    notes = []
    done = runner.repair(sweep, plan, read_state(sweep.output), notes.append)
    assert sorted(np.flatnonzero(~done)) == sorted(set(in_shard) | set(in_chunk))
    assert len(notes) == 2 and not shards[-1].exists()  # deleted: nothing of it can be read
    assert read_state(sweep.output).done.tolist() == done.tolist()
    ds = xr.open_zarr(sweep.output)
    for batch in plan.batches:  # the batches kept read as written
        if done[batch.index]:
            np.testing.assert_array_equal(ds.energy.isel(batch.region()).values, energy[tuple(batch.region().values())])
    for batch in plan.batches:
        if not done[batch.index]:
            write_batch(sweep.output, batch, made_up_results(batch, sweep.n_point, value=float(batch.index)))
    assert damaged_chunks(sweep.output) == []
    np.testing.assert_array_equal(xr.open_zarr(sweep.output).energy.values, energy)


@pytest.mark.slow
def test_a_damaged_coordinate_refuses_the_resume_in_one_line(finished_killable, tmp_path, dask_scheduler):
    from .reliability import KILLABLE_NAME, run_sweep

    damaged = copy_of(finished_killable, tmp_path)
    flip_a_byte(the_file_of(damaged, "frequency"))
    code, out, err = run_sweep(
        "run", tmp_path / f"{KILLABLE_NAME}.yaml", "--out", damaged, "--scheduler", dask_scheduler
    )
    assert code == 1 and out == "", out
    assert err == (
        f"error: --out: '{damaged}': chunk c/0 of frequency fails its checksum (a damaged file); use "
        "--overwrite to compute the store again\n"
    )
    report = CliRunner().invoke(main, ["report", str(damaged)])
    assert report.exit_code == 1
    assert report.stderr.startswith(f"error: STORE: {damaged}: chunk c/0 of frequency fails its checksum")


@pytest.mark.slow
def test_a_full_disk_during_a_batch_write_is_one_line_and_the_run_resumes(write_config, dask_scheduler, monkeypatch):
    import errno

    config = write_config(batch_size=4)
    sweep = load(config)
    set_key = LocalStore.set
    writes = []

    async def filling_up(self, key, value):  # the first results written find the disk full
        if key.startswith("work/c/"):
            writes.append(key)
            if len(writes) > 0:
                raise OSError(errno.ENOSPC, "No space left on device")
        return await set_key(self, key, value)

    monkeypatch.setattr(LocalStore, "set", filling_up)
    result = CliRunner().invoke(main, ["run", str(config), "--scheduler", dask_scheduler])
    assert result.exit_code == 1, result.output
    assert isinstance(result.exception, SystemExit)
    assert re.fullmatch(
        rf"error: output: cannot write (batch \d+|\d+ batches \(\d+ to \d+\)) to '{re.escape(str(sweep.output))}': No space left "
        r"on device; \d+ of 32 cases are in the store, run the same command again to resume\n",
        result.stderr,
    ), result.stderr
    monkeypatch.undo()
    resumed = CliRunner().invoke(main, ["run", str(config), "--scheduler", dask_scheduler])
    assert resumed.exit_code == 0, resumed.output
    assert "done: 32 cases" in resumed.stdout
    assert bool((xr.open_zarr(sweep.output).status == STATUS_OK).all())
