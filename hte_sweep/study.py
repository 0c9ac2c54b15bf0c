"""The front door: one validated specification of what to compute, with its steps planned once.

Internal: not part of the public API (see :mod:`hte_sweep`).

:func:`build` checks every input and returns a :class:`Study`: the grid of
cases, the models, the integrator and forcing, the duration, and the time
steps of every case. ``simulate()`` builds one from its arguments and the
YAML config from its keys (:mod:`hte_sweep.config`), so both refuse the
same inputs with the same messages (``ValueError("<key>: <what is
wrong>")``), and the sweep's workers receive the planned steps rather than
planning them again.

>>> study = build(models="iso10068_2012_model1", directions="z", frequency=[30.0, 60.0],
...               amplitude=200.0, tool_mass=5.0, duration=1.0)
>>> study.grid.shape, study.integrator.name
((1, 1, 2, 1, 1), 'rk4')
>>> study.case_steps().tolist()  # 128 steps per period, rounded up to a preferred number
[4000, 8000]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from . import integrators
from .cases import GRID_DIMS, Cases, Grid
from .forcing import SINE, Forcing
from .integrators import MIN_STEPS_PER_PERIOD, TimeStepping
from .integrators.base import StepCountError
from .models import DIRECTIONS, ModelLibrary, library as load_library
from .yamlio import brief

BUILTIN_MODELS = ("iso10068_2012_model1", "iso10068_2012_model2")
AMPLITUDE_AXIS = GRID_DIMS.index("amplitude")
# Bounds that keep a typo from asking for more memory than any machine has.
MAX_CASES = 100_000_000
MAX_CASE_STEPS = 10**18  # steps summed over every case: within int64


def _is_number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def check_duration(duration) -> float:
    """``duration`` as seconds; ValueError unless a positive finite number.

    >>> check_duration(0)
    Traceback (most recent call last):
    ...
    ValueError: duration: must be a positive number of seconds, got 0
    """
    if not _is_number(duration):
        raise ValueError(f"duration: expected a number of seconds, got {brief(duration)}")
    if not math.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration: must be a positive number of seconds, got {brief(duration)}")
    return float(duration)


def check_dt(dt) -> str | float:
    """``"auto"`` or a step in seconds; ValueError otherwise."""
    if isinstance(dt, str):
        if dt != "auto":
            raise ValueError(f"dt: expected a number of seconds or 'auto', got {brief(dt)}")
        return dt
    if not _is_number(dt):
        raise ValueError(f"dt: expected a number of seconds or 'auto', got {brief(dt)}")
    if not math.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt: must be a positive number of seconds or 'auto', got {brief(dt)}")
    return float(dt)


@dataclass(frozen=True)
class Study:
    """A validated specification: what to compute and with how many steps per case."""

    grid: Grid
    library: ModelLibrary
    integrator: integrators.Integrator
    forcing: Forcing
    duration: float
    dt: str | float  # the setting: "auto" or seconds
    check_stability: bool
    n_point: int  # the point axis of the results: the largest point count of the models
    steps: np.ndarray | None  # steps per case, grid shape with the amplitude axis of length 1

    def cases(self, index=None) -> Cases:
        return self.grid.cases(index)

    def case_steps(self, index=None) -> np.ndarray:
        """Steps of the cases at flat C-order ``index`` (default: every case)."""
        full = np.broadcast_to(self.steps, self.grid.shape).reshape(-1)
        return full if index is None else full[np.asarray(index, dtype=np.int64)]

    def points(self) -> np.ndarray:
        """Point count of every case's chain, grid shape (a broadcast view)."""
        per_chain = np.array([[self.library.chain(m, d).n_points for d in self.grid.directions]
                              for m in self.grid.models])
        return np.broadcast_to(per_chain[:, :, None, None, None], self.grid.shape)

    def without_steps(self) -> "Study":
        """This study without its step table: what a sweep's worker needs besides its batch's steps."""
        return replace(self, steps=None)


def build(models=BUILTIN_MODELS, directions=DIRECTIONS, frequency=30.0, amplitude=200.0, tool_mass=5.0, *,
          duration=300.0, integrator=integrators.DEFAULT, dt="auto", model_files=(), check_stability=True,
          forcing: Forcing = SINE, library: ModelLibrary | None = None) -> Study:
    """Check every input and plan the steps; see the module docstring.

    ``library`` replaces the models of ``model_files`` (a config has loaded them already).
    """
    method = integrators.get(integrator)
    duration = check_duration(duration)
    dt = check_dt(dt)
    if not isinstance(check_stability, bool):
        raise ValueError(f"check_stability: expected true or false, got {brief(check_stability)}")
    lib = library if library is not None else load_library(model_files)
    grid = Grid(models, directions, frequency, amplitude, tool_mass)
    if grid.size > MAX_CASES:
        raise ValueError(f"grid: {grid.size:,} cases ({' x '.join(map(str, grid.shape))}); "
                         f"a sweep holds at most {MAX_CASES:,}")
    for m in grid.models:
        if m not in lib.models:
            raise ValueError(f"models: unknown model {brief(m)}; known: {', '.join(lib.names())}")
        for d in grid.directions:
            if d not in DIRECTIONS:
                raise ValueError(f"directions: unknown direction {brief(d)}; use {', '.join(DIRECTIONS)}")
            lib.chain(m, d)
    n_point = max(lib.n_points(m) for m in grid.models)
    study = Study(grid, lib, method, forcing, duration, dt, check_stability, n_point, None)
    steps = plan_steps(study)
    total = float(np.sum(steps, dtype=float)) * grid.shape[AMPLITUDE_AXIS]
    if total > MAX_CASE_STEPS:
        raise ValueError(f"grid: {total:.3g} steps in all over {grid.size:,} cases; a sweep takes at most "
                         f"{MAX_CASE_STEPS:.0e}")
    return replace(study, steps=steps)


def plan_steps(study: Study) -> np.ndarray:
    """Steps of every case, grid shape with the amplitude axis of length 1 (steps do not depend on F0).

    Eigenvalues and stability limits are computed once per system (model,
    direction, tool mass). Refuses an explicit dt that gives fewer than
    :data:`~hte_sweep.integrators.MIN_STEPS_PER_PERIOD` steps per period of
    the highest forcing frequency, or that lies outside the integrator's
    stability region.
    """
    grid, method, dt = study.grid, study.integrator, study.dt
    highest = np.asarray(study.forcing.highest_frequency(grid.frequency), dtype=float)
    if dt != "auto" and isinstance(method, TimeStepping):
        top = float(highest.max())
        per_period = 1.0 / (dt * top)
        if per_period < MIN_STEPS_PER_PERIOD * (1 - 1e-9):
            raise ValueError(f"dt: {dt:g} s gives {per_period:.3g} steps per period at {top:g} Hz, the "
                             f"highest frequency; an explicit dt must give at least {MIN_STEPS_PER_PERIOD} "
                             f"(dt <= {1 / (MIN_STEPS_PER_PERIOD * top):.4g} s)")
    shape = list(grid.shape)
    shape[AMPLITUDE_AXIS] = 1
    steps = np.empty(shape, dtype=np.int64)
    for i, model in enumerate(grid.models):
        for j, direction in enumerate(grid.directions):
            chain = study.library.chain(model, direction)
            every_eigenvalue = study.library.eigenvalues(model, direction, grid.tool_mass)
            for k, tool_mass in enumerate(grid.tool_mass):
                eigenvalues = every_eigenvalue[k]
                try:
                    n = method.steps(eigenvalues, highest, study.duration, dt)
                except StepCountError as exc:
                    where = f"models: model {chain.model}, direction {direction}, tool_mass {tool_mass:g} kg: "
                    raise ValueError(where + str(exc) if exc.stiff else str(exc)) from None
                if dt != "auto" and study.check_stability and isinstance(method, TimeStepping):
                    limit = method.max_stable_dt(eigenvalues)
                    if study.duration / n.min() > limit:
                        raise ValueError(
                            f"dt: {dt:g} s is outside the stability region of {method.name} for model "
                            f"{chain.model}, direction {direction}, tool_mass {tool_mass:g} kg; the largest "
                            f"stable dt is {limit:.4g} s")
                steps[i, j, :, 0, k] = n
    return steps
