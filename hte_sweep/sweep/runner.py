"""Run a sweep on dask workers into its zarr store, resuming where a previous run stopped.

Internal: not part of the public API (see :mod:`hte_sweep`).

:func:`run` plans the batches (:mod:`.plan`), checks that an
existing store belongs to the same config, starts a local cluster or
connects to a scheduler, submits the batches not yet done (largest first, so
that no worker is left with a long batch at the end) and writes each batch
to the store as soon as it finishes: a crash or Ctrl-C loses only the
batches in flight.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
import uuid
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from distributed import Client, LocalCluster, as_completed

from ..config import Sweep
from ..dataset import dataset_attrs
from ..variables import BALANCE_RESIDUAL_BOUND, STATUS_NO_STEADY_STATE, STATUS_NONFINITE, STATUS_RESIDUAL
from . import faults, store
from .plan import AMPLITUDE_AXIS, Plan, plan
from .progress import Progress
from .worker import BatchJob, KernelWarmup, compute_batch, run_region

DEFAULT_WORKERS = 2  # this machine has 2 cores; the kernels use one core per thread
DEFAULT_THREADS_PER_WORKER = 1


# What the summary says of each failure status (the registry's STATUS_CODES in full).
FAILURE_SUMMARY = {
    STATUS_NONFINITE: "the state became non-finite, energies NaN",
    STATUS_RESIDUAL: f"energy balance residual above {BALANCE_RESIDUAL_BOUND:g}, the integration diverged",
    STATUS_NO_STEADY_STATE: "no steady state, singular dynamic stiffness, energies NaN",
}


def plural(n: int, word: str, words: str | None = None) -> str:
    """``"1 batch"``, ``"3 batches"``."""
    return f"{n} {word if n == 1 else words or word + 's'}"


@dataclass(frozen=True)
class RunSummary:
    cases: int  # cases of the grid
    cases_done: int  # cases in the store once this run stopped
    cases_before: int  # cases in the store before this run
    work: int  # case-steps run by this run
    seconds: float  # wall time of this run
    output: Path
    failed_by_status: dict  # status code -> cases in the store that failed with it

    @property
    def cases_failed(self) -> int:
        return sum(self.failed_by_status.values())

    @property
    def interrupted(self) -> bool:
        return self.cases_done < self.cases

    @property
    def case_steps_per_second(self) -> float:
        return self.work / self.seconds if self.seconds > 0 else 0.0

    def describe(self) -> str:
        done = f"{self.cases_done} of {self.cases} cases" if self.interrupted else plural(self.cases, "case")
        before = f" ({self.cases_before} done before this run)" if self.cases_before else ""
        reasons = [f"status {code}: {FAILURE_SUMMARY[code]}" for code in sorted(self.failed_by_status)]
        if len(reasons) > 1:
            reasons = [f"{self.failed_by_status[code]} {reason}" for code, reason in
                       zip(sorted(self.failed_by_status), reasons)]
        failed = f", {self.cases_failed} failed ({'; '.join(reasons)})" if self.cases_failed else ""
        return (f"{done}{before}{failed}; {self.seconds:.1f} s wall, {self.work:.3g} case-steps at "
                f"{self.case_steps_per_second:.3g} case-steps/s; store {self.output}")


def make_plan(sweep: Sweep, amplitude_scaling: bool) -> Plan:
    return plan(sweep.grid, sweep.steps, sweep.config.batch_size, amplitude_scaling)


def cluster_size(sweep: Sweep) -> tuple[int, int]:
    """Workers and threads per worker of the local cluster."""
    c = sweep.config.cluster
    return c.workers or DEFAULT_WORKERS, c.threads_per_worker or DEFAULT_THREADS_PER_WORKER


def check_output(sweep: Sweep, amplitude_scaling: bool, overwrite: bool) -> store.StoreState | None:
    """The state of an existing store that this run may resume or replace; refuses any other."""
    state = store.read_state(sweep.output)
    if state is None or overwrite:
        return state
    if state.attrs.get("config_hash") != sweep.config_hash:
        raise ValueError(f"output: {str(sweep.output)!r} holds results of a different config "
                         f"(config_hash {state.attrs.get('config_hash', '?')[:12]}, this config "
                         f"{sweep.config_hash[:12]}); use --overwrite to replace it or --out for another store")
    if state.attrs.get("amplitude_scaling") != int(amplitude_scaling):
        made = "with" if state.attrs.get("amplitude_scaling") else "without"
        raise ValueError(f"output: {str(sweep.output)!r} was made {made} amplitude scaling; "
                         "run it the same way to resume, or use --overwrite to replace it")
    return state


def store_attrs(sweep: Sweep, amplitude_scaling: bool) -> dict:
    return dataset_attrs(
        sweep.study.integrator.name, sweep.duration, dt_setting=str(sweep.dt),
        config_name=sweep.name, config_text=sweep.text, config_hash=sweep.config_hash,
        amplitude_scaling=int(amplitude_scaling), dependency_versions=store.dependency_versions(),
    )


@contextmanager
def _ignoring_ctrl_c():
    """Ctrl-C is ignored in this block, and by the worker processes started in it: a terminal
    sends it to the whole process group, but only the client should handle it (by closing the
    cluster, which must not itself be cut short, and leaving a resumable store)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextmanager
def _deferring_ctrl_c():
    """A Ctrl-C pressed in this block takes effect at its end: a batch being written (a few
    tens of milliseconds) is written and recorded whole, and counted in the summary."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pressed = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: pressed.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if pressed:
        raise KeyboardInterrupt


@contextmanager
def connect(sweep: Sweep, scheduler: str | None = None):
    """A dask client and a description of where it runs: the scheduler at ``scheduler`` or the
    config's ``cluster.address``, or else a local cluster that is closed on exit."""
    address = scheduler or sweep.config.cluster.address
    if address:
        key = "--scheduler" if scheduler else "cluster.address"
        try:
            client = Client(address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"{key}: cannot connect to a dask scheduler at {address!r}: {exc}") from None
        with client:
            yield client, f"scheduler {address}"
        return
    workers, threads = cluster_size(sweep)
    with _ignoring_ctrl_c():
        # silence_logs: a Ctrl-C cancels the batches in flight, which workers would log as warnings.
        # The dashboard listens on this machine only, like the scheduler and workers of a local
        # cluster (":0" would open it on every interface).
        cluster = LocalCluster(n_workers=workers, threads_per_worker=threads, processes=True,
                               dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    try:
        with Client(cluster) as client:
            yield client, f"local cluster of {plural(workers, 'worker')} x {plural(threads, 'thread')}"
    finally:
        with _ignoring_ctrl_c():
            cluster.close()


def run(sweep: Sweep, *, scheduler: str | None = None, overwrite: bool = False,
        amplitude_scaling: bool = True, progress=None, echo=print) -> RunSummary:
    """Compute the batches of ``sweep`` missing from its store, writing each as it finishes.

    ``progress`` (default: a :class:`~hte_sweep.progress.Progress` on stderr)
    gets ``update(cases, case_steps)`` per finished batch and ``close()``.
    Ctrl-C stops the run: the summary says ``interrupted`` and the store
    resumes with the same call.
    """
    started = time.perf_counter()
    sweep_plan = make_plan(sweep, amplitude_scaling)
    state = check_output(sweep, amplitude_scaling, overwrite)
    done = state.done if state is not None and not overwrite else np.zeros(len(sweep_plan.batches), bool)
    finished = [b for b in sweep_plan.batches if done[b.index]]
    pending = sorted((b for b in sweep_plan.batches if not done[b.index]), key=lambda b: -b.work)
    n_amplitudes = sweep.grid.shape[AMPLITUDE_AXIS]
    scaled = f", each run at one amplitude and scaled by F0^2 to all {n_amplitudes} amplitudes" \
        if sweep_plan.reference is not None and n_amplitudes > 1 else ""
    echo(f"{sweep.name}: {plural(sweep.grid.size, 'case')} in "
         f"{plural(len(done), 'batch', 'batches')}{scaled} -> {sweep.output}")
    if finished:
        echo(f"resuming: {len(finished)} of {plural(len(done), 'batch', 'batches')} "
             f"({sum(b.n_cases for b in finished)} cases) already done")
    written = []  # batches this run has written, kept whatever stops it
    try:
        if pending:
            with connect(sweep, scheduler) as (client, where):
                echo(f"running on a {where}; dashboard {client.dashboard_link}")
                if state is not None and overwrite:
                    store.remove(sweep.output)
                if state is None or overwrite:
                    store.layout(sweep.output, sweep.grid, sweep.n_point, store_attrs(sweep, amplitude_scaling),
                                 sweep_plan.chunks, len(sweep_plan.batches))
                progress = progress or Progress(sweep.grid.size, sweep_plan.work,
                                                sum(b.n_cases for b in finished), sum(b.work for b in finished))
                _compute_into_store(client, sweep, sweep_plan, pending, progress, written)
    except KeyboardInterrupt:
        pass  # closing the client dropped the batches in flight; the summary tells what is done
    failed = {} if store.is_vacant(sweep.output) else store.failed_cases(sweep.output)
    return RunSummary(sweep.grid.size, sum(b.n_cases for b in finished + written),
                      sum(b.n_cases for b in finished), sum(b.work for b in written),
                      time.perf_counter() - started, sweep.output, failed)


def _compute_into_store(client: Client, sweep: Sweep, sweep_plan: Plan, pending, progress, written: list):
    """Submit ``pending`` batches and write each to the store as it finishes (appending it to ``written``)."""
    client.register_plugin(KernelWarmup(sweep.study))
    # The job (a few kB) travels in every task rather than scattered once: scattered data
    # dies with the workers that hold it, a task's arguments are resubmitted with it to
    # whichever worker replaces them. Each task carries its batch's planned steps.
    job = BatchJob(sweep.study.without_steps(), sweep_plan.reference)
    run_id = uuid.uuid4().hex[:8]  # task keys unique on a shared scheduler
    futures = {client.submit(compute_batch, job, b.start, b.stop, _batch_steps(sweep, job, b),
                             priority=b.work, key=f"hte-sweep-batch-{b.index}-{run_id}"): b for b in pending}
    try:
        for future in as_completed(futures):
            batch = futures.pop(future)
            results = future.result()
            with _deferring_ctrl_c():
                store.write_batch(sweep.output, batch, results)
                written.append(batch)
            progress.update(batch.n_cases, batch.work)
        faults.reached("finish")
    finally:
        progress.close()


def _batch_steps(sweep: Sweep, job: BatchJob, batch) -> np.ndarray:
    """The planned steps of the cases ``batch`` runs, flat in C order."""
    start, stop = run_region(job, batch.start, batch.stop)
    region = tuple(slice(a, b) for a, b in zip(start, stop))
    return np.ascontiguousarray(np.broadcast_to(sweep.study.steps, sweep.grid.shape)[region]).reshape(-1)
