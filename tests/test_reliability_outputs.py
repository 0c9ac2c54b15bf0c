"""What ``export``, ``report`` and ``plot`` do to the path they write: a link is written through, a device
or a FIFO is written into and stays what it is, a path inside a store is refused before anything is
written, and a folder that holds stores is not taken for one."""

import errno
import os
import stat

import pytest
import yaml
from click.testing import CliRunner

from hte_sweep.cli import main

from .conftest import TINY_SWEEP
from .reliability import tree_digest

AT = ["--at", "frequency=20", "amplitude=100", "tool_mass=2"]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A finished store of a small harmonic sweep."""
    directory = tmp_path_factory.mktemp("outputs")
    config = directory / "tiny.yaml"
    config.write_text(
        yaml.safe_dump({**TINY_SWEEP, "integrator": "harmonic", "duration": 1, "output": str(directory / "tiny.zarr")})
    )
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 0, result.output
    return directory / "tiny.zarr"


COMMANDS = {
    "export": ["export", "{store}", "--format", "csv", "--out", "{out}"],
    "report": ["report", "{store}", *AT, "--out", "{out}"],
}


def invoke(command: str, store, out):
    args = [a.format(store=store, out=out) for a in COMMANDS[command]]
    return CliRunner().invoke(main, args)


def written_to_a_file(command, store, tmp_path) -> bytes:
    reference = tmp_path / f"reference-{command}"
    assert invoke(command, store, reference).exit_code == 0
    return reference.read_bytes()


@pytest.mark.parametrize("command", COMMANDS)
def test_a_fifo_is_written_into_and_stays_a_fifo(command, results, tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    # The reading end open first, so that the write does not wait for a reader; what is written
    # (some kB) fits the pipe's buffer.
    reader = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
    try:
        result = invoke(command, results, fifo)
        assert result.exit_code == 0, result.output
        received = b""
        while True:
            try:
                piece = os.read(reader, 1 << 16)
            except BlockingIOError:
                break
            if not piece:
                break
            received += piece
    finally:
        os.close(reader)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert received == written_to_a_file(command, results, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe", f"reference-{command}"]


@pytest.mark.parametrize("command", COMMANDS)
def test_a_symbolic_link_is_written_through_and_stays(command, results, tmp_path):
    target = tmp_path / "target.txt"
    target.write_text("old\n")
    link = tmp_path / "link.txt"
    link.symlink_to(target.name)
    dangling = tmp_path / "dangling.txt"
    dangling.symlink_to("new.txt")
    for path in (link, dangling):
        result = invoke(command, results, path)
        assert result.exit_code == 0, result.output
        assert path.is_symlink()
    expected = written_to_a_file(command, results, tmp_path)
    assert target.read_bytes() == expected and (tmp_path / "new.txt").read_bytes() == expected


@pytest.mark.parametrize(
    "command, inside",
    [
        ("report", "zarr.json"),
        ("export", "energy/zarr.json"),
        ("export", "new.csv"),
        ("report", "energy/c/x"),
    ],
)
def test_an_output_inside_a_store_is_refused_and_nothing_is_written(command, inside, results):
    before = tree_digest(results)
    out = results / inside
    result = invoke(command, results, out)
    assert result.exit_code == 2, result.output
    assert result.stdout == ""
    assert result.stderr == f"error: --out: {out}: is inside the zarr store {results}; choose a path outside it\n"
    assert tree_digest(results) == before


def test_figures_inside_a_store_are_refused(results):
    before = tree_digest(results)
    result = CliRunner().invoke(main, ["plot", str(results), "--out", str(results / "figures")])
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith(f"error: --out: {results / 'figures'}")
    assert "is inside the zarr store" in result.stderr
    assert tree_digest(results) == before and not (results / "figures").exists()


@pytest.mark.parametrize("command", COMMANDS)
def test_a_full_disk_is_one_line_with_exit_status_1_and_leaves_nothing(command, results, tmp_path, monkeypatch):
    from hte_sweep.study import paths

    def full(src, dst):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(paths.os, "replace", full)
    out = tmp_path / "out.txt"
    result = invoke(command, results, out)
    assert result.exit_code == 1, result.output
    assert result.stderr == f"error: --out: {out}: No space left on device\n"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["report", "export", "plot"])
def test_a_folder_holding_a_damaged_store_is_not_a_store_and_is_not_scanned(command, results, tmp_path, monkeypatch):
    """``report DIR`` of a folder that holds stores says it is not a store; it does not read the chunks
    of the stores beneath it (a damaged one among them is theirs to report)."""
    import shutil

    from hte_sweep.store import integrity

    from .test_store import damage_a_chunk

    shutil.copytree(results, tmp_path / "a" / "copy.zarr")
    damage_a_chunk(tmp_path / "a" / "copy.zarr", "energy")
    scanned: list = []
    real = integrity.damaged_chunks
    monkeypatch.setattr(integrity, "damaged_chunks", lambda path, *a: scanned.append(path) or real(path, *a))
    args = {
        "report": ["report", str(tmp_path), *AT],
        "export": ["export", str(tmp_path), "--format", "csv", "--out", str(tmp_path / "e.csv")],
        "plot": ["plot", str(tmp_path), "--out", str(tmp_path / "figures")],
    }[command]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith(f"error: STORE: {tmp_path}: not a zarr store")
    assert len(result.stderr.splitlines()) == 1
    assert scanned == []
