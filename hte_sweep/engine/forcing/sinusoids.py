"""A force made of sinusoids: F(t) = F0 sum_k a_k sin(2 pi f_k t + phi_k).

Internal: not part of the public API (see :mod:`hte_sweep`).

Each component's frequency is a multiple of the case's frequency (``ratio``)
or an absolute one (``hz``). In the kernels every component carries sin and
cos of its phase from node to node by exact rotations through half a step,
re-evaluated from t = n dt every :data:`~hte_sweep.engine.kernels.codegen.RESYNC`
steps so that rounding never accumulates.

>>> SINE.highest_frequency(30.0)
30.0
>>> SINE.steady_components(30.0, 200.0)
[(188.49555921538757, (200+0j))]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from math import lcm

import numpy as np

from hte_sweep.engine.forcing.base import Forcing
from hte_sweep.errors import InputError

# The steady state of several components is periodic when their frequencies are whole
# multiples of one fundamental; beyond this many harmonics it is taken as not periodic.
MAX_HARMONIC = 64
RATIONAL_TOLERANCE = 1e-9  # relative: a frequency ratio closer than this to a fraction is that fraction
# Most components of one waveform. A kernel's code is written out per component, and numba's compile
# time grows faster than the code: with model 2 (3 points; docs/benchmarks.md) 16 components compile
# in 5-8 s, 32 in 7-14 s, 64 in some 27 s, and 300 had not compiled after 120 s.
MAX_COMPONENTS = 16


def check_count(count: int, where: str, holder: str = "") -> None:
    """Refuse a waveform of more than :data:`MAX_COMPONENTS` components, naming ``where`` (and the
    ``holder`` of the components: ``"'w.csv' has "``).

    >>> check_count(17, "forcing.w.components")
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: forcing.w.components: 17 components; a waveform may have at most 16 (its kernels' compile time grows steeply with the count)
    """
    if count > MAX_COMPONENTS:
        raise InputError(
            f"{where}: {holder}{count:,} components; a waveform may have at most {MAX_COMPONENTS} "
            "(its kernels' compile time grows steeply with the count)"
        )


@dataclass(frozen=True)
class Component:
    """``a sin(2 pi f t + phase)`` with f = ``ratio`` times the case's frequency, or ``hz``."""

    ratio: float | None = None
    hz: float | None = None
    amplitude: float = 1.0
    phase: float = 0.0  # radians
    # Where the input gave its ratio or hz, for messages: a key (forcing.w.components[1].ratio) or a
    # file's line and column. Not part of its value.
    frequency_key: str = field(default="forcing", compare=False, repr=False)

    def frequency(self, fundamental):
        return self.ratio * fundamental if self.hz is None else self.hz

    def definition(self) -> dict:
        """The component as a config gives it (phase in degrees)."""
        key = {"ratio": self.ratio} if self.hz is None else {"hz": self.hz}
        return {**key, "amplitude": self.amplitude, "phase": math.degrees(self.phase)}


@dataclass(frozen=True)
class Sinusoids(Forcing):
    """A sum of sinusoidal components (see the module docstring)."""

    name: str
    components: tuple[Component, ...]

    def __post_init__(self):
        check_count(len(self.components), f"forcing.{self.name}")  # whatever kind made it

    def highest_frequency(self, frequency):
        shape = np.shape(frequency)
        highest = np.max(
            [np.broadcast_to(np.asarray(c.frequency(frequency), dtype=float), shape) for c in self.components], axis=0
        )
        return float(highest) if highest.ndim == 0 else highest

    def harmonics(self, frequency: float) -> tuple[float, tuple[int, ...]] | None:
        """``(f0, n)``: every component's frequency is n_k f0 [Hz], the force periodic with period
        1 / f0; None if no f0 with n_k <= :data:`MAX_HARMONIC` exists.

        >>> Sinusoids("w", (Component(ratio=1.0), Component(ratio=1.5))).harmonics(30.0)
        (15.0, (2, 3))
        >>> Sinusoids("w", (Component(ratio=1.0), Component(hz=31.4159))).harmonics(30.0) is None
        True
        """
        freqs = [float(c.frequency(frequency)) for c in self.components]
        first = freqs[0]
        fractions = []
        for f in freqs:
            q = Fraction(f / first).limit_denominator(MAX_HARMONIC)
            if abs(float(q) - f / first) > RATIONAL_TOLERANCE * (f / first):
                return None
            fractions.append(q)
        scale = lcm(*(q.denominator for q in fractions))
        numerators = [q.numerator * (scale // q.denominator) for q in fractions]
        common = math.gcd(*numerators)
        n = tuple(k // common for k in numerators)
        if max(n) > MAX_HARMONIC:
            return None
        return first / n[0], n

    def period(self, frequency: float) -> float | None:
        """The common period [s] of the components at ``frequency``, None if they have none."""
        found = self.harmonics(frequency)
        return None if found is None else 1.0 / found[0]

    def definition(self) -> dict:
        """The waveform as a config gives it: ``{"components": [...]}``."""
        return {"components": [c.definition() for c in self.components]}

    def peak(self) -> float:
        return max(c.amplitude for c in self.components)

    def steady_components(self, frequency, amplitude):
        return [
            (
                2 * np.pi * c.frequency(frequency),
                amplitude * c.amplitude * complex(math.cos(c.phase), math.sin(c.phase)),
            )
            for c in self.components
        ]

    def kernel_key(self) -> str:
        return f"sines{len(self.components)}"

    def _k(self):
        return range(len(self.components))

    def param_rows(self) -> list[str]:
        return [f"{q}{k}" for k in self._k() for q in ("fa", "om", "fr", "ph", "ch", "sh")]

    def parameters(self, frequency, amplitude, dt):
        rows = {}
        for k, c in enumerate(self.components):
            f = c.frequency(frequency)
            w = 2 * np.pi * f
            rows |= {
                f"fa{k}": amplitude * c.amplitude,
                f"om{k}": w,
                f"fr{k}": f,
                f"ph{k}": c.phase,
                f"ch{k}": np.cos(w * dt / 2),
                f"sh{k}": np.sin(w * dt / 2),
            }
        return rows

    def kernel_components(self, frequency, amplitude):
        return [(2 * np.pi * c.frequency(frequency), amplitude * c.amplitude) for c in self.components]

    def node_rows(self):
        return [(f"{q}{k}", f"{q}{k}_0", f"{q}{k}_1") for k in self._k() for q in ("sin", "cos")]

    def phase_names(self):
        return [(f"sin{k}_0", f"cos{k}_0", f"sin{k}_1", f"cos{k}_1") for k in self._k()]

    def resync_lines(self) -> list[str]:
        lines = []
        for k in self._k():
            lines += [
                f"cyc{k} = fr{k} * dt * n",
                f"th{k} = 2.0 * math.pi * (cyc{k} - math.floor(cyc{k})) + ph{k}",
                f"sin{k}_0 = math.sin(th{k})",
                f"cos{k}_0 = math.cos(th{k})",
            ]
        return lines

    def step_lines(self) -> list[str]:
        lines = []
        for k in self._k():  # two rotations by half a step: the middle and the end of the step
            lines += [
                f"sin{k}_m = sin{k}_0 * ch{k} + cos{k}_0 * sh{k}",
                f"cos{k}_m = cos{k}_0 * ch{k} - sin{k}_0 * sh{k}",
                f"sin{k}_1 = sin{k}_m * ch{k} + cos{k}_m * sh{k}",
                f"cos{k}_1 = cos{k}_m * ch{k} - sin{k}_m * sh{k}",
            ]
        return lines + self._force_lines("0") + self._force_lines("m", derivative=False) + self._force_lines("1")

    def node_force_lines(self) -> list[str]:
        return self._force_lines("0")

    def _force_lines(self, node: str, derivative: bool = True) -> list[str]:
        lines = [f"force{node} = " + " + ".join(f"fa{k} * sin{k}_{node}" for k in self._k())]
        if derivative:
            lines.append(f"dforce{node} = " + " + ".join(f"fa{k} * om{k} * cos{k}_{node}" for k in self._k()))
        return lines

    def start_force(self, params):
        return sum(params[f"fa{k}"] * np.sin(params[f"ph{k}"]) for k in self._k())

    def end_force(self, state, params):
        force = sum(params[f"fa{k}"] * state[f"sin{k}"] for k in self._k())
        dforce = sum(params[f"fa{k}"] * params[f"om{k}"] * state[f"cos{k}"] for k in self._k())
        return force, dforce


SINE = Sinusoids("sine", (Component(ratio=1.0),))
