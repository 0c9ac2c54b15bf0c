"""What a store survives: every grid's layout, a replacement that fails, lost or damaged files, and the
writer's lock against links, races and reused pids."""

import errno
import itertools
import re

import pytest
import xarray as xr
import zarr
from click.testing import CliRunner

from hte_sweep.cli import main
from hte_sweep.results.variables import VARIABLES, extra_sizes
from hte_sweep.store.batches import read_state
from hte_sweep.store.integrity import damaged_chunks
from hte_sweep.store.layout import variable_blocks
from hte_sweep.store.lock import Holder, lock_path, process_start, writer_lock
from hte_sweep.study.config import load, parse
from hte_sweep.sweep.runner import make_plan

from .conftest import MODEL1, MODEL2
from .reliability import tree_digest

# --- the layout of any grid --------------------------------------------------------------

# A block of tool masses that does not divide their number (ceil(n / pieces)) used to give a shard
# of the whole axis, which zarr refuses as not a multiple of its chunk.
SCAN = list(itertools.product(("30", "{third_octave: [10, 500]}"), (2, 3, 5, 7, 8, 13, 20, 50, 100), (8, 64, 256)))


def scan_config(frequency: str, masses: int, batch_size: int) -> str:
    return (
        f"models: [{MODEL1}, {MODEL2}]\ndirections: [x, y, z]\nfrequency: {frequency}\namplitude: 100\n"
        f"tool_mass: {{start: 1, stop: 8, num: {masses}}}\nduration: 1\nbatch_size: {batch_size}\n"
    )


@pytest.mark.slow
def test_zarr_takes_the_layout_of_every_grid_of_a_scan():
    refused = []
    for frequency, masses, batch_size in SCAN:
        sweep = parse(scan_config(frequency, masses, batch_size), name="scan")
        plan = make_plan(sweep, amplitude_scaling=True)
        grid = sweep.grid
        blocks = variable_blocks(grid, sweep.n_point, plan.chunks, len(plan.batches))
        sizes = extra_sizes(sweep.n_point)
        for name, var in VARIABLES.items():
            extra = tuple(sizes[d] for d in var.dims)
            try:  # zarr's own check of a sharded array
                zarr.create_array(
                    zarr.storage.MemoryStore(),
                    shape=grid.shape + extra,
                    dtype=var.dtype,
                    chunks=blocks[name]["chunks"],
                    shards=blocks[name]["shards"],
                )
            except ValueError as exc:
                refused.append((frequency, masses, batch_size, name, str(exc)))
                break
    assert refused == []


ISSUE_GRID = f"""\
models: [{MODEL1}, {MODEL2}]
directions: [x, y, z]
frequency: {{third_octave: [10, 500]}}
amplitude: 100
tool_mass: [2, 5, 8]
duration: 1
batch_size: 8
"""


def test_validate_lays_out_a_grid_whose_tool_mass_block_does_not_divide_it(tmp_path):
    config = tmp_path / "grid.yaml"
    config.write_text(ISSUE_GRID)
    result = CliRunner().invoke(main, ["validate", str(config), "--out", str(tmp_path / "v.zarr")])
    assert result.exit_code == 0, result.output
    assert "output: " in result.stdout
    sweep = load(config, out=tmp_path / "v.zarr")
    plan = make_plan(sweep, amplitude_scaling=True)
    assert sweep.grid.shape[-1] % plan.chunks["tool_mass"] != 0  # the case that was refused


HARMONIC = dict(integrator="harmonic", duration=1)


@pytest.mark.slow
def test_overwrite_keeps_the_old_store_until_the_new_layout_is_whole(write_config, monkeypatch):
    """A layout that fails (a full disk, a bug) leaves the old store byte for byte, and nothing beside it."""
    old = write_config(**HARMONIC)
    result = CliRunner().invoke(main, ["run", str(old)])
    assert result.exit_code == 0, result.output
    out = load(old).output
    before = tree_digest(out)
    new = write_config("new", **HARMONIC, output=str(out), tool_mass=[2.0, 5.0, 8.0], batch_size=8)

    def full_disk(path):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("hte_sweep.store.layout.consolidate", full_disk)
    result = CliRunner().invoke(main, ["run", str(new), "--overwrite"])
    assert result.exit_code == 2, result.output
    assert result.stderr == f"error: output: cannot create '{out}': No space left on device\n"
    assert tree_digest(out) == before
    assert sorted(p.name for p in out.parent.iterdir() if p.name.startswith(".")) == []

    def bug(*args, **kwargs):
        raise ValueError("a bug")

    monkeypatch.setattr("hte_sweep.store.layout.template", bug)
    result = CliRunner().invoke(main, ["run", str(new), "--overwrite"])
    assert result.exit_code == 1 and "a bug" in result.stderr
    assert tree_digest(out) == before
    assert sorted(p.name for p in out.parent.iterdir() if p.name.startswith(".")) == []
    monkeypatch.undo()
    result = CliRunner().invoke(main, ["run", str(new), "--overwrite"])
    assert result.exit_code == 0, result.output
    assert "done: 48 cases" in result.stdout


@pytest.mark.parametrize("failure", ["full disk", "bug", "interrupt"])
def test_a_new_store_whose_layout_fails_leaves_nothing_behind(failure, write_config, monkeypatch, tmp_path):
    """Neither the half-built ``.NAME.zarr.partial`` nor the directories made for the store."""
    out = tmp_path / "deep" / "er" / "new.zarr"
    config = write_config(**HARMONIC, output=str(out))
    before = sorted(tmp_path.rglob("*"))

    def fail(path):
        assert path.name == ".new.zarr.partial" and path.is_dir()  # the layout is half built
        if failure == "full disk":
            raise OSError(errno.ENOSPC, "No space left on device")
        if failure == "bug":
            raise ValueError("a bug")
        raise KeyboardInterrupt

    monkeypatch.setattr("hte_sweep.store.layout.consolidate", fail)
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == {"full disk": 2, "bug": 1, "interrupt": 130}[failure], result.output
    assert sorted(tmp_path.rglob("*")) == before


# --- lost files ----------------------------------------------------------------------------


def finished_store(write_config, **keys):
    """A finished store of a small harmonic sweep: its config and path."""
    config = write_config(**HARMONIC, **keys)
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 0, result.output
    return config, load(config).output


def shard_files(out, name):
    return sorted(p for p in (out / name / "c").rglob("*") if p.is_file())


@pytest.mark.slow
@pytest.mark.parametrize("name", ["energy", "status", "dt"])
def test_a_deleted_shard_file_is_named_and_its_batches_computed_again(name, write_config):
    """``dt`` is NaN in every case of the harmonic integrator: its chunks hold only the fill value,
    and are stored all the same, so that their loss shows too."""
    config, out = finished_store(write_config, batch_size=4)
    expected = xr.open_zarr(out).load()
    n_batches = len(read_state(out).done)
    assert n_batches > 2
    shards = shard_files(out, name)
    assert len(shards) == 1  # a small store: one shard of every array
    file = shards[0].relative_to(out / name).as_posix()
    shards[0].unlink()
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 0, result.output
    assert (
        f"note: shard {file} of variable {name} is missing (a lost file): batches "
        f"0-{n_batches - 1} are computed again\n"
    ) in result.stdout
    assert "resuming" not in result.stdout and "done: 32 cases" in result.stdout
    xr.testing.assert_identical(xr.open_zarr(out).load(), expected)
    assert shard_files(out, name) and damaged_chunks(out) == []


@pytest.mark.slow
def test_a_chunk_missing_from_a_shard_recomputes_its_batch_only(write_config, monkeypatch):
    """A shard rewritten without one batch's chunk (as a copy of an older shard would be)."""
    monkeypatch.setattr("hte_sweep.store.layout.MIN_SHARD_CASES", 1)
    monkeypatch.setattr("hte_sweep.store.layout.CHUNK_BYTES", 1)  # a stored chunk per chunk of the plan
    config, out = finished_store(write_config, batch_size=1)
    expected = xr.open_zarr(out).load()
    state = read_state(out)
    sweep = load(config)
    plan = make_plan(sweep, amplitude_scaling=True)
    # The first batch's status cells back to the fill value, without storing it: its chunk is gone.
    first = plan.batches[0]
    region = tuple(slice(a, b) for a, b in zip(first.start, first.stop))
    with zarr.config.set({"array.write_empty_chunks": False}):
        zarr.open_array(out, path="status", mode="r+")[region] = -1
    assert state.done.all()
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 0, result.output
    assert re.search(
        r"note: chunk [\d/]+ in shard c/[\d/]+ of variable status is missing \(a lost file\): batch 0 "
        r"is computed again\n",
        result.stdout,
    ), result.stdout
    assert f"resuming: {len(plan.batches) - 1} of {len(plan.batches)} batches" in result.stdout
    xr.testing.assert_identical(xr.open_zarr(out).load(), expected)


# --- the writer's lock -----------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["link", "dangling-link", "fifo"])
def test_a_lock_path_that_is_not_a_regular_file_is_refused_and_left_alone(kind, tmp_path):
    import os

    out = tmp_path / "l.zarr"
    lock = lock_path(out)
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me\n")
    if kind == "fifo":
        os.mkfifo(lock)
    else:
        lock.symlink_to(precious.name if kind == "link" else "absent.txt")
    what = "not a regular file" if kind == "fifo" else "a symbolic link"
    with pytest.raises(
        ValueError,
        match=rf"^output: the lock file '{re.escape(str(lock))}' of "
        rf"'{re.escape(str(out))}' is {what}; remove it",
    ):
        with writer_lock(out, echo=pytest.fail):
            pytest.fail("locked")
    assert precious.read_text() == "keep me\n" and not (tmp_path / "absent.txt").exists()
    assert lock.is_symlink() or os.path.exists(lock)  # left as it was
    assert not out.exists()


def test_run_refuses_a_lock_that_is_a_symbolic_link(write_config, tmp_path):
    config = write_config(**HARMONIC)
    out = load(config).output
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me\n")
    lock_path(out).symlink_to(precious)
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith("error: output: the lock file ") and result.stderr.count("\n") == 1
    assert precious.read_text() == "keep me\n" and not out.exists()


def no_flock(monkeypatch):
    import fcntl

    def refuse(fd, operation):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", refuse)


def stale_record(lock, pid, **extra):
    import json
    import socket

    lock.write_text(json.dumps({"pid": pid, "host": socket.gethostname(), "since": "then", **extra}))


def test_without_flock_two_runs_never_both_take_over_a_stale_lock(write_config, monkeypatch, tmp_path):
    """The second run has found the lock stale when the first takes it over: it is then refused."""
    from .test_store import dead_pid

    no_flock(monkeypatch)
    out = tmp_path / "s.zarr"
    lock = lock_path(out)
    stale_record(lock, dead_pid())
    first_notes, second_notes, held = [], [], []
    is_dead = Holder.is_dead_here

    def first_run_comes_in_between(holder):
        dead = is_dead(holder)
        if not held:  # the second run, between finding the lock stale and taking it over
            held.append(writer_lock(out, echo=first_notes.append))
            held[0].__enter__()
        return dead

    monkeypatch.setattr(Holder, "is_dead_here", first_run_comes_in_between)
    with pytest.raises(ValueError, match=r"is being written by another hte-sweep run \(pid \d+ on host"):
        with writer_lock(out, echo=second_notes.append):
            pytest.fail("both runs hold the lock")
    assert len(first_notes) == 1 and "no longer running" in first_notes[0] and second_notes == []
    held[0].__exit__(None, None, None)
    assert not lock.exists() and sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_stale_lock_whose_pid_now_belongs_to_another_process_is_taken_over(monkeypatch, tmp_path):
    import os

    no_flock(monkeypatch)
    out = tmp_path / "s.zarr"
    lock = lock_path(out)
    alive = os.getppid()  # a process that runs, started before this one
    started = process_start(alive)
    assert started is not None
    stale_record(lock, alive, started=started)  # the same process: it holds the lock
    with pytest.raises(ValueError, match=rf"is being written by another hte-sweep run \(pid {alive} on host"):
        with writer_lock(out):
            pass
    boot, ticks = started.rsplit(":", 1)
    stale_record(lock, alive, started=f"{boot}:{int(ticks) - 100}")  # a process of the same pid, gone
    notes = []
    with writer_lock(out, echo=notes.append):
        assert len(notes) == 1 and f"(pid {alive} on host" in notes[0] and "no longer running" in notes[0]
    assert not lock.exists()


# --- damaged metadata ------------------------------------------------------------------------


def flip_byte(file, at):
    data = bytearray(file.read_bytes())
    data[at] ^= 0x01
    file.write_bytes(bytes(data))


ROOT_DAMAGE = {"first byte": lambda text: 0, "config_hash key": lambda text: text.index('"config_hash"') + 3}


@pytest.mark.slow
@pytest.mark.parametrize("where", sorted(ROOT_DAMAGE))
def test_a_flipped_byte_in_the_root_metadata_is_named_and_the_file_rebuilt(where, write_config):
    """Invalid JSON, or valid JSON that lost a key: the store's attributes are rebuilt from their
    copy in ``sweep/zarr.json`` and the consolidated metadata from the arrays', nothing recomputed."""
    config, out = finished_store(write_config, batch_size=4)
    expected = xr.open_zarr(out).load()
    root = out / "zarr.json"
    flip_byte(root, ROOT_DAMAGE[where](root.read_text()))
    result = CliRunner().invoke(main, ["validate", str(config)])
    assert result.exit_code == 0, result.output
    assert f"its metadata file {str(root)!r} is damaged; the next run rebuilds it" in result.stdout
    if where == "first byte":  # zarr cannot read it (a lost key, only the run needs)
        result = CliRunner().invoke(main, ["report", str(out), "frequency=20", "amplitude=100", "tool_mass=2"])
        assert result.exit_code == 1 and result.stderr.count("\n") == 1, result.output
        assert result.stderr.startswith(f"error: STORE: {out}: its metadata file zarr.json is damaged")
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 0, result.output
    assert (
        f"note: the metadata file zarr.json of {str(out)!r} is damaged: rebuilt from the copy of the "
        "store's attributes in sweep/zarr.json and the arrays' metadata\n"
    ) in result.stdout
    assert "resuming: 8 of 8 batches" in result.stdout, result.stdout
    xr.testing.assert_identical(xr.open_zarr(out).load(), expected)
    assert damaged_chunks(out) == []


def test_a_damaged_root_metadata_without_a_copy_is_named_and_overwrite_replaces_it(write_config):
    """A store written before the copy of its attributes: named, and replaced by --overwrite."""
    import json

    config, out = finished_store(write_config)
    sweep_meta = out / "sweep" / "zarr.json"
    sweep_meta.write_text(json.dumps({**json.loads(sweep_meta.read_text()), "attributes": {}}))
    flip_byte(out / "zarr.json", 0)
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 1, result.output
    assert result.stderr == (
        f"error: output: {str(out)!r}: its metadata file zarr.json is damaged and no copy "
        "of the store's attributes is kept to rebuild it; use --overwrite to compute "
        "the store again\n"
    )
    result = CliRunner().invoke(main, ["run", str(config), "--overwrite"])
    assert result.exit_code == 0, result.output
    assert "done: 32 cases" in result.stdout and read_state(out).done.all()


def test_a_directory_with_no_sweep_store_in_it_is_still_refused_by_overwrite(write_config, tmp_path):
    config = write_config(**HARMONIC)
    out = load(config).output
    out.mkdir()
    (out / "zarr.json").write_text("{ not json")
    (out / "precious.txt").write_text("keep me\n")
    result = CliRunner().invoke(main, ["run", str(config), "--overwrite"])
    assert result.exit_code == 2, result.output
    assert "exists and is not an hte-sweep store" in result.stderr
    assert (out / "precious.txt").read_text() == "keep me\n"


@pytest.mark.slow
@pytest.mark.parametrize("loss", ["missing", "damaged"])
def test_a_lost_array_metadata_file_is_named_scanned_and_written_again(loss, write_config):
    """The checksum scan reads the array's metadata from the consolidated metadata instead of
    skipping the array; a run names the file and writes it again."""
    config, out = finished_store(write_config)
    expected = xr.open_zarr(out).load()
    meta = out / "energy" / "zarr.json"
    if loss == "missing":
        meta.unlink()
    else:
        flip_byte(meta, 0)
    shard = shard_files(out, "energy")[0]
    flip_byte(shard, 20)  # in the first chunk's compressed bytes
    assert [d.array for d in damaged_chunks(out)] == ["energy"]
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 0, result.output
    what = "missing (a lost file)" if loss == "missing" else "damaged"
    assert (
        f"note: the metadata file energy/zarr.json of {str(out)!r} is {what}: written again from the "
        "store's consolidated metadata\n"
    ) in result.stdout
    assert "of variable energy fails its checksum (a damaged file): batch 0 is computed again" in result.stdout
    xr.testing.assert_identical(xr.open_zarr(out).load(), expected)
    assert damaged_chunks(out) == [] and meta.is_file()


# --- a full disk before the run starts ---------------------------------------------------------


def no_space(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.parametrize("flock", [True, False])
def test_a_full_disk_when_the_lock_is_written_is_one_line_and_leaves_no_lock(flock, write_config, monkeypatch):
    import os

    config = write_config(**HARMONIC)
    out = load(config).output
    if not flock:
        no_flock(monkeypatch)
    monkeypatch.setattr(os, "pwrite" if flock else "write", no_space)
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 1, result.output
    lock = lock_path(out)
    assert result.stderr == (
        f"error: output: cannot write the lock file {str(lock)!r} of {str(out)!r}: No space left on device\n"
    )
    assert sorted(p.name for p in out.parent.iterdir()) == ["tiny.yaml"]


def test_impedance_csv_on_a_full_disk_is_one_line_and_leaves_no_empty_file(tmp_path, monkeypatch):
    from hte_sweep.study import paths

    monkeypatch.setattr(paths.os, "replace", no_space)
    result = CliRunner().invoke(main, ["impedance", "--format", "csv", "--points", "3", "--out", str(tmp_path)])
    assert result.exit_code == 1, result.output
    assert result.stderr == f"error: --out: {tmp_path / 'dpmi.csv'}: No space left on device\n"
    assert list(tmp_path.iterdir()) == []


def test_trace_on_a_full_disk_is_one_line(write_config, tmp_path, monkeypatch):
    import xarray

    config = write_config(duration=0.2)  # 4 periods of 20 Hz: no warning of a short duration
    monkeypatch.setattr(xarray.Dataset, "to_zarr", no_space)
    out = tmp_path / "traces"
    result = CliRunner().invoke(
        main,
        [
            "trace",
            str(config),
            "--case",
            f"model={MODEL1},direction=x,frequency=20,amplitude=100,tool_mass=2",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 1, result.output
    assert result.stderr.startswith(f"error: --out: {out}/trace_{MODEL1}_x_") and result.stderr.endswith(
        ": No space left on device\n"
    )
    assert result.stderr.count("\n") == 1


@pytest.mark.parametrize("command", ["trace", "impedance"])
def test_an_out_directory_on_a_pseudo_file_system_is_refused_before_anything_runs(command, write_config):
    config = write_config(**HARMONIC)
    args = {
        "trace": [
            "trace",
            str(config),
            "--case",
            f"model={MODEL1},direction=x,frequency=20,amplitude=100,tool_mass=2",
            "--out",
            "/proc/xx",
        ],
        "impedance": ["impedance", "--points", "3", "--out", "/proc/imp"],
    }[command]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2, result.output
    assert result.stderr == (
        "error: --out: cannot create a directory at '/proc/xx': /proc is a proc pseudo file "
        "system, which holds no files; choose a directory on a disk\n"
    ).replace("/proc/xx", "/proc/xx" if command == "trace" else "/proc/imp")
