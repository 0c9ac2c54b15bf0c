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
((1, 1, 1, 2, 1, 1), 'rk4')
>>> study.case_steps().tolist()  # 30 and 60 whole periods of 128 steps
[3840, 7680]
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from . import forcing as forcings
from . import integrators
from .cases import GRID_DIMS, Cases, Grid
from .forcing import MAX_HARMONIC
from .integrators import MIN_STEPS_PER_PERIOD, SteadyState, TimeStepping
from .integrators.base import StepCountError
from .models import DIRECTIONS, ModelLibrary, library as load_library
from .yamlio import brief

BUILTIN_MODELS = ("iso10068_2012_model1", "iso10068_2012_model2")
AMPLITUDE_AXIS = GRID_DIMS.index("amplitude")
# Bounds that keep a typo from asking for more memory than any machine has.
MAX_CASES = 100_000_000
STEADY_STATE = ("auto", "off")
# A lane is in its periodic steady state once three consecutive per-period increments of every
# sum agree to this (relative); the rest of its whole periods then add the last one's increments.
STEADY_TOLERANCE = 1e-10
CHECK_PERIODS = 8  # periods between checks of a lane; it runs at most this many past its steady state
MAX_CASE_STEPS = 10**18  # steps summed over every case: within int64
# ISO 10068:2012 states its models for 10 to 500 Hz; outside, they run but are not validated.
ISO10068_RANGE = (10.0, 500.0)
ISO10068_PREFIX = "iso10068_"


class ValidityRangeWarning(UserWarning):
    """A study drives an ISO 10068 model at frequencies outside the standard's range of validity, 10-500 Hz.

    Only a warning: the models run there, but the standard does not vouch for them.
    """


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


def check_steady_state(value) -> str:
    if value not in STEADY_STATE:
        raise ValueError(f"steady_state: expected 'auto' or 'off', got {value!r}")
    return value


@dataclass(frozen=True)
class StepPlan:
    """The steps of cases (arrays of one shape).

    ``period_steps`` > 0: the force is periodic with ``period`` [s] and a
    case runs whole periods of that many steps (dt = period / period_steps),
    then the rest of the duration in ``period_steps`` shorter steps; 0: it
    runs the duration in ``steps`` equal steps. ``steps`` are those of the
    whole duration, ``work`` those expected with the periodic steady state.
    """

    steps: np.ndarray
    period_steps: np.ndarray
    period: np.ndarray
    work: np.ndarray

    def map(self, f) -> "StepPlan":
        return StepPlan(*(f(a) for a in (self.steps, self.period_steps, self.period, self.work)))


@dataclass(frozen=True)
class Study:
    """A validated specification: what to compute and with how many steps per case."""

    grid: Grid
    library: ModelLibrary
    integrator: integrators.Integrator
    duration: float
    dt: str | float  # the setting: "auto" or seconds
    check_stability: bool
    n_point: int  # the point axis of the results: the largest point count of the models
    steady_state: str
    plan: StepPlan | None  # arrays of grid shape with the amplitude axis of length 1
    warning: str | None = None  # of a ValidityRangeWarning, for the caller to give once every check passed

    def warn(self) -> None:
        """Give the study's :class:`ValidityRangeWarning`, if it has one."""
        if self.warning:
            warnings.warn(self.warning, ValidityRangeWarning, stacklevel=3)

    def cases(self, index=None) -> Cases:
        return self.grid.cases(index)

    def case_plan(self, index=None) -> StepPlan:
        """The plan of the cases at flat C-order ``index`` (default: every case), flat."""
        def flat(a):
            full = np.broadcast_to(a, self.grid.shape).reshape(-1)
            return full if index is None else full[np.asarray(index, dtype=np.int64)]
        return self.plan.map(flat)

    def case_steps(self, index=None) -> np.ndarray:
        """Steps of the whole duration of the cases at flat C-order ``index`` (default: every case)."""
        return self.case_plan(index).steps

    @property
    def steps(self) -> np.ndarray:
        """Steps of the whole duration of every case, grid shape (a broadcast view)."""
        return np.broadcast_to(self.plan.steps, self.grid.shape)

    @property
    def work(self) -> np.ndarray:
        """Expected steps of every case with the steady state, grid shape (a broadcast view)."""
        return np.broadcast_to(self.plan.work, self.grid.shape)

    def points(self) -> np.ndarray:
        """Point count of every case's chain, grid shape (a broadcast view)."""
        per_chain = np.array([[self.library.chain(m, d).n_points for d in self.grid.directions]
                              for m in self.grid.models])
        return np.broadcast_to(per_chain.reshape(per_chain.shape + (1,) * (len(self.grid.shape) - 2)),
                               self.grid.shape)

    def without_steps(self) -> "Study":
        """This study without its step plan: what a sweep's worker needs besides its batch's plan."""
        return replace(self, plan=None)


def build(models=BUILTIN_MODELS, directions=DIRECTIONS, frequency=30.0, amplitude=200.0, tool_mass=5.0, *,
          duration=300.0, integrator=integrators.DEFAULT, dt="auto", model_files=(), check_stability=True,
          forcing=None, single_forcing: bool = False, base: Path = Path("."), steady_state="auto",
          library: ModelLibrary | None = None) -> Study:
    """Check every input and plan the steps; see the module docstring.

    ``forcing`` is a mapping of waveform names to definitions (README,
    "Waveforms"; None: the sine alone); with ``single_forcing`` it may also
    be one definition. Its files are found relative to ``base``.
    ``library`` replaces the models of ``model_files`` (a config has loaded
    them already).
    """
    method = integrators.get(integrator)
    duration = check_duration(duration)
    dt = check_dt(dt)
    steady_state = check_steady_state(steady_state)
    if not isinstance(check_stability, bool):
        raise ValueError(f"check_stability: expected true or false, got {brief(check_stability)}")
    lib = library if library is not None else load_library(model_files)
    waveforms = forcings.parse(forcing, base, single=single_forcing)
    grid = Grid(models, directions, frequency, amplitude, tool_mass, waveforms)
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
    grid = replace(grid, model_labels={m: lib.label(m) for m in grid.models})  # for the dataset's attributes
    if isinstance(method, SteadyState):
        _check_periodic(grid, method)
    n_point = max(lib.n_points(m) for m in grid.models)
    study = Study(grid, lib, method, duration, dt, check_stability, n_point, steady_state, None,
                  validity_warning(grid))
    plan = plan_steps(study)
    total = float(np.sum(plan.steps, dtype=float)) * grid.shape[AMPLITUDE_AXIS]
    if total > MAX_CASE_STEPS:
        raise ValueError(f"grid: {total:.3g} steps in all over {grid.size:,} cases; a sweep takes at most "
                         f"{MAX_CASE_STEPS:.0e}")
    return replace(study, plan=plan)


def validity_warning(grid: Grid) -> str | None:
    """What of ``grid`` lies outside ISO 10068's 10-500 Hz for its ISO 10068 models, in one line; None if nothing.

    The frequencies of the grid are checked, and the components of each waveform at them.

    >>> grid = Grid(["iso10068_2012_model1"], ["z"], [5.0, 30.0, 630.0, 800.0], [1.0], [5.0])
    >>> print(validity_warning(grid))
    frequencies outside 10-500 Hz, ISO 10068:2012's range of validity: frequency 5, 630, 800 Hz. The models (iso10068_2012_model1) run there, but are not validated
    """
    iso = [m for m in grid.models if m.startswith(ISO10068_PREFIX)]
    if not iso:
        return None
    low, high = ISO10068_RANGE
    tolerance = 1e-9
    parts = []
    fundamentals = [float(f) for f in grid.frequency if not low * (1 - tolerance) <= f <= high * (1 + tolerance)]
    if fundamentals:
        shown, count = [f"{f:g}" for f in fundamentals], ""
        if len(shown) > 8:
            shown, count = shown[:6] + ["..."] + shown[-2:], f" ({len(fundamentals)} values)"
        parts.append(f"frequency {', '.join(shown)} Hz{count}")
    for waveform in grid.forcings:
        # Components beyond the fundamentals named already: harmonics above 500 Hz, an absolute frequency.
        component_freqs = np.array([omega / (2 * math.pi) for f in grid.frequency
                                    for omega, _ in waveform.steady_components(float(f), 1.0)], dtype=float)
        inside = (component_freqs >= low * (1 - tolerance)) & (component_freqs <= high * (1 + tolerance))
        named = np.isclose(component_freqs[:, None], np.array(fundamentals + [np.nan])[None, :],
                           rtol=tolerance).any(axis=1)
        spread = component_freqs[~inside & ~named]
        if spread.size:
            where = (f"from {spread.min():.4g} to {spread.max():.4g} Hz" if spread.min() != spread.max()
                     else f"at {spread.min():.4g} Hz")
            parts.append(f"forcing.{waveform.name} components {where}")
    if not parts:
        return None
    return (f"frequencies outside {low:g}-{high:g} Hz, ISO 10068:2012's range of validity: {'; '.join(parts)}. "
            f"The models ({', '.join(iso)}) run there, but are not validated")


def _check_periodic(grid: Grid, method) -> None:
    """A steady-state method needs every force periodic: components at multiples of one fundamental."""
    for waveform in grid.forcings:
        for f in grid.frequency:
            if waveform.harmonics(float(f)) is None:
                raise ValueError(
                    f"forcing.{waveform.name}: its components have no common period at frequency {f:g} Hz "
                    f"(their frequencies are not whole multiples, at most {MAX_HARMONIC}, of one fundamental); "
                    f"integrator {method.name} needs a periodic force: use a time-stepping integrator")


def _highest(grid: Grid):
    """The highest forcing frequency of every (forcing, frequency), and where the highest of all is."""
    table = np.array([np.atleast_1d(w.highest_frequency(grid.frequency)) for w in grid.forcings], dtype=float)
    w, f = np.unravel_index(int(np.argmax(table)), table.shape)
    waveform, fundamental = grid.forcings[w], float(grid.frequency[f])
    component_freqs = [float(c) for c, _ in waveform.steady_components(fundamental, 1.0)]
    k = int(np.argmax(component_freqs))
    where = f" (forcing {waveform.name}, component {k + 1})" if len(component_freqs) > 1 else ""
    return table, float(table.max()), where


def plan_steps(study: Study) -> StepPlan:
    """The steps of every case, grid shape with the amplitude axis of length 1 (they do not depend on F0).

    With dt="auto" a time-stepping integrator runs a periodic force in
    whole periods (see :class:`StepPlan`); an explicit dt, a force that is
    not periodic and a steady-state method run the duration in equal steps.
    Eigenvalues and stability limits are computed once per system (model,
    direction, tool mass). Refuses an explicit dt that gives fewer than
    :data:`~hte_sweep.integrators.MIN_STEPS_PER_PERIOD` steps per period of
    the highest forcing frequency, or that lies outside the integrator's
    stability region.
    """
    grid, method, dt = study.grid, study.integrator, study.dt
    highest, top, where = _highest(grid)
    if dt != "auto" and isinstance(method, TimeStepping):
        per_period = 1.0 / (dt * top)
        if per_period < MIN_STEPS_PER_PERIOD * (1 - 1e-9):
            raise ValueError(f"dt: {dt:g} s gives {per_period:.3g} steps per period at {top:g} Hz, the "
                             f"highest frequency{where}; an explicit dt must give at least {MIN_STEPS_PER_PERIOD} "
                             f"(dt <= {1 / (MIN_STEPS_PER_PERIOD * top):.4g} s)")
    shape = list(grid.shape)
    shape[AMPLITUDE_AXIS] = 1
    steps, period_steps = np.empty(shape, dtype=np.int64), np.zeros(shape, dtype=np.int64)
    period, work = np.zeros(shape), np.empty(shape)
    # The common period of every (forcing, frequency); 0 where there is none or it is not used.
    periodic = dt == "auto" and isinstance(method, TimeStepping)
    periods = np.zeros(highest.shape)
    if periodic:
        for w, waveform in enumerate(grid.forcings):
            for f, fundamental in enumerate(grid.frequency):
                found = waveform.harmonics(float(fundamental))
                periods[w, f] = 0.0 if found is None else 1.0 / found[0]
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
                expected = n.astype(float)
                if dt != "auto" and study.check_stability and isinstance(method, TimeStepping):
                    limit = method.max_stable_dt(eigenvalues)
                    if study.duration / n.min() > limit:
                        raise ValueError(
                            f"dt: {dt:g} s is outside the stability region of {method.name} for model "
                            f"{chain.model}, direction {direction}, tool_mass {tool_mass:g} kg; the largest "
                            f"stable dt is {limit:.4g} s")
                m = np.zeros(highest.shape, dtype=np.int64)
                if periodic and np.any(periods > 0):
                    has = periods > 0
                    m[has] = method.period_steps(eigenvalues, highest[has], periods[has])
                    whole, rest = whole_periods(study.duration, periods[has])
                    n[has] = whole * m[has] + np.where(rest > 0, m[has], 0)
                    expected[has] = n[has]
                    if study.steady_state == "auto":
                        settle = settling_periods(eigenvalues, periods[has])
                        expected[has] = np.minimum(whole, settle) * m[has] + np.where(rest > 0, m[has], 0)
                steps[i, j, :, :, 0, k] = n
                period_steps[i, j, :, :, 0, k] = m
                period[i, j, :, :, 0, k] = np.where(m > 0, periods, 0.0)
                work[i, j, :, :, 0, k] = expected
    return StepPlan(steps, period_steps, period, work)


def whole_periods(duration: float, period):
    """``(whole, rest)``: the whole periods in ``duration`` and the time left [s] (0 within rounding).

    >>> whole_periods(1.0, 0.3)
    (3, 0.10000000000000009)
    """
    period = np.asarray(period, dtype=float)
    count = duration / period
    whole = np.floor(count + 1e-9).astype(np.int64)
    rest = duration - whole * period
    rest = np.where(np.abs(rest) <= 1e-9 * period, 0.0, np.maximum(rest, 0.0))
    return (int(whole), float(rest)) if whole.ndim == 0 else (whole, rest)


def settling_periods(eigenvalues: np.ndarray, period) -> np.ndarray:
    """The periods after which a system with ``eigenvalues`` is expected to be periodic to
    :data:`STEADY_TOLERANCE`: the slowest decay e^(-sigma t) reaches it (measured on the built-in
    systems: the per-period increments agree to 1e-10 at sigma t = 23 = ln 1e10), rounded up to a
    check; without decay, never (a very large number)."""
    moving = eigenvalues[np.abs(eigenvalues) > 1e-9 * max(np.abs(eigenvalues).max(), 1.0)]
    sigma = -moving.real.max() if moving.size else 0.0
    if sigma <= 0:
        return np.full(np.shape(period), np.iinfo(np.int64).max // 4)
    periods = np.ceil(np.log(1 / STEADY_TOLERANCE) / (sigma * np.asarray(period, dtype=float)))
    return (np.ceil(periods / CHECK_PERIODS) * CHECK_PERIODS).astype(np.int64)
