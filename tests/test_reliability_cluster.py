"""A real dask cluster (``dask scheduler`` and ``dask worker`` processes on 127.0.0.1) gives the
store of the default local cluster bit for bit; a reader that opens the store again and again while
a run writes it neither fails nor disturbs it."""

import json
import re
import threading
import time
from concurrent.futures import Future
from contextlib import ExitStack

import numpy as np
import psutil
import pytest
import xarray as xr
from distributed import Client

from hte_sweep.results.variables import STATUS_NOT_COMPUTED, VARIABLES

from .reliability import (
    DASK_SCHEDULER,
    DASK_WORKER,
    HTE_SWEEP,
    KILLABLE_CASES,
    KILLABLE_NAME,
    assert_same_store,
    started,
    write_killable_config,
)

LOCALHOST = "127.0.0.1"


@pytest.fixture
def dask_cluster(tmp_path):
    """The address of a ``dask scheduler`` with two ``dask worker`` processes of one thread, all on
    127.0.0.1 with ports of the system's choosing, and the processes' ids; all killed at the end."""
    scheduler_file = tmp_path / "scheduler.json"
    # Without a dashboard address the HTTP server (health checks, metrics) would listen on every interface.
    local = ("--host", LOCALHOST, "--no-dashboard", "--dashboard-address", f"{LOCALHOST}:0")
    with ExitStack() as stack:
        processes = [
            stack.enter_context(started(DASK_SCHEDULER + ("--scheduler-file", scheduler_file, "--port", "0") + local))
        ]
        deadline = time.monotonic() + 60
        while not (scheduler_file.exists() and scheduler_file.read_text().strip()):
            assert processes[0].running() and time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.05)
        address = json.loads(scheduler_file.read_text())["address"]
        processes += [
            stack.enter_context(started(DASK_WORKER + ("--scheduler-file", scheduler_file, "--nthreads", "1") + local))
            for _ in range(2)
        ]
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address, [p.pid for p in processes]


def listening_addresses(pids) -> set[str]:
    """The addresses that the processes ``pids`` and their children listen on."""
    found = set()
    for pid in pids:
        root = psutil.Process(pid)
        for process in [root, *root.children(recursive=True)]:
            found |= {c.laddr.ip for c in process.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN}
    return found


@pytest.mark.slow
def test_real_cluster_gives_the_local_clusters_store_bitwise(dask_cluster, tmp_path, killable_reference):
    address, pids = dask_cluster
    assert address.startswith(f"tcp://{LOCALHOST}:")
    assert listening_addresses(pids) == {LOCALHOST}
    out = tmp_path / f"{KILLABLE_NAME}.zarr"
    with started(HTE_SWEEP + ("run", write_killable_config(tmp_path), "--out", out, "--scheduler", address)) as run:
        code, stdout, stderr = run.finish(180)
    assert code == 0, stderr
    assert f"running on a scheduler {address}; dashboard" in stdout and f"done: {KILLABLE_CASES} cases;" in stdout
    assert_same_store(out, killable_reference)


def computed_cases(path, expected: xr.Dataset) -> int:
    """Cases computed in the store at ``path`` as read now, each of which must hold exactly its
    results in ``expected``; every other value must be "not computed" (NaN) or its final value
    (of a batch being written). ``status`` is read first: a run writes it after the results."""
    ds = xr.open_zarr(path, chunks=None)  # without dask: three times as many reads
    computed = ds.status.values != STATUS_NOT_COMPUTED
    ds = ds.load()
    for name in VARIABLES:
        got, want = ds[name].values, expected[name].values
        mask = np.broadcast_to(computed.reshape(computed.shape + (1,) * (got.ndim - computed.ndim)), got.shape)
        assert np.array_equal(got[mask], want[mask], equal_nan=True), name
        if name != "status":
            pending = got[~mask]
            assert np.all(np.isnan(pending) | (pending == want[~mask])), name
    return int(computed.sum())


@pytest.mark.slow
def test_reading_the_store_while_a_run_writes_it(tmp_path, killable_reference, dask_scheduler):
    out = tmp_path / f"{KILLABLE_NAME}.zarr"
    expected = xr.open_zarr(killable_reference).load()
    seen = []  # cases computed, per read
    reader_result = Future()

    def read_while(run):
        try:
            while run.running():
                if (out / "zarr.json").exists():  # once the layout is in place
                    seen.append(computed_cases(out, expected))
            reader_result.set_result(None)
        except BaseException as exc:  # handed to the test's thread
            reader_result.set_exception(exc)

    command = ("run", write_killable_config(tmp_path), "--out", out, "--scheduler", dask_scheduler)
    with started(HTE_SWEEP + command) as run:
        reader = threading.Thread(target=read_while, args=(run,))
        reader.start()
        code, _, stderr = run.finish(180)
        reader.join()
    reader_result.result()
    assert code == 0, stderr
    assert any(0 < n < KILLABLE_CASES for n in seen), seen  # some reads saw the run half done
    assert seen == sorted(seen)
    assert_same_store(out, killable_reference)


@pytest.mark.slow
def test_a_scheduler_lost_mid_run_is_one_line_and_the_run_resumes(
    dask_cluster, tmp_path, tmp_path_factory, killable_reference
):
    import os
    import signal

    from hte_sweep.store.faults import PAUSE_VARIABLE

    from .reliability import batches_done, run_sweep, wait_until

    address, pids = dask_cluster
    out = tmp_path / f"{KILLABLE_NAME}.zarr"
    release = tmp_path_factory.mktemp("release") / "go"
    command = ("run", write_killable_config(tmp_path), "--out", out)
    # The run holds before recording its first batch; the scheduler dies meanwhile.
    with started(HTE_SWEEP + command + ("--scheduler", address), env={PAUSE_VARIABLE: f"write:{release}"}) as run:
        wait_until(lambda: (out / "zarr.json").exists(), run, what="the store's layout")
        os.killpg(pids[0], signal.SIGKILL)  # the scheduler's process group
        release.touch()
        code, stdout, stderr = run.finish(120)
    assert code == 1, (stdout, stderr)
    assert "Traceback" not in stderr
    done_cases = 2 * int(batches_done(out).sum())
    assert re.fullmatch(
        rf"error: --scheduler: lost the dask scheduler at {re.escape(address)} \([^\n]+\); "
        rf"{done_cases} of {KILLABLE_CASES} cases are in the store, run the same command again "
        r"to resume\n",
        stderr,
    ), stderr
    code, stdout, stderr = run_sweep(*command)  # on a local cluster this time
    assert code == 0, stderr
    assert_same_store(out, killable_reference)


@pytest.mark.slow
def test_an_address_that_is_not_a_dask_scheduler_is_refused_within_seconds(tmp_path):
    import sys

    from .reliability import run_sweep, tree_digest

    with started((sys.executable, "-m", "http.server", "0", "--bind", LOCALHOST)) as web:
        port = None
        deadline = time.monotonic() + 30
        while port is None:
            assert web.running() and time.monotonic() < deadline, "the web server did not start"
            for c in psutil.Process(web.pid).net_connections(kind="inet"):
                if c.status == psutil.CONN_LISTEN:
                    port = c.laddr.port
            time.sleep(0.05)
        config = write_killable_config(tmp_path)
        before = tree_digest(tmp_path)
        started_at = time.monotonic()
        code, stdout, stderr = run_sweep("run", config, "--scheduler", f"tcp://{LOCALHOST}:{port}", timeout=90)
        took = time.monotonic() - started_at
    assert code == 2 and stdout == "", (stdout, stderr)
    assert stderr == (
        f"error: --scheduler: nothing at 'tcp://{LOCALHOST}:{port}' answered as a dask scheduler "
        "within 10 s (is it one, and is it running?)\n"
    )
    assert took < 40
    assert tree_digest(tmp_path) == before  # no store, no lock left
