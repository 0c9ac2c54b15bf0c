"""What runs on a dask worker: one batch of a sweep, and the kernel warm-up when a worker joins.

Internal: not part of the public API (see :mod:`hte_sweep`).

A task receives the study (without its step table, a few kB) and its
batch's region and planned steps; :func:`compute_batch` runs the cases of
the region (at the reference amplitude only, with amplitude scaling) and
returns the results shaped as the region of the store.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from distributed import WorkerPlugin

from hte_sweep.results.compute import compile_kernels, compute
from hte_sweep.results.variables import VARIABLES, scale_to_amplitude, scaled_nonfinite
from hte_sweep.study.build import StepPlan, Study
from hte_sweep.study.cases import Grid
from hte_sweep.sweep.plan import AMPLITUDE_AXIS


@dataclass(frozen=True)
class BatchJob:
    """What a worker needs to compute any batch of a sweep, besides the batch's own steps."""

    study: Study  # without its step table
    reference: int | None  # the amplitude index run when scaling; None runs every amplitude


def region_cases(grid: Grid, start, stop):
    """Cases of the region [start, stop) of ``grid``, in C order, and their flat indices."""
    index = np.ravel_multi_index(
        np.meshgrid(*(np.arange(a, b) for a, b in zip(start, stop)), indexing="ij"), grid.shape
    ).ravel()
    return grid.cases(index), index


def run_region(job: BatchJob, start, stop) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The region a batch runs: with scaling, only the reference amplitude of [start, stop)."""
    run_start, run_stop = list(start), list(stop)
    if job.reference is not None:
        run_start[AMPLITUDE_AXIS], run_stop[AMPLITUDE_AXIS] = job.reference, job.reference + 1
    return tuple(run_start), tuple(run_stop)


def compute_batch(
    job: BatchJob, start: tuple[int, ...], stop: tuple[int, ...], plan: StepPlan
) -> dict[str, np.ndarray]:
    """Results of the region [start, stop), each shaped region shape + the variable's own dims.

    ``plan`` is the planned steps of the cases :func:`run_region` gives, flat in C order.
    """
    run_start, run_stop = run_region(job, start, stop)
    cases, _ = region_cases(job.study.grid, run_start, run_stop)
    flat = compute(job.study, cases, plan, threads=1)
    run_shape = tuple(b - a for a, b in zip(run_start, run_stop))
    results = {k: v.reshape(run_shape + v.shape[1:]) for k, v in flat.items()}
    if job.reference is None:
        return results
    amplitude = job.study.grid.amplitude[start[AMPLITUDE_AXIS] : stop[AMPLITUDE_AXIS]]
    scaled = scale_to_amplitudes(results, amplitude, job.study.grid.amplitude[job.reference])
    redo = scaled_nonfinite(scaled)
    if redo.any():
        _compute_directly(job, start, np.argwhere(redo), plan.map(lambda a: a.reshape(run_shape)), scaled)
    return scaled


def _compute_directly(job: BatchJob, start, where: np.ndarray, run_plan: StepPlan, results) -> None:
    """Compute the cases at region indices ``where`` (rows of indices) as they are, into ``results``
    (whose scaled values over- or underflowed); ``run_plan`` is the plan of the reference region."""
    at_reference = where.copy()
    at_reference[:, AMPLITUDE_AXIS] = 0  # steps do not depend on the amplitude
    plan = run_plan.map(lambda a: a[tuple(at_reference.T)])
    index = np.ravel_multi_index(tuple((where + np.asarray(start)).T), job.study.grid.shape)
    flat = compute(job.study, job.study.grid.cases(index), plan, threads=1)
    for name, values in flat.items():
        results[name][tuple(where.T)] = values


def scale_to_amplitudes(
    results: dict[str, np.ndarray], amplitude: np.ndarray, reference: float
) -> dict[str, np.ndarray]:
    """Results at every ``amplitude`` from those at the ``reference`` amplitude (amplitude axis 1),
    each variable as the registry says it scales.

    >>> r = {"work": np.full((1, 1, 1, 1, 1), 2.0), "dt": np.full((1, 1, 1, 1, 1), 1e-4),
    ...      "balance_residual": np.full((1, 1, 1, 1, 1), 1e-9)}
    >>> out = scale_to_amplitudes(r, np.array([0.0, 100.0, 200.0]), 100.0)
    >>> out["work"].ravel().tolist(), out["dt"].ravel().tolist(), out["balance_residual"].ravel().tolist()
    ([0.0, 2.0, 8.0], [0.0001, 0.0001, 0.0001], [0.0, 1e-09, 1e-09])
    """
    amplitude = np.asarray(amplitude, dtype=float)
    scaled = {}
    for name, values in results.items():
        trailing = (1,) * (values.ndim - AMPLITUDE_AXIS - 1)
        factor = (amplitude / reference).reshape((-1,) + trailing)  # exactly 1 at the reference
        zero_force = (amplitude == 0).reshape((-1,) + trailing)
        scaled[name] = scale_to_amplitude(VARIABLES[name], values, factor, zero_force)
    return scaled


class KernelWarmup(WorkerPlugin):
    """Compile the sweep's kernels (or load them from numba's disk cache) once per worker process."""

    name = "hte-sweep-kernels"

    def __init__(self, study: Study):
        self.study = study.without_steps()

    def setup(self, worker):
        compile_kernels(self.study)
