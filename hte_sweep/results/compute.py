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

import math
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
RECORD_BYTES = 1 << 28  # most bytes of the sampled records of the lanes of one kernel call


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
        if m:
            repeating.append((p, fp, n_steps, idx))
        else:
            whole += [(p, fp, n_steps, part) for part in _record_parts(cases, idx)]
    # Sampled records take memory: each part of their lanes runs on its own, the others together.
    waves = [[item for item in whole if not cases.forcing[item[3][0]].sampled]]
    waves += [[item] for item in whole if cases.forcing[item[3][0]].sampled]
    for wave in waves:
        _run_whole(study, cases, systems, wave, threads, res, progress)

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


def _run_whole(study, cases, systems, items, threads, res, progress) -> None:
    """Run the groups ``items`` ((points, force point, steps, lanes)) over the whole duration, together."""
    method = study.integrator
    members = []
    for p, fp, n_steps, idx in items:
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
            forcings=list(cases.forcing[idx]),
        )
        members.append((idx, group, run, h, n_steps))
    # A settling time first (its own steps, at the step of the duration), then the sums start afresh.
    settle = [math.ceil(study.settle / h - 1e-9) if study.settle else 0 for _, _, _, h, _ in members]
    _segments(members, [(0, n) for n in settle], threads, progress)
    start_stored: list = []
    for (_, group, run, h, _), n in zip(members, settle):
        if not n:
            start_stored.append(0.0)
            continue
        state, params = run.state(), run.params()
        force, dforce = run.forcing.end_force(state, params)
        start_stored.append(energy.restart(state, group, force, dforce, h))
        run.set_rows(state)
    _segments(members, [(n, n + item[4]) for n, item in zip(settle, members)], threads, progress)
    for (idx, group, run, h, _), n, before in zip(members, settle, start_stored):
        params = run.params()
        state = run.state()
        force, dforce = run.forcing.end_force(state, params)
        out = energy.finish(state, group, force, dforce, h, None if n else run.forcing.start_force(params))
        out["stored_energy"] = out["stored_energy"] - before
        out["dt"] = np.full(len(idx), h)
        out["simulated_time"] = np.full(len(idx), study.duration + n * h)
        _store(res, idx, from_kernel_amplitude(out, cases.amplitude[idx], _peaks(cases, idx)))


def _segments(members, spans, threads, progress) -> None:
    """Run each member's kernel over its span of steps [first, last), in segments that each start
    where the last stopped (the same steps as one call), to report progress."""
    longest = max((last - first for first, last in spans), default=0)
    for offset in range(0, longest, WHOLE_SEGMENT_STEPS):
        pieces, done = [], 0
        for (idx, _, run, _, _), (first, last) in zip(members, spans):
            n = min(WHOLE_SEGMENT_STEPS, last - first - offset)
            if n > 0:
                pieces += run.pieces(n, threads, n_start=first + offset)
                done += n * len(idx)
        lanes.run_pieces(pieces, threads)
        progress(done)


def _record_parts(cases, idx) -> list[np.ndarray]:
    """``idx`` in parts whose sampled records (:mod:`hte_sweep.engine.forcing.sampled`) take at most
    :data:`RECORD_BYTES` (at least a tile of lanes each); ``[idx]`` for other forcings."""
    first = cases.forcing[idx[0]]
    if not first.sampled:
        return [idx]
    per_lane = 16 * max(f.record_samples() for f in {id(f): f for f in cases.forcing[idx]}.values())
    lanes_per_part = max(codegen.TILE, RECORD_BYTES // per_lane // codegen.TILE * codegen.TILE)
    return [idx[k : k + lanes_per_part] for k in range(0, len(idx), lanes_per_part)]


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
