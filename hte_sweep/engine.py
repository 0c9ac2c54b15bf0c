"""Run cases: choose steps, group lanes by point count and step, call kernels.

``compute`` is the one entry point used by ``simulate`` and by the sweep
engine's tasks. A case's numbers depend only on the case (each lane of a
kernel is independent and no reduction crosses lanes), so any grouping,
order or batch size gives bitwise the same results.
"""

from __future__ import annotations

import math
import os

import numpy as np

from .cases import Cases
from .dataset import STATUS_NONFINITE, STATUS_OK
from .kernels import INTEGRATORS, TIME_DOMAIN, codegen, harmonic, lanes
from .models import ModelLibrary
from .stepping import MIN_STEPS_PER_PERIOD, auto_steps, explicit_steps, rk4_max_stable_dt


def default_threads() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def check_dt(dt) -> str | float:
    if isinstance(dt, str):
        if dt != "auto":
            raise ValueError(f"dt: expected a number of seconds or 'auto', got {dt!r}")
        return dt
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating)) or not math.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt: must be a positive number of seconds or 'auto', got {dt!r}")
    return float(dt)


def plan_steps(cases: Cases, library: ModelLibrary, integrator: str, duration: float, dt,
               check_stability: bool = True) -> np.ndarray:
    """Step count of every case.

    Refuses an explicit dt that gives fewer than MIN_STEPS_PER_PERIOD steps
    per forcing period, or that lies outside RK4's stability region.
    """
    steps = np.empty(len(cases), dtype=np.int64)
    if dt != "auto" and len(cases):
        highest = float(np.max(cases.frequency))
        per_period = 1.0 / (dt * highest)
        if per_period < MIN_STEPS_PER_PERIOD * (1 - 1e-9):
            raise ValueError(f"dt: {dt:g} s gives {per_period:.3g} steps per period at {highest:g} Hz, the "
                             f"highest frequency; an explicit dt must give at least {MIN_STEPS_PER_PERIOD} "
                             f"(dt <= {1 / (MIN_STEPS_PER_PERIOD * highest):.4g} s)")
    eig_cache: dict = {}
    for n in range(len(cases)):
        key = (cases.model[n], cases.direction[n], float(cases.tool_mass[n]))
        if key not in eig_cache:
            eig_cache[key] = library.system(*key).eigenvalues()
        eig = eig_cache[key]
        if dt == "auto":
            steps[n] = auto_steps(integrator, eig, float(cases.frequency[n]), duration)
            continue
        steps[n] = explicit_steps(dt, duration)
        if integrator == "rk4" and check_stability:
            limit = rk4_max_stable_dt(eig)
            if duration / steps[n] > limit:
                raise ValueError(
                    f"dt: {dt:g} s is outside RK4's stability region for model {key[0]}, "
                    f"direction {key[1]}, tool_mass {key[2]:g} kg; the largest stable dt is {limit:.4g} s"
                )
    return steps


def compile_kernels(cases: Cases, library: ModelLibrary, integrator: str) -> None:
    """Compile (or load from the on-disk cache) every kernel that ``cases`` need."""
    if integrator not in TIME_DOMAIN:
        return
    for key in {(m, d) for m, d in zip(cases.model, cases.direction)}:
        chain = library.chain(*key)
        codegen.kernel(integrator, chain.n_points, chain.force_point)


def empty_results(n_cases: int, n_point: int) -> dict[str, np.ndarray]:
    res = {k: np.full(n_cases, np.nan) for k in
           ("input_energy", "work", "dissipated", "stored_energy", "balance_residual", "dt")}
    res["energy_point"] = np.full((n_cases, 3, n_point), np.nan)
    res["status"] = np.zeros(n_cases, dtype=np.int8)
    return res


def compute(cases: Cases, library: ModelLibrary, *, integrator: str = "rk4", duration: float = 300.0,
            dt="auto", n_point: int | None = None, threads: int | None = None,
            check_stability: bool = True) -> dict[str, np.ndarray]:
    """Energies of every case, as flat arrays with a leading case axis.

    ``n_point`` pads the point axis (NaN beyond a model's points); it defaults
    to the largest point count among the cases' models.
    """
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator: unknown {integrator!r}; choose one of {', '.join(INTEGRATORS)}")
    dt = check_dt(dt)
    n_cases = len(cases)
    if n_point is None:
        n_point = max((library.n_points(m) for m in set(cases.model)), default=1)
    threads = threads or default_threads()
    res = empty_results(n_cases, n_point)
    systems = [library.system(cases.model[n], cases.direction[n], float(cases.tool_mass[n]))
               for n in range(n_cases)]
    if integrator == "harmonic":
        for n, s in enumerate(systems):
            out = harmonic.steady_state_energies(s, float(cases.frequency[n]), float(cases.amplitude[n]), duration)
            _store(res, [n], {k: np.asarray(v)[None] for k, v in out.items()})
    else:
        steps = plan_steps(cases, library, integrator, duration, dt, check_stability)
        groups: dict[tuple[int, int, int], list[int]] = {}
        for n, s in enumerate(systems):
            groups.setdefault((s.n_points, s.force_point, int(steps[n])), []).append(n)
        batches, packed = [], []
        for (_, force_point, n_steps), idx in groups.items():
            h = duration / n_steps
            sys_g = [systems[n] for n in idx]
            freq, amp = cases.frequency[idx], cases.amplitude[idx]
            batches.append((integrator, lanes.pack(integrator, sys_g, freq, amp, h), force_point, h, n_steps))
            packed.append((idx, sys_g, freq, amp, h))
        for (idx, sys_g, freq, amp, h), st in zip(packed, lanes.advance_many(batches, threads)):
            out = lanes.summarise(sys_g, freq, amp, st, h)
            out["dt"] = np.full(len(idx), h)
            _store(res, idx, out)
    _finish(res)
    return res


def _store(res, idx, out):
    idx = np.asarray(idx)
    for k, v in out.items():
        v = np.asarray(v)
        if k == "energy_point":
            res[k][idx, :, : v.shape[-1]] = v
        else:
            res[k][idx] = v


def _finish(res):
    ep = res["energy_point"]
    res["energy"] = np.nansum(ep, axis=-1)
    work = res["work"]
    with np.errstate(invalid="ignore", divide="ignore"):
        resid = (work - res["dissipated"] - res["stored_energy"]) / np.abs(work)
    res["balance_residual"] = np.where(work == 0, 0.0, resid)
    scalars = ("input_energy", "work", "dissipated", "stored_energy")
    finite = np.all(np.isfinite(res["energy"]), axis=-1)
    for k in scalars:
        finite &= np.isfinite(res[k])
    bad = ~finite
    res["status"] = np.where(bad, STATUS_NONFINITE, STATUS_OK).astype(np.int8)
    for k in scalars + ("balance_residual",):
        res[k][bad] = np.nan
    res["energy"][bad] = np.nan
    ep[bad] = np.nan
