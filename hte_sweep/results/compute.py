"""Run cases: group lanes by point count and step, call the integrator, derive the rest.

Internal: not part of the public API (see :mod:`hte_sweep`).

:func:`compute` is the one entry point used by ``simulate`` and by the sweep
engine's tasks. It only composes: the integrator (:mod:`hte_sweep.engine.integrators`)
computes its outputs, the variables registry (:mod:`hte_sweep.results.variables`)
derives the others and says which are NaN on a failed case. A case's
numbers depend only on the case (each lane of a kernel is independent and
no reduction crosses lanes), so any grouping, order or batch size gives
bitwise the same results.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from hte_sweep.engine import periodic
from hte_sweep.engine.integrators import SteadyState
from hte_sweep.engine.kernels import codegen, energy, lanes
from hte_sweep.results.variables import (
    BLANKED_STATUSES,
    VARIABLES,
    case_status,
    empty_results,
    from_kernel_amplitude,
    kernel_amplitude,
)
from hte_sweep.study.build import StepPlan, Study
from hte_sweep.study.cases import Cases
from hte_sweep.study.models import System

WHOLE_SEGMENT_STEPS = 1 << 17  # steps between progress reports of a run of the whole duration


def default_threads() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


@dataclass(frozen=True)
class CaseBlock:
    """Cases being computed together, with their assembled systems (what ``derive`` functions see)."""

    study: Study
    cases: Cases
    systems: list[System]


def systems_of(study: Study, cases: Cases) -> list[System]:
    """The assembled system of every case, each distinct (model, direction, glove, tool mass, scale
    factors that apply to the chain) built once."""
    built: dict[tuple, System] = {}
    out = []
    grid = study.grid
    for model, direction, glove, tool_mass, row in zip(
        cases.model, cases.direction, cases.glove, cases.tool_mass, cases.scales
    ):
        key = (model, direction, glove, float(tool_mass), grid.case_scales(model, direction, row))
        if key not in built:
            built[key] = study.system(model, direction, glove, key[3], dict(key[4]))
        out.append(built[key])
    return out


def compile_kernels(study: Study) -> None:
    """Compile (or load from the on-disk cache) every kernel that ``study`` needs."""
    if isinstance(study.integrator, SteadyState):
        return
    for _, _, _, chain in study.chains():
        for forcing in study.grid.forcings:
            codegen.kernel(study.integrator, forcing, chain.n_points, chain.force_point)


def compute(
    study: Study, cases: Cases | None = None, plan: StepPlan | None = None, threads: int | None = None, progress=None
) -> dict[str, np.ndarray]:
    """Every result variable of ``cases`` (default: the whole grid) as flat arrays, case axis first.

    ``plan`` is the cases' planned steps, flat (default: the study's). The
    point axis has ``study.n_point`` entries, NaN beyond a model's points.
    ``progress(case_steps)``, if given, is told of the steps run as they are.
    """
    if cases is None:
        cases, plan = study.cases(), study.case_plan()
    threads = threads or default_threads()
    res = empty_results(len(cases), study.n_point)
    systems = systems_of(study, cases)
    method = study.integrator
    if isinstance(method, SteadyState):
        for n, system in enumerate(systems):
            # At a force the closed forms hold in float64, as the kernels run (kernel_amplitude).
            amplitude, peak = cases.amplitude[n : n + 1], cases.forcing[n].peak()
            out = method.energies(
                system,
                cases.forcing[n],
                float(cases.frequency[n]),
                float(kernel_amplitude(amplitude, peak)[0]),
                study.duration,
            )
            _store(res, [n], from_kernel_amplitude({k: np.asarray(v)[None] for k, v in out.items()}, amplitude, peak))
    else:
        _time_stepping(study, cases, plan, systems, threads, res, progress or (lambda case_steps: None))
    _finish(res, CaseBlock(study, cases, systems))
    return res


def _time_stepping(study, cases, plan, systems, threads, res, progress):
    """Run the cases in kernels: those of a periodic plan by :mod:`.periodic`, the others in one go.

    Lanes of one kernel call share the point count, force point, the forcing's kernel and the
    steps per period (periodic plan) or the step count (a run of the whole duration).
    """
    method = study.integrator
    groups: dict[tuple, list[int]] = {}
    for n, system in enumerate(systems):
        m = int(plan.period_steps[n])
        key = (system.n_points, system.force_point, cases.forcing[n].kernel_key(), m, 0 if m else int(plan.steps[n]))
        groups.setdefault(key, []).append(n)
    whole, repeating = [], []
    for (p, fp, _, m, n_steps), idx in groups.items():
        idx = np.asarray(idx)
        (repeating if m else whole).append((p, fp, n_steps, idx))
    pieces, members = [], []
    for p, fp, n_steps, idx in whole:
        h = study.duration / n_steps
        group = [systems[n] for n in idx]
        run = lanes.Lanes(
            method,
            cases.forcing[idx[0]],
            p,
            fp,
            lanes.pack(
                method,
                cases.forcing[idx],
                group,
                cases.frequency[idx],
                kernel_amplitude(cases.amplitude[idx], _peaks(cases, idx)),
                h,
            ),
        )
        members.append((idx, group, run, h, n_steps))
    # In segments, each starting where the last stopped (the same steps as one call), to report.
    longest = max((item[4] for item in members), default=0)
    for start in range(0, longest, WHOLE_SEGMENT_STEPS):
        pieces = []
        for _, _, run, _, n_steps in members:
            if start < n_steps:
                pieces += run.pieces(min(WHOLE_SEGMENT_STEPS, n_steps - start), threads, n_start=start)
        lanes.run_pieces(pieces, threads)
        progress(sum(min(WHOLE_SEGMENT_STEPS, n - start) * len(idx) for idx, _, _, _, n in members if start < n))
    for idx, group, run, h, _ in members:
        params = run.params()
        state = run.state()
        force, dforce = run.forcing.end_force(state, params)
        out = energy.finish(state, group, force, dforce, h, run.forcing.start_force(params))
        out["dt"] = np.full(len(idx), h)
        out["simulated_time"] = np.full(len(idx), study.duration)
        _store(res, idx, from_kernel_amplitude(out, cases.amplitude[idx], _peaks(cases, idx)))

    def periodic_group(item, inner_threads):
        _, _, _, idx = item
        sub = plan.map(lambda a: a[idx])
        return idx, periodic.step_periodic(
            method,
            cases.forcing[idx],
            [systems[n] for n in idx],
            cases.frequency[idx],
            kernel_amplitude(cases.amplitude[idx], _peaks(cases, idx)),
            sub,
            study.duration,
            study.steady_state == "auto",
            inner_threads,
            progress,
        )

    if len(repeating) >= threads > 1:
        # Many kernels: each group's loop on a thread of its own (the kernels release the GIL),
        # the longest first, so that it does not start late: a group takes about as long as its
        # slowest lane's expected work per tile.
        repeating.sort(key=lambda item: -np.ceil(len(item[3]) / codegen.TILE) * plan.work[item[3]].max())
        with ThreadPoolExecutor(threads) as pool:
            done = list(pool.map(lambda item: periodic_group(item, 1), repeating))
    else:
        done = [periodic_group(item, threads) for item in repeating]
    for idx, out in done:
        _store(res, idx, from_kernel_amplitude(out, cases.amplitude[idx], _peaks(cases, idx)))


def _peaks(cases, idx) -> np.ndarray:
    """:meth:`~hte_sweep.engine.forcing.Forcing.peak` of the waveform of each case ``idx``."""
    found: dict[int, float] = {}  # a grid has a few waveforms, each of many cases
    peaks = np.empty(len(idx))
    for k, forcing in enumerate(cases.forcing[idx]):
        if id(forcing) not in found:
            found[id(forcing)] = forcing.peak()
        peaks[k] = found[id(forcing)]
    return peaks


def _store(res, idx, out):
    idx = np.asarray(idx)
    for k, v in out.items():
        v = np.asarray(v)
        if VARIABLES[k].dims[-1:] == ("point",):
            res[k][idx, ..., : v.shape[-1]] = v
        else:
            res[k][idx] = v


def _finish(res, block: CaseBlock):
    """Derive the registry's derived variables, then set every case's status and blank the failed."""
    for var in VARIABLES.values():
        if var.derive is not None:
            res[var.name] = var.derive(res, block)
    res["status"] = case_status(res)
    bad = np.isin(res["status"], BLANKED_STATUSES)
    for var in VARIABLES.values():
        if var.nan_when_failed:
            res[var.name][bad] = np.nan
