"""Run a sweep on dask workers into its zarr store, resuming where a previous run stopped.

Internal: not part of the public API (see :mod:`hte_sweep`).

:func:`run` plans the batches (:mod:`.plan`), checks that an
existing store belongs to the same config, starts a local cluster or
connects to a scheduler, submits the batches not yet done (largest first, so
that no worker is left with a long batch at the end), lays out a new store
while they start, and writes each batch to the store as soon as it
finishes: a crash or Ctrl-C loses only the batches in flight.
"""

from __future__ import annotations

import json
import logging
import math
import re
import signal
import sys
import threading
import time
import uuid
from concurrent.futures import CancelledError
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import dask
import numpy as np
from distributed import Client, LocalCluster, as_completed

from hte_sweep.engine.integrators import TimeStepping
from hte_sweep.engine.kernels import codegen
from hte_sweep.engine.numerics import NUMERICS_VERSION
from hte_sweep.errors import EnvironmentFailure, InputError, argument
from hte_sweep.results.compute import default_threads
from hte_sweep.results.dataset import COORD_ATTRS, dataset_attrs
from hte_sweep.results.variables import (
    BALANCE_RESIDUAL_BOUND,
    STATUS_NO_STEADY_STATE,
    STATUS_NONFINITE,
    STATUS_RESIDUAL,
    VARIABLES,
)
from hte_sweep.store import faults
from hte_sweep.store.batches import StoreState, failed_cases, read_state, reset_batches, write_batches
from hte_sweep.store.integrity import (
    Damage,
    clear_chunk,
    damaged_chunks,
    delete_shard,
    describe_damage,
    missing_chunks,
    repair_metadata,
)
from hte_sweep.store.layout import clear_leftovers, dependency_versions, is_vacant, layout
from hte_sweep.store.lock import writer_lock
from hte_sweep.study.config import Sweep, differences
from hte_sweep.sweep.extend import copy_done_batches, extension, old_cases
from hte_sweep.sweep.plan import AMPLITUDE_AXIS, Plan, plan, reference_amplitude
from hte_sweep.sweep.progress import Progress
from hte_sweep.sweep.worker import BatchJob, KernelWarmup, compute_batch, run_region

DEFAULT_THREADS_PER_WORKER = 1
# A sweep expected to run at most this many case-steps (about 2 minutes of two cores) runs on
# an in-process cluster of threads, unless the config sizes the cluster: the kernels release the
# GIL, and worker processes cost seconds to start and stop (each imports the package and loads
# every kernel), 20 % of a 20 s sweep. A longer sweep, where that is lost in the run time, runs
# on worker processes, which a crash or a leak cannot take down with the run.
IN_PROCESS_WORK = 10**10
# A write holds at most 1/MIN_WRITES of a run's batches (of those that finished while the last write
# went on), so that progress moves and a stop or a crash loses little finished work.
MIN_WRITES = 16


# The store attribute of an extended store: per grid dim, the positions of the cases it held before,
# which its plan keeps apart from the others (JSON).
PLAN_SEPARATE = "plan_separate"

# What the summary says of each failure status (the registry's STATUS_CODES in full).
FAILURE_SUMMARY = {
    STATUS_NONFINITE: "the state became non-finite, energies NaN",
    STATUS_RESIDUAL: f"energy balance residual above {BALANCE_RESIDUAL_BOUND:g}, the integration diverged",
    STATUS_NO_STEADY_STATE: "no steady state, a mode that never decays, energies NaN",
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
    stopped_by: int | None = None  # the signal that stopped the run (SIGINT, SIGTERM), if one did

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
            reasons = [
                f"{self.failed_by_status[code]} {reason}"
                for code, reason in zip(sorted(self.failed_by_status), reasons)
            ]
        failed = f", {self.cases_failed} failed ({'; '.join(reasons)})" if self.cases_failed else ""
        return (
            f"{done}{before}{failed}; {self.seconds:.1f} s wall, {self.work:.3g} case-steps at "
            f"{self.case_steps_per_second:.3g} case-steps/s; store {self.output}"
        )


def make_plan(sweep: Sweep, amplitude_scaling: bool, separate=None) -> Plan:
    """The batches, balanced by the work expected of each case (its steps, fewer where it settles);
    ``separate`` marks the cases of a store being extended (:mod:`.extend`)."""
    assert sweep.study.plan is not None, "a sweep's study has its step plan"
    work = np.broadcast_to(np.ceil(sweep.study.plan.work).astype(np.int64), sweep.grid.shape)  # a view
    return plan(sweep.grid, work, sweep.config.batch_size, amplitude_scaling, separate)


def cluster_size(sweep: Sweep) -> tuple[int, int]:
    """Workers and threads per worker of the local cluster of worker processes."""
    c = sweep.config.cluster
    # One single-threaded worker per core by default: the kernels use one core per thread.
    return c.workers or default_threads(), c.threads_per_worker or DEFAULT_THREADS_PER_WORKER


def local_cluster_shape(sweep: Sweep, work: float) -> tuple[int, int, bool]:
    """``(workers, threads per worker, processes)`` of the local cluster for ``work`` case-steps:
    one in-process worker with a thread per core for a small sweep whose config does not size the
    cluster, else worker processes (:func:`cluster_size`)."""
    c = sweep.config.cluster
    if work <= IN_PROCESS_WORK and c.workers is None and c.threads_per_worker is None:
        return 1, default_threads(), False
    return (*cluster_size(sweep), True)


def check_output(sweep: Sweep, amplitude_scaling: bool, overwrite: bool):
    """``(state, extension)``: the state of an existing store that this run may resume, replace or
    extend (:mod:`.extend`; None unless it extends it); refuses any other."""
    key = sweep.output_key
    state = read_state(sweep.output, key, overwrite)
    if state is None or overwrite:
        return state, None
    if state.attrs.get("config_hash") != sweep.config_hash:
        same_scaling = state.attrs.get("amplitude_scaling") == int(amplitude_scaling)
        ext = extension(state.attrs, sweep) if same_scaling else None
        if ext is not None and amplitude_scaling and not same_reference(ext, sweep):
            ext = None  # its cases would be scaled from another amplitude than a fresh run's
        if ext is not None:
            return state, ext
        why = differences(state.attrs, sweep)
        raise InputError(
            f"{key}: {str(sweep.output)!r} holds results of a different config ({why}); "
            f"use {argument('overwrite')} to replace it or {argument('out')} for another store"
        )
    if state.attrs.get("amplitude_scaling") != int(amplitude_scaling):
        made = "with" if state.attrs.get("amplitude_scaling") else "without"
        raise InputError(
            f"{key}: {str(sweep.output)!r} was made {made} amplitude scaling; "
            f"run it the same way to resume, or use {argument('overwrite')} to replace it"
        )
    return state, None


def store_attrs(sweep: Sweep, amplitude_scaling: bool) -> dict:
    return dataset_attrs(
        sweep.study.integrator.name,
        sweep.duration,
        sweep.grid,
        dt_setting=str(sweep.dt),
        steady_state=sweep.study.steady_state,
        config_name=sweep.name,
        config_text=sweep.text,
        config_hash=sweep.config_hash,
        extension_hash=sweep.extension_hash,
        numerics_version=NUMERICS_VERSION,
        amplitude_scaling=int(amplitude_scaling),
        dependency_versions=dependency_versions(),
        **({"dt_note": note} if (note := sweep.study.dt_note()) else {}),
    )


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)  # Ctrl-C, and what a batch system or `kill` sends


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C is: the run stops and leaves a resumable store."""

    signum = signal.SIGTERM


_stops: list[int] = []  # the stop signals received during this run, first first


def _raise_stop(signum, frame):
    """The handler of the stop signals. The exception it raises can land where Python ignores it
    (in an object's ``__del__``), so the signal is also recorded for :func:`_check_stop`."""
    _stops.append(signum)
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _check_stop() -> None:
    """Stop now if a stop signal came whose exception was lost."""
    if _stops:
        raise Terminated() if _stops[0] == signal.SIGTERM else KeyboardInterrupt()


def _set_handlers(handler) -> dict:
    return {signum: signal.signal(signum, handler) for signum in STOP_SIGNALS}


def _restore_handlers(previous: dict) -> None:
    for signum, handler in previous.items():
        signal.signal(signum, handler)


@contextmanager
def _stopping_on_signals():
    """SIGTERM in this block stops the run as Ctrl-C does (:class:`Terminated`); both are
    recorded for :func:`_check_stop`."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous, unraisable = _set_handlers(_raise_stop), sys.unraisablehook

    def quiet(info):
        # A stop raised inside a __del__ is lost there and would print a traceback; it is recorded.
        if not (issubclass(info.exc_type, KeyboardInterrupt) and _stops):
            unraisable(info)

    sys.unraisablehook = quiet
    try:
        yield
    finally:
        sys.unraisablehook = unraisable
        _restore_handlers(previous)


@contextmanager
def _ignoring_ctrl_c():
    """Ctrl-C and SIGTERM are ignored in this block, and by the worker processes started in it:
    a terminal or a batch system sends them to the whole process group, but only the client
    should handle them (by closing the cluster, which must not itself be cut short, and leaving
    a resumable store); workers that died of them would leave semaphores behind."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = _set_handlers(signal.SIG_IGN)
    try:
        yield
    finally:
        _restore_handlers(previous)


@contextmanager
def _deferring_ctrl_c():
    """A Ctrl-C (or SIGTERM) in this block takes effect at its end: a batch being written (a few
    tens of milliseconds) is written and recorded whole, and counted in the summary."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pressed = []
    previous = _set_handlers(lambda signum, frame: pressed.append(signum))
    try:
        yield
    finally:
        _restore_handlers(previous)
    if pressed:
        _stops.extend(pressed)
        _check_stop()


@contextmanager
def _quiet_distributed():
    """The log lines of dask and of the event loop under it off in this block: a lost scheduler, or
    a cluster closed on Ctrl-C with batches in flight, is logged with tracebacks, and the run
    reports what happened in one line itself."""
    # dask configures levels logger by logger (distributed.client has its own), so set each.
    roots = ("distributed", "tornado", "asyncio")
    names = list(roots) + [
        name for name in logging.root.manager.loggerDict if name.startswith(tuple(f"{root}." for root in roots))
    ]
    loggers = [logging.getLogger(name) for name in names]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels):
            logger.setLevel(level)


@contextmanager
def connect(sweep: Sweep, scheduler: str | None = None, client: Client | None = None, work: float = math.inf):
    """A dask client and a description of where it runs: ``client`` as it is (left open), the
    scheduler at ``scheduler`` or the config's ``cluster.address`` (which :func:`probe_scheduler`
    should have checked), or else a local cluster for ``work`` case-steps
    (:func:`local_cluster_shape`) that is closed on exit."""
    if client is not None:
        with _quiet_distributed():
            yield client, f"client of the scheduler {client.scheduler.address}"
        return
    key, address = scheduler_address(sweep, scheduler)
    if address:
        with _quiet_distributed():
            try:
                client = Client(address, timeout=f"{CONNECT_SECONDS}s")
            except (OSError, TimeoutError) as exc:
                raise InputError(f"{key}: cannot connect to a dask scheduler at {address!r}: {exc}") from None
            try:
                with client:
                    yield client, f"scheduler {address}"
            except (OSError, TimeoutError, CancelledError) as exc:  # closing a client whose scheduler is gone
                if not client.status.startswith("clos"):
                    raise
                raise _SchedulerLost(str(exc)) from None
        return
    workers, threads, processes = local_cluster_shape(sweep, work)
    with _ignoring_ctrl_c():
        # silence_logs: a Ctrl-C cancels the batches in flight, which workers would log as warnings.
        # The dashboard listens on this machine only, like the scheduler and workers of a local
        # cluster (":0" would open it on every interface).
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=threads,
            processes=processes,
            dashboard_address="127.0.0.1:0",
            worker_dashboard_address="127.0.0.1:0",
            silence_logs=logging.ERROR,
        )
    kind = "local cluster" if processes else "local in-process cluster"
    # An in-process scheduler's address names this machine's public interface, which the
    # dashboard's link would take; the dashboard listens on 127.0.0.1 only.
    link = {} if processes else {"distributed.dashboard.link": "{scheme}://127.0.0.1:{port}/status"}
    try:
        with _quiet_distributed(), dask.config.set(link), Client(cluster) as client:
            yield client, f"{kind} of {plural(workers, 'worker')} x {plural(threads, 'thread')}"
    finally:
        with _ignoring_ctrl_c(), _quiet_distributed():
            cluster.close()


CONNECT_SECONDS = 10  # to connect to a scheduler and hear it answer


class _SchedulerLost(Exception):
    """The connection to the scheduler broke while the run was under way."""


def scheduler_address(sweep: Sweep, scheduler: str | None = None) -> tuple[str, str | None]:
    """The key and the checked address of the scheduler to run on (``scheduler``, the command's option, or
    ``cluster.address``), or ``(key, None)`` for a local cluster. ValueError naming the key for an
    address that is not ``tcp://HOST:PORT`` (``HOST:PORT`` means tcp).

    >>> from hte_sweep.study.config import parse
    >>> text = "models: [iso10068_2012_model1]\\ndirections: [z]\\nfrequency: 30\\namplitude: 1\\ntool_mass: 1\\nduration: 1\\n"
    >>> scheduler_address(parse(text, name="s"), "10.0.0.5:8786")
    ('scheduler', 'tcp://10.0.0.5:8786')
    >>> scheduler_address(parse(text, name="s"), "tls://10.0.0.5:8786")
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: scheduler: 'tls://10.0.0.5:8786': only tcp:// addresses are supported (a tls:// scheduler needs security settings that hte-sweep does not take)
    """
    key = "scheduler" if scheduler is not None else "cluster.address"
    address = scheduler if scheduler is not None else sweep.config.cluster.address
    if address is None:
        return key, None
    shown = repr(address) if len(address) <= 80 else repr(address[:77] + "...")
    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme != "tcp":
        needs = "security" if scheme == "tls" else "transport"
        raise InputError(
            f"{key}: {shown}: only tcp:// addresses are supported (a {scheme}:// scheduler "
            f"needs {needs} settings that hte-sweep does not take)"
        )
    host, colon, port = rest.rpartition(":")
    if not colon or not host or "/" in rest or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(f"{key}: {shown}: expected tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786")
    return key, f"tcp://{host}:{port}"


def probe_scheduler(address: str, key: str, timeout: float | None = None) -> None:
    """Connect to ``address`` and ask who is there, all within ``timeout`` seconds; ValueError
    naming ``key`` unless a dask scheduler answers. (Something else that accepts the connection,
    such as a web server, would otherwise keep the client waiting for ever.)"""
    import asyncio

    from distributed.comm import connect as open_comm

    timeout = CONNECT_SECONDS if timeout is None else timeout

    async def identity():
        # Connecting gives up first (a refused or unreachable address: OSError), waiting for the
        # answer last (something that accepts the connection and says nothing: TimeoutError).
        comm = await open_comm(address, timeout=0.7 * timeout)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        reply = asyncio.run(asyncio.wait_for(identity(), timeout))
    except TimeoutError:
        raise InputError(
            f"{key}: nothing at {address!r} answered as a dask scheduler within {timeout:g} s "
            "(is it one, and is it running?)"
        ) from None
    except OSError as exc:
        raise InputError(f"{key}: cannot connect to a dask scheduler at {address!r}: {exc}") from None
    except (MemoryError, ValueError, TypeError, KeyError, EOFError) as exc:  # bytes that are not dask's
        raise InputError(
            f"{key}: what answers at {address!r} is not a dask scheduler (it sent what dask "
            f"cannot read: {type(exc).__name__})"
        ) from None
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        raise InputError(
            f"{key}: what answers at {address!r} is not a dask scheduler (it says it is {kind or 'nothing dask knows'})"
        )


def check_kernels(sweep: Sweep) -> None:
    """Generate (and compile as Python) the source of every kernel the sweep needs: what can fail
    in kernel generation fails here, before any store is touched. Numba compiles on the workers."""
    method = sweep.study.integrator
    if not isinstance(method, TimeStepping):
        return
    seen = set()
    for _, _, _, chain in sweep.study.chains():
        for forcing in sweep.grid.forcings:
            kernel = (chain.n_points, chain.force_point, forcing.kernel_key())
            if kernel not in seen:
                seen.add(kernel)
                compile(codegen.source(method, forcing, chain.n_points, chain.force_point), "<kernel>", "exec")


def repair(sweep: Sweep, sweep_plan: Plan, state: StoreState, echo) -> np.ndarray:
    """The batches of a store being resumed that are done and intact: a batch whose completion flag
    or any of whose result chunks fails its checksum or is missing (a lost file) is recorded not
    done and computed again; a shard whose index fails its checksum (its chunks cannot be found) is
    deleted once its batches are recorded not done. A damaged coordinate refuses the store (EnvironmentFailure)."""
    key, path = sweep.output_key, sweep.output
    done = state.done.copy()
    for damage in state.flag_damage:
        first, last = damage.start[0], damage.stop[0] - 1
        if damage.chunk is not None:
            echo(
                f"note: the completion flag of batch {first} fails its checksum (a damaged file): "
                "the batch is computed again"
            )
        else:  # its flags are lost, and the shard cannot be written to until it is gone
            echo(
                f"note: {damage.describe()} fails its checksum (a damaged file): the completion flags of "
                f"batches {first}-{last} are lost, those batches are computed again"
            )
            delete_shard(path, damage)
    coords = [name for name in COORD_ATTRS if (path / name / "zarr.json").exists()]
    damaged_coords = damaged_chunks(path, coords)
    if damaged_coords:
        raise EnvironmentFailure(
            f"{key}: {str(path)!r}: {describe_damage(damaged_coords)} fails its "
            f"checksum (a damaged file); use {argument('overwrite')} to compute the store again"
        )
    redo: set[int] = set()
    lost_shards: list[Damage] = []  # shards whose index is damaged
    damaged: list[Damage] = []  # chunks

    n_grid = len(sweep_plan.grid.dims)
    for damage in damaged_chunks(path, list(VARIABLES)):
        batches = [
            b.index
            for b in sweep_plan.batches
            if all(
                a < hi and lo < z for a, z, lo, hi in zip(b.start, b.stop, damage.start[:n_grid], damage.stop[:n_grid])
            )
        ]
        echo(f"note: {damage.describe()} fails its checksum (a damaged file): {_which(batches)} computed again")
        redo.update(batches)
        (lost_shards if damage.chunk is None else damaged).append(damage)
    kept = [b for b in sweep_plan.batches if done[b.index] and b.index not in redo]
    for missing, batches in sorted(missing_chunks(path, kept, n_grid).items()):
        echo(f"note: {missing.describe()} is missing (a lost file): {_which(batches)} computed again")
        redo.update(batches)
    again = sorted(i for i in redo if done[i])
    if again:
        reset_batches(path, again)
        done[again] = False
    for damage in lost_shards:
        delete_shard(path, damage)  # once its batches are recorded not done
    for damage in damaged:
        clear_chunk(path, damage)
    return done


def _which(batches, limit: int = 8) -> str:
    """``batch 3 is``, ``batches 3, 4 are``; runs of three or more as ranges, and at most ``limit``
    items, the rest counted.

    >>> _which([7, 0, 1, 2, 3, 5, 9, 10])
    'batches 0-3, 5, 7, 9, 10 are'
    >>> _which(range(0, 40, 2), limit=3)
    'batches 0, 2, 4 and 17 more (20 in all) are'
    """
    batches = sorted(set(batches))
    if len(batches) == 1:
        return f"batch {batches[0]} is"
    runs: list[list[int]] = []
    for b in batches:
        if runs and b == runs[-1][1] + 1:
            runs[-1][1] = b
        else:
            runs.append([b, b])
    items = []  # (text, batches it stands for)
    for first, last in runs:
        if last - first >= 2:
            items.append((f"{first}-{last}", last - first + 1))
        else:
            items += [(str(b), 1) for b in range(first, last + 1)]
    shown = ", ".join(text for text, _ in items[:limit])
    if len(items) <= limit:
        return f"batches {shown} are"
    left = len(batches) - sum(n for _, n in items[:limit])
    return f"batches {shown} and {left:,} more ({len(batches):,} in all) are"


def run_sweep(
    sweep: Sweep,
    *,
    scheduler: str | None = None,
    client: Client | None = None,
    overwrite: bool = False,
    amplitude_scaling: bool = True,
    progress=None,
    echo=print,
) -> RunSummary:
    """Compute the batches of ``sweep`` missing from its store, writing each as it finishes.

    ``client``, a connected :class:`distributed.Client`, is used as it is and
    left open (``scheduler`` and the config's ``cluster`` are then not used).
    ``progress`` (default: a :class:`~hte_sweep.progress.Progress` on stderr)
    gets ``update(cases, case_steps)`` per finished batch and ``close()``; a
    class is made as ``Progress`` is, once the cases already done are known.
    Ctrl-C stops the run: the summary says ``interrupted`` and the store
    resumes with the same call.
    """
    started = time.perf_counter()
    if client is not None:
        if not isinstance(client, Client):
            raise InputError(f"client: expected a distributed.Client, got {type(client).__name__}")
        if client.asynchronous or client.status != "running":
            state = "asynchronous" if client.asynchronous else client.status
            raise InputError(f"client: the dask client is {state}; a running synchronous client is needed")
        address_key, address = "client", client.scheduler.address
    else:
        address_key, address = scheduler_address(sweep, scheduler)  # a bad address fails before anything
    sweep_plan = make_plan(sweep, amplitude_scaling)
    check_kernels(sweep)
    if address and client is None:
        probe_scheduler(address, address_key)  # before the store is locked or touched
    _stops.clear()
    with writer_lock(sweep.output, sweep.output_key, echo), _stopping_on_signals():
        return _run_locked(
            sweep,
            scheduler,
            client,
            overwrite,
            amplitude_scaling,
            progress,
            echo,
            started,
            sweep_plan,
            address_key,
            address,
        )


def _run_locked(
    sweep, scheduler, client, overwrite, amplitude_scaling, progress, echo, started, sweep_plan, address_key, address
) -> RunSummary:
    """:func:`run` once it holds the store's lock."""
    if not overwrite:
        repair_metadata(sweep.output, sweep.output_key, echo)
    state, ext = check_output(sweep, amplitude_scaling, overwrite)
    if ext is not None:
        state, sweep_plan = _extend(sweep, amplitude_scaling, state, ext, echo)
    elif state is not None and not overwrite and PLAN_SEPARATE in state.attrs:
        # An extended store's batches are those of the plan that kept its old cases apart.
        sweep_plan = make_plan(sweep, amplitude_scaling, separated(state.attrs, sweep.grid.shape))
    if state is not None and not overwrite:
        clear_leftovers(sweep.output)  # of a run killed while replacing the store
        done = repair(sweep, sweep_plan, state, echo)
    else:
        done = np.zeros(len(sweep_plan.batches), bool)
    finished = [b for b in sweep_plan.batches if done[b.index]]
    pending = sorted((b for b in sweep_plan.batches if not done[b.index]), key=lambda b: -b.work)
    n_amplitudes = sweep.grid.shape[AMPLITUDE_AXIS]
    scaled = (
        f", each run at one amplitude and scaled by F0^2 to all {n_amplitudes} amplitudes"
        if sweep_plan.reference is not None and n_amplitudes > 1
        else ""
    )
    echo(
        f"{sweep.name}: {plural(sweep.grid.size, 'case')} in "
        f"{plural(len(done), 'batch', 'batches')}{scaled} -> {sweep.output}"
    )
    if finished:
        echo(
            f"resuming: {len(finished)} of {plural(len(done), 'batch', 'batches')} "
            f"({sum(b.n_cases for b in finished)} cases) already done"
        )
    written: list = []  # batches this run has written, kept whatever stops it
    stopped_by = None
    try:
        if pending:
            with connect(sweep, scheduler, client, sum(b.work for b in pending)) as (client, where):
                echo(f"running on a {where}; dashboard {client.dashboard_link}")
                # The store is laid out while the first batches compute (none is written before).
                # Should that fail, the futures are dropped with this frame, which cancels them.
                futures = _submit(client, sweep, sweep_plan, pending)
                if state is None or overwrite:
                    layout(
                        sweep.output,
                        sweep.grid,
                        sweep.n_point,
                        store_attrs(sweep, amplitude_scaling),
                        sweep_plan.chunks,
                        len(sweep_plan.batches),
                        replace=state is not None,
                    )
                if progress is None or isinstance(progress, type):
                    progress = (progress or Progress)(
                        sweep.grid.size,
                        sweep_plan.work,
                        sum(b.n_cases for b in finished),
                        sum(b.work for b in finished),
                    )
                _write_as_completed(futures, sweep, progress, written)
    except KeyboardInterrupt as exc:
        # Closing the client dropped the batches in flight; the summary tells what is done.
        stopped_by = getattr(exc, "signum", signal.SIGINT)
    except _SchedulerLost as exc:
        where = f"the dask scheduler at {address}" if address else "the local cluster's scheduler"
        done_cases = sum(b.n_cases for b in finished + written)
        reason = str(exc) or "connection closed"
        raise EnvironmentFailure(
            f"{address_key if address else 'cluster'}: lost {where} ({reason}); "
            f"{done_cases} of {sweep.grid.size} cases are in the store, run the same "
            "command again to resume"
        ) from None
    except EnvironmentFailure as exc:
        done_cases = sum(b.n_cases for b in finished + written)
        raise EnvironmentFailure(
            f"{exc}; {done_cases} of {sweep.grid.size} cases are in the store, run the same command again to resume"
        ) from None
    failed = {} if is_vacant(sweep.output) else failed_cases(sweep.output)
    return RunSummary(
        sweep.grid.size,
        sum(b.n_cases for b in finished + written),
        sum(b.n_cases for b in finished),
        sum(b.work for b in written),
        time.perf_counter() - started,
        sweep.output,
        failed,
        stopped_by,
    )


def _extend(sweep: Sweep, amplitude_scaling: bool, state: StoreState, ext, echo):
    """Put a store of the new grid, holding every batch of the old store's cases, in place of it
    (:mod:`.extend`); its state and the plan of the new grid."""
    sweep_plan = make_plan(sweep, amplitude_scaling, ext.old_cases(sweep.grid.shape))
    copied = []

    def fill(building):
        copied.append(copy_done_batches(sweep, sweep_plan, ext, building))

    attrs = store_attrs(sweep, amplitude_scaling) | {PLAN_SEPARATE: json.dumps([p.tolist() for p in ext.positions])}
    layout(
        sweep.output,
        sweep.grid,
        sweep.n_point,
        attrs,
        sweep_plan.chunks,
        len(sweep_plan.batches),
        replace=True,
        fill=fill,
    )
    echo(
        f"extending {sweep.output} by {ext.describe()}: its {copied[0][1]} cases kept "
        f"({copied[0][0]} of {len(sweep_plan.batches)} batches), the others computed"
    )
    new_state = read_state(sweep.output, sweep.output_key)
    assert new_state is not None  # laid out just now
    return new_state, sweep_plan


def same_reference(ext, sweep: Sweep) -> bool:
    """Whether the amplitude that scaling runs is the same in the old grid as in the new."""
    old_amplitudes = sweep.grid.amplitude[ext.positions[AMPLITUDE_AXIS]]
    old = reference_amplitude(replace(sweep.grid, amplitude=old_amplitudes))
    new = reference_amplitude(sweep.grid)
    if old is None or new is None:
        return old is new
    return float(old_amplitudes[old]) == float(sweep.grid.amplitude[new])


def separated(attrs: dict, shape) -> np.ndarray:
    """The cases that an extended store held before (its attribute :data:`PLAN_SEPARATE`), grid-shaped."""
    return old_cases(json.loads(attrs[PLAN_SEPARATE]), shape)


def _submit(client: Client, sweep: Sweep, sweep_plan: Plan, pending) -> dict:
    """Submit the ``pending`` batches, largest first; their futures, each mapped to its batch."""
    client.register_plugin(KernelWarmup(sweep.study))
    # The job (a few kB) travels in every task rather than scattered once: scattered data
    # dies with the workers that hold it, a task's arguments are resubmitted with it to
    # whichever worker replaces them. Each task carries its batch's planned steps.
    job = BatchJob(sweep.study.without_steps(), sweep_plan.reference)
    run_id = uuid.uuid4().hex[:8]  # task keys unique on a shared scheduler
    return {
        client.submit(
            compute_batch,
            job,
            b.start,
            b.stop,
            _batch_steps(sweep, job, b),
            priority=b.work,
            key=f"hte-sweep-batch-{b.index}-{run_id}",
        ): b
        for b in pending
    }


def _write_as_completed(futures: dict, sweep: Sweep, progress, written: list) -> None:
    """Write the batches of ``futures`` to the store as they finish, appending each written to
    ``written`` and removing its future from ``futures``. The batches that finished while the last
    write went on are written together: a shard is rewritten once for all of them, not once for
    each (a batch of 8 cases takes some 40 ms to write alone, longer than it takes to compute)."""
    per_write = max(1, len(futures) // MIN_WRITES)
    try:
        for finished in as_completed(list(futures)).batches():
            for at in range(0, len(finished), per_write):
                held: list = []  # (batch, results) of those finished, in the order they finished
                try:
                    for future in finished[at : at + per_write]:
                        held.append((futures.pop(future), _result(future)))
                finally:  # a lost scheduler or a stop: what finished is kept
                    with _deferring_ctrl_c():
                        write_batches(sweep.output, held, sweep.output_key)
                        written.extend(batch for batch, _ in held)
                for batch, _ in held:
                    progress.update(batch.n_cases, batch.work)
                _check_stop()
        faults.reached("finish")
    finally:
        progress.close()


def _result(future):
    """The results of a finished batch; :class:`_SchedulerLost` if the scheduler was lost."""
    try:
        return future.result()
    except (CancelledError, OSError, TimeoutError) as exc:
        if future.status == "error":  # the task itself failed: a bug, with its traceback
            raise
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        reason = re.sub(r"^in <[^>]*>: ", "", reason)  # dask's description of its connection
        raise _SchedulerLost(reason.removesuffix(".")) from None


def _batch_steps(sweep: Sweep, job: BatchJob, batch):
    """The step plan of the cases ``batch`` runs, flat in C order."""
    start, stop = run_region(job, batch.start, batch.stop)
    region = tuple(slice(a, b) for a, b in zip(start, stop))
    assert sweep.study.plan is not None, "a sweep's study has its step plan"
    return sweep.study.plan.map(
        lambda a: np.ascontiguousarray(np.broadcast_to(a, sweep.grid.shape)[region]).reshape(-1)
    )
