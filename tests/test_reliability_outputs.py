"""What ``export``, ``report`` and ``plot`` do to the path they write: a link is written through, a device
or a FIFO is written into and stays what it is, and a path inside a store is refused before anything is
written."""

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
