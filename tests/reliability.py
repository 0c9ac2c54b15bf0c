"""Helpers of the reliability tests: ``hte-sweep`` and ``dask`` as real processes, stores compared file by file.

Every process is started in a process group of its own and the group is
killed with SIGKILL when the ``with`` block ends, however it ends: the
command and every process it started (the workers of a local cluster) die
with it even when a test fails.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import xarray as xr
import zarr

from hte_sweep.results.variables import VARIABLES
from hte_sweep.store.faults import FAULT_VARIABLE
from hte_sweep.sweep.plan import Plan

from .conftest import MODEL1, MODEL2

HTE_SWEEP = (sys.executable, "-c", "from hte_sweep.cli import entry; entry()")  # as the script runs
# A config of one case, for the tests that vary one key of it.
ONE_CASE = f"""\
models: [{MODEL1}]
directions: [x]
frequency: [20.0]
amplitude: [100.0]
tool_mass: [2.0]
duration: 1
"""
DASK_SCHEDULER = (sys.executable, "-m", "distributed.cli.dask_scheduler")
DASK_WORKER = (sys.executable, "-m", "distributed.cli.dask_worker")

# A sweep that runs in many small batches, so that there is time to interrupt it between
# them: about two dozen batches of one chunk, each run at one amplitude (the other scaled), a few tens
# of milliseconds of work and of store writing each. Every test writes the same text to a
# file of the same name, so that the stores it gives are identical but for their
# creation time.
KILLABLE_NAME = "killable"
KILLABLE_CONFIG = f"""\
models: [{MODEL1}, {MODEL2}]
directions: [x, z]
frequency: [20, 80, 160]
amplitude: [100, 200]
tool_mass: [2, 6]
duration: 10
batch_size: 1
"""
KILLABLE_CASES = 48


def write_killable_config(directory: Path, extra: str = "") -> Path:
    path = directory / f"{KILLABLE_NAME}.yaml"
    path.write_text(KILLABLE_CONFIG + extra)
    return path


class Process:
    """A command running in a process group of its own, its output collected by ``finish``."""

    def __init__(self, args, env: dict | None = None, sigint_default: bool = False):
        # A shell's Ctrl-C reaches the whole process group with SIGINT at its default action.
        preexec = (lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)) if sigint_default else None
        self.proc = subprocess.Popen(
            [str(a) for a in args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, **(env or {})},
            start_new_session=True,
            preexec_fn=preexec,
        )
        self.pid = self.proc.pid

    def running(self) -> bool:
        return self.proc.poll() is None

    def signal_group(self, signum: int) -> None:
        try:
            os.killpg(self.pid, signum)
        except ProcessLookupError:
            pass  # the group has ended

    def finish(self, timeout: float) -> tuple[int, str, str]:
        """Wait for the command to end: its exit status, stdout and stderr."""
        out, err = self.proc.communicate(timeout=timeout)
        return self.proc.returncode, out, err


@contextmanager
def started(args, env: dict | None = None, sigint_default: bool = False):
    """``Process(args)``, its whole process group killed on leaving the block."""
    process = Process(args, env, sigint_default)
    try:
        yield process
    finally:
        process.signal_group(signal.SIGKILL)
        process.proc.communicate()


def run_sweep(*args, env: dict | None = None, timeout: float = 180) -> tuple[int, str, str]:
    """``hte-sweep ARGS`` to its end: exit status, stdout, stderr."""
    with started(HTE_SWEEP + args, env) as process:
        return process.finish(timeout)


def killed_at(stage: str, *args, timeout: float = 180) -> tuple[int, str, str]:
    """``hte-sweep ARGS`` killed by the fault hook at ``stage`` (``name`` or ``name:n``)."""
    code, out, err = run_sweep(*args, env={FAULT_VARIABLE: stage}, timeout=timeout)
    assert code == -signal.SIGKILL, (stage, code, out, err)
    return code, out, err


def wait_until(condition, process: Process, timeout: float = 120, what: str = "") -> None:
    """Poll ``condition()`` every 10 ms until it holds; fails if ``process`` ends first."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert process.running(), f"the run ended before {what}: {process.finish(10)}"
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


def batches_done(store: Path) -> np.ndarray:
    """The completion flags of the store at ``store`` (all False while it is not laid out)."""
    flags = store / "sweep" / "batch_done"
    if not (flags / "zarr.json").exists():
        return np.zeros(0, dtype=bool)
    return zarr.open_array(flags, mode="r")[:] == 1


# zarr writes each file as <name>.<random hex>.partial and renames it into place; a
# write cut short by SIGKILL leaves that temporary, which nothing ever reads.
def _is_zarr_temporary(path: Path) -> bool:
    return path.suffix == ".partial"


def _without(meta: dict, ignore_attrs) -> dict:
    """The metadata of a group with ``ignore_attrs`` taken out of its attributes, out of the copy of
    the store's attributes that the ``sweep`` group keeps, and out of the consolidated metadata's."""
    from hte_sweep.store.layout import ATTRS_COPY

    for name in ignore_attrs:
        meta["attributes"].pop(name, None)
        meta["attributes"].get(ATTRS_COPY, {}).pop(name, None)
    for child in ((meta.get("consolidated_metadata") or {}).get("metadata") or {}).values():
        if child.get("node_type") == "group":
            _without(child, ignore_attrs)
    return meta


def store_digest(store: Path, ignore_attrs=("created",)) -> dict[str, str]:
    """SHA-256 of every file of the store, with ``ignore_attrs`` taken out of the groups' metadata."""
    digest = {}
    for f in sorted(store.rglob("*")):
        if not f.is_file() or _is_zarr_temporary(f):
            continue
        data = f.read_bytes()
        rel = f.relative_to(store).as_posix()
        if rel in ("zarr.json", "sweep/zarr.json"):
            data = json.dumps(_without(json.loads(data), ignore_attrs), sort_keys=True).encode()
        digest[rel] = hashlib.sha256(data).hexdigest()
    return digest


def tree_digest(root: Path) -> dict[str, str]:
    """SHA-256 of every file under ``root``, byte for byte."""
    return {
        f.relative_to(root).as_posix(): hashlib.sha256(f.read_bytes()).hexdigest()
        for f in sorted(root.rglob("*"))
        if f.is_file()
    }


def assert_same_store(got: Path, expected: Path, ignore_attrs=("created",)) -> None:
    """The two stores hold the same dataset (``xr.testing.assert_identical``), value for value and
    attribute for attribute but ``ignore_attrs``, the same completion flags, and the same bytes in
    every file."""
    a, b = (xr.open_zarr(p, chunks=None).load() for p in (got, expected))
    for ds in (a, b):
        for name in ignore_attrs:
            del ds.attrs[name]
    xr.testing.assert_identical(a, b)
    assert batches_done(got).all() and len(batches_done(got)) == len(batches_done(expected))
    assert store_digest(got, ignore_attrs) == store_digest(expected, ignore_attrs)


def values_of_batches(store_path: Path, plan: Plan, batches) -> dict[str, str]:
    """``variable/batch -> SHA-256`` of the stored values of every result variable in the region of
    each of ``batches`` (a stored chunk may hold several batches, and a shard many, which every
    batch write replaces: the values of a batch, not the bytes of its chunks, are what is kept)."""
    found: dict[str, str] = {}
    if not len(batches):
        return found
    for name in VARIABLES:
        array = zarr.open_array(store_path, path=name, mode="r")
        for i in batches:
            batch = plan.batches[int(i)]
            values = np.ascontiguousarray(array[tuple(slice(a, b) for a, b in zip(batch.start, batch.stop))])
            found[f"{name}/{int(i)}"] = hashlib.sha256(values.tobytes()).hexdigest()
    return found


class StopAfter:
    """A progress display that presses Ctrl-C once ``n`` batches are written."""

    def __init__(self, n):
        self.n = n

    def update(self, cases, work):
        self.n -= 1
        if self.n == 0:
            raise KeyboardInterrupt

    def close(self):
        pass
