"""What ``hte-sweep validate`` prints: the grid, its work, an estimated run time, the store's state.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import numpy as np

from ..config import Sweep
from . import store
from .plan import AMPLITUDE_AXIS, Plan
from .progress import format_seconds
from .runner import cluster_size, make_plan, plural

CLUSTER_START_SECONDS = 5.0  # local cluster start and stop, imports, store layout


def core_seconds(sweep: Sweep, sweep_plan: Plan) -> float:
    """Nominal compute time of the whole plan on one core, from the integrator's cost per case."""
    total = sweep.study.integrator.core_seconds(sweep.study.work, sweep.study.points())
    # Scaling runs one amplitude of each combination; steps and points do not depend on it.
    return total if sweep_plan.reference is None else total / sweep.grid.shape[AMPLITUDE_AXIS]


def describe(sweep: Sweep) -> list[str]:
    """The lines of ``hte-sweep validate``."""
    g = sweep.grid
    names = (("model",), ("direction",), ("waveform",), ("frequency", "frequencies"), ("amplitude",),
             ("tool mass", "tool masses")) + tuple(
        ("sample",) if a.dim == "sample" else (f"value of {a.dim}", f"values of {a.dim}") for a in g.scales)
    counts = " x ".join(plural(n, *name) for n, name in zip(g.shape, names))
    lines = [f"grid: {counts} = {plural(g.size, 'case')}",
             f"integrator {sweep.study.integrator.name}, duration {sweep.duration:g} s, dt {sweep.dt}"]
    if getattr(sweep, "sensitivity", None) is not None:
        lines.append(sweep.sensitivity.describe())
    address = sweep.config.cluster.address
    workers, threads = cluster_size(sweep)
    for scaling in (True, False):
        p = make_plan(sweep, scaling)
        runs = g.size if p.reference is None else g.size // g.shape[AMPLITUDE_AXIS]
        how = "with amplitude scaling" if scaling else "without amplitude scaling"
        cores = core_seconds(sweep, p)
        if address:
            when = f"about {format_seconds(cores)} of one core's time"
        else:
            when = (f"about {format_seconds(cores / (workers * threads) + CLUSTER_START_SECONDS)} on "
                    f"{plural(workers, 'worker')} x {plural(threads, 'thread')}")
        full = float(sweep.steps.sum()) / (1 if p.reference is None else g.shape[AMPLITUDE_AXIS])
        without = f" ({full:.3g} without the periodic steady state)" if full > p.work else ""
        lines.append(f"{how}: {plural(runs, 'case')} run, {p.work:.3g} case-steps{without} in "
                     f"{plural(len(p.batches), 'batch', 'batches')}; {when}")
    lines.append(f"output: {sweep.output} ({_output_state(sweep)})")
    return lines


def _output_state(sweep: Sweep) -> str:
    state = store.read_state(sweep.output)  # refuses a path that is not a sweep store, as run does
    if state is None:
        return "new"
    if state.attrs.get("config_hash") != sweep.config_hash:
        return "holds results of a different config: run refuses it without --overwrite"
    return f"{int(np.sum(state.done))} of {len(state.done)} batches done"
