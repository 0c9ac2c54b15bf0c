"""Run cases: group lanes by point count and step, call the integrator, derive the rest.

Internal: not part of the public API (see :mod:`hte_sweep`).

:func:`compute` is the one entry point used by ``simulate`` and by the sweep
engine's tasks. It only composes: the integrator (:mod:`hte_sweep.integrators`)
computes its outputs, the variables registry (:mod:`hte_sweep.variables`)
derives the others and says which are NaN on a failed case. A case's
numbers depend only on the case (each lane of a kernel is independent and
no reduction crosses lanes), so any grouping, order or batch size gives
bitwise the same results.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from .cases import Cases
from .integrators import SteadyState
from .kernels import codegen, energy, lanes
from .models import System
from .study import Study
from .variables import (BLANKED_STATUSES, VARIABLES, case_status, empty_results, from_kernel_amplitude,
                        kernel_amplitude)


def default_threads() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


@dataclass(frozen=True)
class CaseBlock:
    """Cases being computed together, with their assembled systems (what ``derive`` functions see)."""

    study: Study
    cases: Cases
    systems: list[System]


def systems_of(study: Study, cases: Cases) -> list[System]:
    """The assembled system of every case, each distinct (model, direction, tool mass) built once."""
    built: dict[tuple, System] = {}
    out = []
    for model, direction, tool_mass in zip(cases.model, cases.direction, cases.tool_mass):
        key = (model, direction, float(tool_mass))
        if key not in built:
            built[key] = study.library.system(*key)
        out.append(built[key])
    return out


def compile_kernels(study: Study) -> None:
    """Compile (or load from the on-disk cache) every kernel that ``study`` needs."""
    if isinstance(study.integrator, SteadyState):
        return
    for model in study.grid.models:
        for direction in study.grid.directions:
            chain = study.library.chain(model, direction)
            codegen.kernel(study.integrator, study.forcing, chain.n_points, chain.force_point)


def compute(study: Study, cases: Cases | None = None, steps: np.ndarray | None = None,
            threads: int | None = None) -> dict[str, np.ndarray]:
    """Every result variable of ``cases`` (default: the whole grid) as flat arrays, case axis first.

    ``steps`` are the cases' planned steps (default: the study's). The point
    axis has ``study.n_point`` entries, NaN beyond a model's points.
    """
    if cases is None:
        cases, steps = study.cases(), study.case_steps()
    threads = threads or default_threads()
    res = empty_results(len(cases), study.n_point)
    systems = systems_of(study, cases)
    method = study.integrator
    if isinstance(method, SteadyState):
        for n, system in enumerate(systems):
            out = method.energies(system, study.forcing, float(cases.frequency[n]), float(cases.amplitude[n]),
                                  study.duration)
            _store(res, [n], {k: np.asarray(v)[None] for k, v in out.items()})
    else:
        groups: dict[tuple[int, int, int], list[int]] = {}
        for n, system in enumerate(systems):
            groups.setdefault((system.n_points, system.force_point, int(steps[n])), []).append(n)
        runs, members = [], []
        for (p, fp, n_steps), idx in groups.items():
            h = study.duration / n_steps
            group = [systems[n] for n in idx]
            par = lanes.pack(method, study.forcing, group, cases.frequency[idx],
                             kernel_amplitude(cases.amplitude[idx]), h)
            runs.append(lanes.Run(method, study.forcing, par, p, fp, h, n_steps))
            members.append((idx, group))
        for run, (idx, group), state in zip(runs, members, lanes.advance_many(runs, threads)):
            force, dforce = study.forcing.end_force(state, lanes.parameter_rows(run))
            out = energy.finish(state, group, force, dforce, run.dt)
            out["dt"] = np.full(len(idx), run.dt)
            _store(res, idx, from_kernel_amplitude(out, cases.amplitude[idx]))
    _finish(res, CaseBlock(study, cases, systems))
    return res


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
