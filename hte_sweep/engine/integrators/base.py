"""The interface of an integrator: a small class per method, behind one of two abstract bases.

:class:`TimeStepping` integrators march every case from rest in fixed steps
inside a generated kernel (:mod:`hte_sweep.engine.kernels.codegen`): they give the
lines of one step, the per-case rows those lines read, the step constants,
the steps per forcing period of ``dt="auto"`` and their stability limit.
:class:`SteadyState` methods compute a case's energies without stepping.
Both give a name, an order and a one-line summary (the README's table), and
a cost per case for run-time estimates. :mod:`hte_sweep.engine.integrators` holds
the registry, the only list of integrators.

Kernel lines follow :mod:`hte_sweep.engine.kernels.codegen`: the state at node n
is ``u0{i}, v0{i}, a0{i}``; a step must define ``u1{i}, v1{i}, a1{i}`` at
node n + 1, and may read its own rows and step constants, the system rows
(see :func:`hte_sweep.engine.kernels.terms.accel`) and the forcing's names.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from hte_sweep.errors import InputError

R20 = (1.0, 1.12, 1.25, 1.4, 1.6, 1.8, 2.0, 2.24, 2.5, 2.8, 3.15, 3.55, 4.0, 4.5, 5.0, 5.6, 6.3, 7.1, 8.0, 9.0)


# Most steps one case may take: about three hours of a core, far beyond any useful run, and
# small enough that step counts, case-steps and the time n dt stay exact in int64 and float64.
MAX_STEPS = 10**12
DEFAULT_DURATION, DEFAULT_FREQUENCY = 300.0, 30.0  # for telling which key a step count is due to


class StepCountError(InputError):
    """A case would take more than :data:`MAX_STEPS` steps; ``stiff`` when the step is bound by the
    system's fastest eigenvalue (the caller names the model), else by the forcing or ``dt``."""

    def __init__(self, message: str, stiff: bool = False):
        super().__init__(message)
        self.stiff = stiff


def preferred_steps(n: float) -> int:
    """Round a step count up to the R20 preferred-number ladder, so that cases of nearby
    frequencies share a step and run in one batch.

    >>> preferred_steps(573_000), preferred_steps(1000), preferred_steps(1001)
    (630000, 1000, 1120)
    """
    if n <= 1:
        return 1
    decade = 10 ** math.floor(math.log10(n))
    for r in R20 + (10.0,):
        steps = round(r * decade)
        if steps >= n - 1e-9:
            return int(steps)
    raise AssertionError("unreachable")


def preferred_period_steps(n: float) -> int:
    """Round steps per period up to 8 numbers per octave, (8 + j) 2^e: the integrators' own
    counts (powers of two) stay, nearby counts are shared.

    >>> preferred_period_steps(128), preferred_period_steps(129), preferred_period_steps(172)
    (128, 144, 176)
    """
    n = max(1, math.ceil(n - 1e-9))
    if n <= 16:
        return n
    e = math.floor(math.log2(n)) - 3
    for j in range(8, 17):
        if j * 2**e >= n:
            return j * 2**e
    raise AssertionError("unreachable")


def preferred_steps_of(n: np.ndarray) -> np.ndarray:
    """:func:`preferred_steps` of every value of ``n`` (below 1e22), at once.

    >>> preferred_steps_of(np.array([573_000, 1000, 1001, 0.5])).tolist()
    [630000, 1000, 1120, 1]
    """
    n = np.asarray(n, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        decade = 10.0 ** np.floor(np.log10(np.where(n > 1, n, 1.0)))
    ladder = np.round(np.asarray(R20 + (10.0,)) * decade[..., None])  # as round(r * decade) does
    first = np.argmax(ladder >= n[..., None] - 1e-9, axis=-1)
    steps = np.take_along_axis(ladder, first[..., None], axis=-1)[..., 0]
    return np.where(n <= 1, 1, steps).astype(np.int64)


def explicit_steps(dt: float, duration: float) -> int:
    """Step count for an explicit ``dt`` (the step used is duration / count)."""
    return max(1, math.ceil(duration / dt - 1e-9))


def _preferred(ideal: np.ndarray, rounding=None) -> np.ndarray:
    """``rounding`` (default :func:`preferred_steps`) of every value of ``ideal``, each distinct
    value rounded once."""
    rounding = rounding or preferred_steps
    values, where = np.unique(ideal, return_inverse=True)
    rounded = np.array([rounding(float(n)) for n in values], dtype=np.int64)
    return rounded[where].reshape(np.shape(ideal))


def explicit_dt_note(dt, duration: float) -> str | None:
    """What a sweep or ``simulate`` states when an explicit ``dt`` does not divide ``duration``
    (the step used is then duration / count, slightly shorter); None when it does, or for "auto".

    >>> explicit_dt_note(3e-4, 1.0)
    'dt 0.0003 s does not divide the duration of 1 s: 3334 steps of 0.00029994001 s are taken'
    >>> explicit_dt_note(2.5e-4, 1.0) is None
    True
    """
    if isinstance(dt, str):
        return None
    n = explicit_steps(dt, duration)
    used = duration / n
    if abs(used - dt) <= 1e-9 * dt:
        return None
    return f"dt {dt:g} s does not divide the duration of {duration:g} s: {n} steps of {used:.8g} s are taken"


class Integrator(ABC):
    """A method that turns cases into results."""

    name: ClassVar[str]
    order: ClassVar[int | None]
    summary: ClassVar[str]  # what it is, in a line (the README's table)

    @abstractmethod
    def steps(self, eigenvalues: np.ndarray, highest_frequency: np.ndarray, duration: float, dt) -> np.ndarray:
        """Step counts of cases of one system (``eigenvalues`` of its first-order matrix)
        whose force has the ``highest_frequency`` [Hz] each, for ``dt`` (seconds or "auto")."""

    @abstractmethod
    def core_seconds(self, steps: np.ndarray, points: np.ndarray) -> float:
        """Nominal time on one core of cases with ``steps`` steps and ``points`` points."""


class TimeStepping(Integrator):
    """A fixed-step integrator that runs in the generated kernels."""

    steps_per_period: ClassVar[int]  # at dt="auto", of the highest forcing frequency
    # Fewest steps per period of the highest forcing frequency that an explicit dt may give: the
    # coarsest step whose energies stay within 1 % of converged ones (each class says
    # why). Never below 8: the energy sums resolve one sign change of a power per step, and the powers
    # change sign four times per period.
    min_steps_per_period: ClassVar[int] = 8
    ns_per_case_step_per_point: ClassVar[float]  # nominal cost on one core, for estimates

    def max_stable_dt(self, eigenvalues: np.ndarray) -> float:
        """Largest stable step for a system with ``eigenvalues``; unconditionally stable by default."""
        return math.inf

    def auto_dt(self, eigenvalues: np.ndarray, highest_frequency: np.ndarray) -> np.ndarray:
        """Step before rounding of ``dt="auto"``: :attr:`steps_per_period` per period."""
        return 1.0 / (highest_frequency * self.steps_per_period)

    def steps(self, eigenvalues, highest_frequency, duration, dt):
        highest_frequency = np.asarray(highest_frequency, dtype=float)
        if dt != "auto":
            count = duration / dt
            if not count <= MAX_STEPS:
                raise StepCountError(
                    f"dt: {dt:g} s gives {count:.3g} steps over the duration of {duration:g} s; "
                    f"a case may take at most {MAX_STEPS:.0e}"
                )
            return np.full(highest_frequency.shape, explicit_steps(dt, duration), dtype=np.int64)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            ideal = duration / self.auto_dt(eigenvalues, highest_frequency)
        if not np.all(ideal <= MAX_STEPS):  # NaN included
            self._too_many_steps(ideal, highest_frequency, duration)
        if np.size(ideal) <= 4:  # one call per system: the scalar rounding is faster on a few values
            return np.array([preferred_steps(float(n)) for n in np.ravel(ideal)], dtype=np.int64).reshape(
                highest_frequency.shape
            )
        return preferred_steps_of(ideal).reshape(highest_frequency.shape)

    def _too_many_steps(self, ideal, highest_frequency, duration):
        """Raise the :class:`StepCountError` of the worst case of ``ideal`` steps."""
        worst = int(np.argmax(np.where(np.isnan(ideal), np.inf, ideal)))
        count, f = float(np.ravel(ideal)[worst]), float(np.ravel(highest_frequency)[worst])
        by_forcing = duration * f * self.steps_per_period
        limit = f"a case may take at most {MAX_STEPS:.0e}"
        if not count <= by_forcing * (1 + 1e-9):  # the step is bound by the fastest eigenvalue
            raise StepCountError(
                f"{self.name} at dt auto needs {count:.3g} steps over the duration of "
                f"{duration:g} s for its fastest eigenvalue; {limit}",
                stiff=True,
            )
        with np.errstate(divide="ignore"):
            off_frequency = abs(math.log10(f / DEFAULT_FREQUENCY)) if f > 0 else math.inf
        off_duration = abs(math.log10(duration / DEFAULT_DURATION))
        what = f"needs {count:.3g} steps at dt auto ({self.steps_per_period} per period); {limit}"
        if off_frequency > off_duration:
            raise StepCountError(f"frequency: {f:g} Hz over a duration of {duration:g} s {what}")
        raise StepCountError(f"duration: {duration:g} s at {f:g} Hz {what}")

    def period_steps(self, eigenvalues, highest_frequency, period) -> np.ndarray:
        """Steps per forcing ``period`` at dt="auto" for a periodic force: the step of
        :meth:`auto_dt` made to divide the period, the count rounded up by
        :func:`preferred_period_steps`."""
        ideal = np.asarray(period, dtype=float) / self.auto_dt(eigenvalues, highest_frequency)
        return _preferred(ideal, preferred_period_steps)

    def core_seconds(self, steps, points):
        return float(np.sum(self.ns_per_case_step_per_point * 1e-9 * np.asarray(steps) * np.asarray(points)))

    def step_constants(self, dt: float) -> dict[str, float]:
        """Constants of a step of size ``dt``, shared by every lane (names the step lines read)."""
        return {}

    def param_rows(self, p: int, forcing) -> list[str]:
        """Rows of per-case constants for ``p`` points and ``forcing``."""
        return []

    def parameters(
        self,
        kh: np.ndarray,
        chat: np.ndarray,
        force_mass: float,
        force_point: int,
        components: list[tuple[float, float]],
        dt: float,
    ) -> dict[str, float]:
        """Values of :meth:`param_rows` for one case: kh = M^-1 K, chat = M^-1 C, ``force_mass``
        = M at the force point, ``components`` = the forcing's ``(omega_k, a_k)``."""
        return {}

    @abstractmethod
    def step_lines(self, p: int, fp: int, forcing) -> list[str]:
        """Lines of one step for ``p`` points, the force on point ``fp`` (0-based)."""


class SteadyState(Integrator):
    """A method without time steps: the periodic steady state in closed form."""

    order: ClassVar[int | None] = None
    seconds_per_case: ClassVar[float]  # nominal cost on one core, for estimates
    forces: ClassVar[str] = "periodic"  # what it needs: periodic forces, or "random" ones with a spectrum

    def steps(self, eigenvalues, highest_frequency, duration, dt):
        return np.ones(np.shape(highest_frequency), dtype=np.int64)

    def core_seconds(self, steps, points):
        return self.seconds_per_case * np.size(steps)

    @abstractmethod
    def energies(self, system, forcing, frequency: float, amplitude: float, duration: float) -> dict:
        """Results of one case (the integrator outputs of :mod:`hte_sweep.results.variables`)."""
