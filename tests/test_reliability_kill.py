"""Runs killed with SIGKILL at six moments, and the workers of a run lost mid-sweep: running the
same command again gives the store of an uninterrupted run, and finished batches are never computed
or written again.

Moments that last are hit from outside, by polling the store and killing the run's process group;
moments inside one store operation are hit by the fault hook (``HTE_SWEEP_FAULT``, see
:mod:`hte_sweep.store.faults`). One run is killed together with its own local cluster, as when a batch
system ends a job; the others run on the tests' shared cluster, which outlives them, as when the
session that drives a sweep on an HPC cluster is lost.
"""

import signal

import numpy as np
import psutil
import pytest
import xarray as xr

from hte_sweep.results.variables import STATUS_NOT_COMPUTED, VARIABLES
from hte_sweep.store.layout import layout
from hte_sweep.study.config import load, parse
from hte_sweep.sweep import runner as sweeps

from .reliability import (
    HTE_SWEEP,
    KILLABLE_CASES,
    KILLABLE_CONFIG,
    KILLABLE_NAME,
    assert_same_store,
    batches_done,
    killed_at,
    run_sweep,
    started,
    values_of_batches,
    wait_until,
    write_killable_config,
)


def plan_of(out):
    """The batches of the run whose output is ``out``."""
    return sweeps.make_plan(load(out.parent / f"{KILLABLE_NAME}.yaml", out=out), True)


def cases_written(out) -> int:
    return int((xr.open_zarr(out, chunks=None).status != STATUS_NOT_COMPUTED).sum())


def kill_while_laying_out(command, out):
    """The store's arrays are written next to it, its completion flags are not yet."""
    killed_at("layout", *command)
    assert not out.exists() and (out.parent / f".{out.name}.partial").is_dir()


def kill_while_first_batches_run(command, out):
    """The store is laid out and the workers are computing."""
    with started(HTE_SWEEP + command) as run:
        wait_until(lambda: (out / "zarr.json").exists(), run, what="the store's layout")
        run.signal_group(signal.SIGKILL)
        run.finish(30)
    assert not batches_done(out).all()


def kill_between_results_and_flag(command, out):
    """The third batch's results are in the store, its completion flag is not."""
    killed_at("write:3", *command)
    done = batches_done(out)
    assert done.sum() == 2
    assert cases_written(out) > sum(b.n_cases for b, flag in zip(plan_of(out).batches, done) if flag)


def kill_after_some_batches(command, out):
    """Some batches are recorded, others are in flight."""
    with started(HTE_SWEEP + command) as run:
        wait_until(lambda: batches_done(out).sum() >= 3, run, what="three batches")
        run.signal_group(signal.SIGKILL)
        run.finish(30)
    assert 3 <= batches_done(out).sum() < len(batches_done(out))


def kill_while_finishing(command, out):
    """Every batch is recorded; the run has not ended yet."""
    killed_at("finish", *command)
    assert batches_done(out).all()


def kill_while_replacing(command, out):
    """``--overwrite`` has put its layout in place and is deleting the store of another config."""
    other = parse(KILLABLE_CONFIG.replace("duration: 10", "duration: 5"), name=KILLABLE_NAME, out=out)
    other_plan = sweeps.make_plan(other, True)
    layout(out, other.grid, other.n_point, sweeps.store_attrs(other, True), other_plan.chunks, len(other_plan.batches))
    killed_at("remove", *command)
    assert (out / "zarr.json").exists() and (out.parent / f".{out.name}.removing").is_dir()


@pytest.mark.slow
@pytest.mark.parametrize(
    "kill, cluster, options",
    [
        pytest.param(kill_while_laying_out, "shared", (), id="laying-out-the-store"),
        pytest.param(kill_while_first_batches_run, "shared", (), id="first-batches-in-flight"),
        pytest.param(kill_between_results_and_flag, "shared", (), id="between-results-and-flag"),
        pytest.param(kill_after_some_batches, "local", (), id="some-batches-done"),
        pytest.param(kill_while_finishing, "shared", (), id="finishing"),
        pytest.param(kill_while_replacing, "shared", ("--overwrite",), id="overwrite-deleting-the-old-store"),
    ],
)
def test_killed_run_is_finished_by_the_same_command(
    kill, cluster, options, tmp_path, killable_reference, dask_scheduler
):
    out = tmp_path / f"{KILLABLE_NAME}.zarr"
    command = ("run", write_killable_config(tmp_path), "--out", out, *options)
    if cluster == "shared":
        command += ("--scheduler", dask_scheduler)
    kill(command, out)
    done = np.flatnonzero(batches_done(out))
    plan = plan_of(out)
    finished_chunks = values_of_batches(out, plan, done)

    code, stdout, stderr = run_sweep(*command)
    assert code == 0, stderr
    if done.size:
        cases = sum(plan.batches[i].n_cases for i in done)
        assert f"resuming: {done.size} of {len(plan.batches)} batches ({cases} cases) already done" in stdout
    else:
        assert "resuming" not in stdout
    assert f"done: {KILLABLE_CASES} cases" in stdout
    # The batches recorded done are not computed again, and their values are kept as they were.
    pending_work = sum(b.work for b in plan.batches if b.index not in done)
    assert f"{pending_work:.3g} case-steps at" in stdout
    assert values_of_batches(out, plan, done) == finished_chunks
    assert len(finished_chunks) == done.size * len(VARIABLES)
    assert_same_store(out, killable_reference)
    # Nothing is left of a half-built layout or a half-deleted store.
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{KILLABLE_NAME}.yaml", f"{KILLABLE_NAME}.zarr"]


@pytest.mark.slow
@pytest.mark.parametrize("killed", [1, 2], ids=["one-of-two-workers", "both-workers"])
def test_lost_workers_are_replaced_and_the_sweep_completes(killed, tmp_path, killable_reference):
    out = tmp_path / f"{KILLABLE_NAME}.zarr"
    # A sized cluster runs on worker processes, even for a sweep this small.
    config = write_killable_config(tmp_path, "cluster: {workers: 2}\n")
    with started(HTE_SWEEP + ("run", config, "--out", out)) as run:
        wait_until(lambda: batches_done(out).sum() >= 1, run, what="the first batch")
        # The worker processes of the local cluster, each started by its nanny (multiprocessing spawn).
        # One lost leaves the other to carry on; both lost loses every batch in flight and every
        # result not yet collected.
        workers = [p for p in psutil.Process(run.pid).children(recursive=True) if "spawn_main" in " ".join(p.cmdline())]
        assert len(workers) == 2
        for worker in workers[:killed]:
            worker.kill()
        assert not batches_done(out).all()
        code, stdout, stderr = run.finish(180)
    assert code == 0, stderr
    assert f"done: {KILLABLE_CASES} cases;" in stdout
    # The reference ran on the in-process cluster: the numbers are the same bit for bit.
    assert_same_store(out, killable_reference, ignore_attrs=("created", "config_text", "config_hash"))
