"""The progress display: a bar on a terminal, whatever size it reports, plain lines otherwise."""

import io
import os
import shutil

import pytest

from hte_sweep.sweep import progress
from hte_sweep.sweep.progress import FALLBACK_SIZE, Progress


class FakeTty(io.StringIO):
    """A terminal that has a file descriptor; its size is whatever os.get_terminal_size says."""

    def isatty(self):
        return True

    def fileno(self):
        return 99


def bar_lines(stream) -> list[str]:
    return [line for line in stream.getvalue().replace("\r", "\n").splitlines() if line.strip()]


def run_bar(stream):
    p = Progress(10, 100, stream=stream)
    p.update(4, 40)
    p.update(6, 60)
    p.close()


@pytest.mark.parametrize("size", [(0, 0), (0, 40), (100, 0)])
def test_a_terminal_that_reports_no_size_gets_a_bar_of_the_fallback_width(monkeypatch, size):
    monkeypatch.setattr(os, "get_terminal_size", lambda fd=None: os.terminal_size(size))
    stream = FakeTty()
    run_bar(stream)
    lines = bar_lines(stream)
    assert lines[-1].startswith("100%|") and "10/10 cases" in lines[-1] and "ETA 0 s" in lines[-1]
    assert "#" in lines[-1]
    width = size[0] or FALLBACK_SIZE[0]
    assert all(len(line) <= width for line in lines) and len(lines[-1]) >= width - 2


def test_without_a_file_descriptor_the_size_comes_from_the_environment(monkeypatch):
    monkeypatch.setattr(shutil, "get_terminal_size", lambda fallback=None: os.terminal_size((0, 0)))
    stream = FakeTty()
    monkeypatch.setattr(stream, "fileno", lambda: (_ for _ in ()).throw(io.UnsupportedOperation("fileno")))
    assert progress.terminal_size(stream) == (0, 0)
    run_bar(stream)
    assert bar_lines(stream)[-1].startswith("100%|")


def test_a_terminal_that_reports_its_size_gets_a_bar_that_fills_it(monkeypatch):
    monkeypatch.setattr(os, "get_terminal_size", lambda fd=None: os.terminal_size((60, 20)))
    stream = FakeTty()
    run_bar(stream)
    last = bar_lines(stream)[-1]
    assert last.startswith("100%|") and 55 <= len(last) <= 60


def test_not_a_terminal_gets_plain_lines():
    stream = io.StringIO()
    run_bar(stream)
    assert stream.getvalue().splitlines()[-1].startswith("10/10 cases (100 %), ")
