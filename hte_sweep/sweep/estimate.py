"""What ``hte-sweep validate`` prints: the grid, its work, an estimated run time, the store's state.

Internal: not part of the public API (see :mod:`hte_sweep`).

The run time is estimated from a calibration on this machine (:func:`calibrate`),
not from nominal costs:

- every kernel the sweep needs is compiled (or loaded from the disk cache),
  and the time that takes is measured; the run then finds it in the cache;
- each kernel is run on one full tile of 8 cases for some thousands of steps,
  which gives its cost per tile and step (a tile costs the same however many of
  its lanes hold cases, so a group of 3 cases costs as much as one of 8);
- ``engine.compute`` of a few cases of one step each gives the cost per case
  besides the steps (packing, the end of the energy sums, the derived variables);
- one batch of the plan's largest shape is written to a scratch store, which
  gives the client's cost per batch (the client writes the batches one at a time).

The compute of a batch is then the sum over its groups of cases (same kernel
and step count) of tiles x steps x the cost per tile-step, plus its cases x
the cost per case; batches run in parallel on the workers' threads, no faster
than the largest batch, while the client writes them one after the other.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from hte_sweep.engine.integrators import TimeStepping
from hte_sweep.engine.kernels import codegen, lanes
from hte_sweep.errors import argument
from hte_sweep.results.variables import VARIABLES, extra_sizes
from hte_sweep.store.batches import batch_versions, read_state, write_batch
from hte_sweep.store.integrity import DamagedStore, describe_root_damage
from hte_sweep.store.layout import case_bytes, layout, shard_shape
from hte_sweep.study.build import StepPlan
from hte_sweep.study.cases import GRID_DIMS
from hte_sweep.study.config import Sweep, differences
from hte_sweep.study.gloves import BARE_HAND
from hte_sweep.sweep.extend import extension
from hte_sweep.sweep.plan import AMPLITUDE_AXIS, Batch, Plan
from hte_sweep.sweep.progress import format_seconds
from hte_sweep.sweep.runner import local_cluster_shape, make_plan, plural, store_attrs

# Imports, the local cluster's start and stop and the store's layout: with worker processes
# (each loading the kernels), and in-process.
CLUSTER_START_SECONDS = 5.0
IN_PROCESS_START_SECONDS = 2.0
CALIBRATION_SECONDS = 0.02  # of kernel running per measurement
CACHED_SECONDS = 1.5  # a kernel that takes less than this to get was loaded from the disk cache
SAMPLE_CASES = 32  # cases of the per-case measurement


@dataclass
class Calibration:
    """Costs measured on this machine; see the module docstring."""

    kernel_seconds: dict = field(default_factory=dict)  # (points, force point) -> compile or load [s]
    tile_step_seconds: dict = field(default_factory=dict)  # (points, force point) -> per tile and step [s]
    case_seconds: float = 0.0  # per case, besides its steps
    batch_write_seconds: float = 0.0  # per batch written by the client

    @property
    def compile_seconds(self) -> float:
        return sum(self.kernel_seconds.values())

    @property
    def compiled_now(self) -> bool:
        return any(s >= CACHED_SECONDS for s in self.kernel_seconds.values())


def _kernels(sweep: Sweep) -> dict[tuple, tuple]:
    """(points, force point, forcing kernel) of every kernel the sweep needs -> a (model, direction,
    forcing) that uses it."""
    found: dict = {}
    for model, direction, glove, chain in sweep.study.chains():
        for forcing in sweep.grid.forcings:
            found.setdefault(
                (chain.n_points, chain.force_point, forcing.kernel_key()), (model, direction, glove, forcing)
            )
    return found


def _best_of(repeats: int, action) -> float:
    best = math.inf
    for _ in range(repeats):
        started = time.perf_counter()
        action()
        best = min(best, time.perf_counter() - started)
    return best


def calibrate(sweep: Sweep, sweep_plan: Plan) -> Calibration:
    """Measure the costs of the module docstring for ``sweep`` on this machine (a few seconds, plus
    the compile time of kernels not in the disk cache)."""
    study, grid = sweep.study, sweep.grid
    calibration = Calibration()
    method = study.integrator
    if isinstance(method, TimeStepping):
        for key, (model, direction, glove, forcing) in _kernels(sweep).items():
            p, fp, _ = key
            started = time.perf_counter()
            codegen.kernel(method, forcing, p, fp)
            calibration.kernel_seconds[key] = time.perf_counter() - started
            system = study.system(model, direction, glove, float(grid.tool_mass[0]))
            frequency = float(np.median(grid.frequency))
            dt = 1.0 / (frequency * method.steps_per_period)
            record = forcing.realisation(0)  # a random force's first record
            par = lanes.pack(
                method, record, [system] * codegen.TILE, np.full(codegen.TILE, frequency), np.ones(codegen.TILE), dt
            )
            n_steps = 1024

            def tile_run():  # called within this iteration only
                lanes.Lanes(method, record, p, fp, par, forcings=[record] * codegen.TILE).run(n_steps)  # noqa: B023

            while True:
                seconds = _best_of(1, tile_run)
                if seconds >= CALIBRATION_SECONDS or n_steps >= 1 << 24:
                    break
                n_steps *= 4
            calibration.tile_step_seconds[key] = _best_of(3, tile_run) / n_steps
    from hte_sweep.results.compute import compute

    index = np.arange(min(SAMPLE_CASES, grid.size))
    cases = study.cases(index)
    ones, zeros = np.ones(len(index), dtype=np.int64), np.zeros(len(index), dtype=np.int64)
    one_step = StepPlan(ones, zeros, np.zeros(len(index)), ones.astype(float))
    calibration.case_seconds = _best_of(2, lambda: compute(study, cases, one_step, threads=1)) / len(index)
    calibration.batch_write_seconds = _batch_write_seconds(sweep, sweep_plan)
    return calibration


def _batch_write_seconds(sweep: Sweep, sweep_plan: Plan) -> float:
    """Time to write the plan's largest batch, in a scratch store of the region of its shards: the
    mean of a write into empty shards and one into shards already full (a batch's write rewrites
    every shard it touches, and a run's shards fill as it goes)."""
    largest = max(sweep_plan.batches, key=lambda b: b.n_cases)
    g = sweep.grid
    shards = shard_shape(g.dims, g.shape, sweep_plan.chunks, len(sweep_plan.batches), case_bytes(sweep.n_point))
    first = tuple(a // shards[d] * shards[d] for d, a in zip(g.dims, largest.start))
    last = tuple(min(-(-b // shards[d]) * shards[d], n) for d, b, n in zip(g.dims, largest.stop, g.shape))
    grid = g.region({d: slice(a, b) for d, a, b in zip(g.dims, first, last)})
    sizes = extra_sizes(sweep.n_point)

    def results(shape):
        return {
            name: np.ones(shape + tuple(sizes[d] for d in var.dims), dtype=var.dtype) for name, var in VARIABLES.items()
        }

    start = tuple(a - f for a, f in zip(largest.start, first))
    stop = tuple(b - f for b, f in zip(largest.stop, first))
    batch = Batch(0, start, stop, largest.n_cases, 0, g.dims)
    with tempfile.TemporaryDirectory(prefix="hte-sweep-calibration-") as scratch:
        path = Path(scratch) / "scratch.zarr"
        # One batch in the layout: the scratch store's shards are the whole region, as the real ones.
        layout(path, grid, sweep.n_point, store_attrs(sweep, True), sweep_plan.chunks, 1)
        batch_results = results(batch.shape)
        into_empty = _best_of(1, lambda: write_batch(path, batch, batch_results))
        write_batch(path, Batch(0, (0,) * len(g.dims), grid.shape, grid.size, 0, g.dims), results(grid.shape))
        into_full = _best_of(2, lambda: write_batch(path, batch, batch_results))
        return (into_empty + into_full) / 2


def batch_seconds(sweep: Sweep, sweep_plan: Plan, calibration: Calibration) -> np.ndarray:
    """Compute time of every batch of ``sweep_plan`` on one thread [s]."""
    study, grid = sweep.study, sweep.grid
    kernel_ids: dict = {}
    names = [name for name, _ in grid.gloves] or [BARE_HAND]
    # (model, direction, forcing, 1, 1, 1[, glove]): the kernel of every case but for the broadcast dims
    kernel_of = np.empty(
        (len(grid.models), len(grid.directions), len(grid.forcings), 1, 1, 1) + ((len(names),) if grid.gloves else ()),
        dtype=np.int64,
    )
    for i, model in enumerate(grid.models):
        for j, direction in enumerate(grid.directions):
            for g, glove in enumerate(names):
                chain = study.chain(model, direction, glove)
                for w, forcing in enumerate(grid.forcings):
                    key = (chain.n_points, chain.force_point, forcing.kernel_key())
                    kernel_of[(i, j, w, 0, 0, 0, g)[: kernel_of.ndim]] = kernel_ids.setdefault(key, len(kernel_ids))
    per_tile_step = np.zeros(len(kernel_ids))
    for key, k in kernel_ids.items():
        per_tile_step[k] = calibration.tile_step_seconds.get(key, 0.0)
    stepping = isinstance(study.integrator, TimeStepping)
    out = np.empty(len(sweep_plan.batches))
    for n, batch in enumerate(sweep_plan.batches):
        region = [slice(a, b) for a, b in zip(batch.start, batch.stop)]
        amplitudes = batch.shape[AMPLITUDE_AXIS] if sweep_plan.reference is None else 1
        cases = batch.n_cases // batch.shape[AMPLITUDE_AXIS] * amplitudes
        seconds = cases * calibration.case_seconds
        if stepping:
            # Steps do not depend on the amplitude: the study's plan has that axis of length 1.
            at = tuple(region[:AMPLITUDE_AXIS] + [slice(0, 1)] + region[AMPLITUDE_AXIS + 1 :])
            assert study.plan is not None, "a time-stepping study has its step plan"
            steps, m, work = study.plan.steps[at], study.plan.period_steps[at], study.plan.work[at]
            whole_dims = [slice(None)] * 3 + region[len(GRID_DIMS) : kernel_of.ndim]
            kernel = kernel_of[tuple(region[:3] + whole_dims)]
            kernel = np.broadcast_to(kernel[(...,) + (None,) * (steps.ndim - kernel.ndim)], steps.shape)
            whole = m == 0
            # A run of the whole duration: lanes of one kernel and step count share tiles throughout.
            if whole.any():
                groups, lanes_per_group = np.unique(np.stack([kernel[whole], steps[whole]]), axis=1, return_counts=True)
                tiles = np.ceil(lanes_per_group * amplitudes / codegen.TILE)
                seconds += float(np.sum(tiles * groups[1] * per_tile_step[groups[0]]))
            # Whole periods: lanes that settle leave the tiles, so the tiles carry the expected work.
            if (~whole).any():
                seconds += float(np.sum(work[~whole] * amplitudes / codegen.TILE * per_tile_step[kernel[~whole]]))
        out[n] = seconds
    return out


@dataclass(frozen=True)
class Estimate:
    """A run's estimated wall time and its parts [s]."""

    wall: float
    compute: float  # on one thread, every batch
    largest_batch: float
    writing: float  # the client's batch writes
    compile: float  # still to be paid by the workers


def estimate(sweep: Sweep, sweep_plan: Plan, calibration: Calibration) -> Estimate:
    """The wall time of running ``sweep_plan`` on the sweep's cluster (its whole plan, as a new store)."""
    per_batch = batch_seconds(sweep, sweep_plan, calibration)
    writing = len(sweep_plan.batches) * calibration.batch_write_seconds
    processes = True
    if sweep.config.cluster.address:
        slots, start = None, 0.0
        # The workers of another machine compile what this one has just compiled, once per machine.
        compile_ = calibration.compile_seconds
    else:
        workers, threads, processes = local_cluster_shape(sweep, sweep_plan.work)
        start = CLUSTER_START_SECONDS if processes else IN_PROCESS_START_SECONDS
        slots, compile_ = workers * threads, 0.0  # cached now, for the run
    compute = float(per_batch.sum())
    largest = float(per_batch.max(initial=0.0))
    parallel = compute if slots is None else max(compute / slots, largest)
    if slots is not None and not processes:
        # In-process, the client's writes and the workers' Python share one interpreter lock.
        return Estimate(parallel + writing + start, compute, largest, writing, compile_)
    return Estimate(max(parallel, writing) + start + compile_, compute, largest, writing, compile_)


def describe(sweep: Sweep) -> list[str]:
    """The lines of ``hte-sweep validate``."""
    g = sweep.grid
    words = {
        "model": ("model",),
        "direction": ("direction",),
        "forcing": ("waveform",),
        "frequency": ("frequency", "frequencies"),
        "amplitude": ("amplitude",),
        "tool_mass": ("tool mass", "tool masses"),
        "glove": ("glove",),
        "realisation": ("realisation",),
        "sample": ("sample",),
    }
    names = [words.get(dim, (f"value of {dim}", f"values of {dim}")) for dim in g.dims]
    counts = " x ".join(plural(n, *name) for n, name in zip(g.shape, names))
    lines = [
        f"grid: {counts} = {plural(g.size, 'case')}",
        f"integrator {sweep.study.integrator.name}, duration {sweep.duration:g} s, dt {sweep.dt}",
    ]

    note = sweep.study.dt_note()
    if note:
        lines.append(note)
    index_stage = None
    if getattr(sweep, "sensitivity", None) is not None:
        lines.append(sweep.sensitivity.describe())
        count, each = index_stage_cost(sweep)
        index_stage = count * each
        lines.append(
            f"index stage: {count:,} Sobol analyses (outputs x directions x grid points) of "
            f"{each:.2g} s each measured here, about {format_seconds(index_stage)} after the samples"
        )
    address = sweep.config.cluster.address
    scaled = make_plan(sweep, True)
    calibration = calibrate(sweep, scaled)
    lines += _calibration_lines(calibration, bool(address))
    for scaling in (True, False):
        # Scaling changes the work of a batch, never its region: one plan serves both.
        p = (
            scaled
            if scaling
            else replace(
                scaled,
                reference=None,
                batches=tuple(replace(b, work=b.work * b.shape[AMPLITUDE_AXIS]) for b in scaled.batches),
            )
        )
        runs = g.size if p.reference is None else g.size // g.shape[AMPLITUDE_AXIS]
        how = "with amplitude scaling" if scaling else "without amplitude scaling"
        e = estimate(sweep, p, calibration)
        if address:
            when = (
                f"about {format_seconds(e.compute)} of one core's time, the largest batch "
                f"{format_seconds(e.largest_batch)}, plus {format_seconds(e.compile)} to compile kernels "
                "on each worker machine without them cached"
            )
        else:
            workers, threads, processes = local_cluster_shape(sweep, p.work)
            where = "" if processes else "in-process "
            when = (
                f"about {format_seconds(e.wall)} on {plural(workers, where + 'worker')} x {plural(threads, 'thread')}"
            )
            if index_stage is not None:
                when += f", {format_seconds(e.wall + index_stage)} with the index stage"
        full = float(sweep.steps.sum()) / (1 if p.reference is None else g.shape[AMPLITUDE_AXIS])
        without = f" ({full:.3g} without the periodic steady state)" if full > p.work else ""
        lines.append(
            f"{how}: {plural(runs, 'case')} run, {p.work:.3g} case-steps{without} in "
            f"{plural(len(p.batches), 'batch', 'batches')}; {when}"
        )
    lines.append(f"output: {sweep.output} ({_output_state(sweep)})")
    return lines


def _calibration_lines(c: Calibration, remote: bool) -> list[str]:
    lines = []
    if c.kernel_seconds:
        how = "compiled" if c.compiled_now else "loaded from the disk cache"
        where = "; the run finds them cached" if not remote else ""
        lines.append(f"kernels: {plural(len(c.kernel_seconds), 'kernel')} {how} in {c.compile_seconds:.1f} s{where}")
        tiles = ", ".join(
            f"{s * 1e9 / codegen.TILE:.3g} ns per case-step ({p} points)"
            for (p, _, _), s in sorted(c.tile_step_seconds.items())
        )
        lines.append(
            f"estimated from a calibration run on this machine: {tiles} in full tiles of "
            f"{codegen.TILE} cases, {c.case_seconds * 1e3:.2g} ms per case besides its steps, "
            f"{c.batch_write_seconds:.2g} s per batch written"
        )
    else:
        lines.append(
            f"estimated from a calibration run on this machine: {c.case_seconds * 1e3:.2g} ms per "
            f"case, {c.batch_write_seconds:.2g} s per batch written"
        )
    return lines


def index_stage_cost(sweep: Sweep) -> tuple[int, float]:
    """(analyses, seconds of one) of the index stage of a sensitivity study: one SALib analysis per output,
    direction and grid point, the seconds measured on a random sample of the study's size."""
    from SALib.analyze import sobol as sobol_analyze  # the full path: SALib issue #663

    from hte_sweep.study.sensitivity import CONF_LEVEL, NUM_RESAMPLES, QUANTITIES

    spec, grid = sweep.sensitivity, sweep.grid
    # As the analysis takes them: a quantity per model (D_K per pair), per direction and their total
    # (where there are several), per grid point of the dims other than model, direction and sample.
    per_quantity = sum(len(grid.models) if QUANTITIES[q][0] else 1 for q in spec.outputs)
    directions = len(grid.directions) + (len(grid.directions) > 1)
    points = grid.size // (len(grid.models) * len(grid.directions) * spec.n_rows)
    count = per_quantity * directions * points
    y = np.random.default_rng(0).random(spec.n_rows)

    def one():
        sobol_analyze.analyze(
            spec.problem(), y, calc_second_order=True, num_resamples=NUM_RESAMPLES, conf_level=CONF_LEVEL, seed=1
        )

    return count, _best_of(2, one)


def _output_state(sweep: Sweep) -> str:
    # Refuses a path that is not a sweep store, as run does; takes no lock (it only reads).
    try:
        state = read_state(sweep.output, sweep.output_key)
    except DamagedStore:
        return describe_root_damage(sweep.output, repr(str(sweep.output / "zarr.json")))
    if state is None:
        return "new"
    if state.attrs.get("config_hash") != sweep.config_hash:
        ext = extension(state.attrs, sweep)
        if ext is not None:
            return f"holds this config's cases but those of {ext.describe()}: run extends it, computing those only"
        why = differences(state.attrs, sweep)
        return f"holds results of a different config ({why}): run refuses it without {argument('overwrite')}"
    releases = batch_versions(sweep.output)
    by = "; written by " + ", ".join(f"hte-sweep {v} ({n})" for v, n in releases.items()) if releases else ""
    return f"{int(np.sum(state.done))} of {len(state.done)} batches done{by}"
