"""The interface of a forcing: what drives the tool point of a case.

A forcing is F(t) = F0 w(t), F0 the case's ``amplitude`` and w a waveform
that may depend on the case's ``frequency`` (its fundamental). It gives:

- for planning: its highest frequency, which fixes the step size;
- for the kernels: the per-case rows it adds (:meth:`Forcing.param_rows`,
  :meth:`Forcing.parameters`), the state it carries from node to node
  (:meth:`Forcing.node_rows`), the lines that re-evaluate that state exactly
  (:meth:`Forcing.resync_lines`) and the lines that advance it over a step
  and give F and dF/dt at the nodes (:meth:`Forcing.step_lines`);
- for the steady state: its phasors, one per sinusoidal component.

A :class:`ForcingKind` reads one form of a waveform's definition in a
config, the ``KIND`` of ``forcing: {NAME: {KIND: value}}``, and gives the
:class:`Forcing` it defines; :mod:`hte_sweep.engine.forcing` keeps the
registry of kinds that the ``forcing`` parser dispatches through.

Kernel lines follow :mod:`hte_sweep.engine.kernels.codegen`'s conventions: rows by
their names, and after :meth:`Forcing.step_lines` the names ``force0``,
``dforce0`` (F and dF/dt at node n), ``forcem`` (F at the middle of the
step), ``force1``, ``dforce1`` (at node n + 1).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from hte_sweep.errors import InputError, hint

FORCE_NAMES = ("force0", "dforce0", "forcem", "force1", "dforce1")


class Forcing(ABC):
    """A force F0 w(t) on the force point; see the module docstring."""

    name: str
    sampled = False  # read by the kernels from a sampled record (:mod:`.sampled`), not from phases
    realisations = 0  # realisations of a random force: the length of the ``realisation`` dim

    def realisation(self, index: int) -> Forcing:
        """Realisation ``index`` of a random force; a deterministic force is its own."""
        return self

    def spectrum(self):
        """The one-sided PSD of a stationary random force (:class:`~hte_sweep.engine.forcing.random.Spectrum`,
        at unit F0), for the ``spectral`` integrator; None for any other force."""
        return None

    def for_duration(self, duration: float, settle: float = 0.0) -> Forcing:
        """The force of a study of ``duration`` [s] after ``settle`` [s] of start-up (a sampled record is
        made for them, or cut to them, or refused)."""
        return self

    def frequency_span(self, frequency: float) -> list[float]:
        """The frequencies [Hz] of the force at the case ``frequency`` (for the range-of-validity warning)."""
        return [omega / (2 * np.pi) for omega, _ in self.steady_components(frequency, 1.0)]

    def lines(self, frequency: float) -> tuple[np.ndarray, np.ndarray]:
        """``(omega, |F|^2)`` at unit amplitude, arrays: the force's spectral lines, whose mean square
        is sum |F|^2 / 2. Components of one frequency are one sinusoid: their phasors add first (for a
        periodic force, "one frequency" is one harmonic of its fundamental)."""
        components = self.steady_components(frequency, 1.0)
        if len(components) == 1:
            ((omega, phasor),) = components
            return np.array([float(omega)]), np.array([phasor.real * phasor.real + phasor.imag * phasor.imag])
        found = self.harmonics(frequency)
        keys = found[1] if found is not None else [omega for omega, _ in components]
        merged: dict = {}
        for key, (omega, phasor) in zip(keys, components):
            if key in merged:
                merged[key] = (merged[key][0], merged[key][1] + phasor)
            else:
                merged[key] = (float(omega), complex(phasor))
        omegas = np.array([omega for omega, _ in merged.values()], dtype=float)
        phasors = np.array([phasor for _, phasor in merged.values()], dtype=complex)
        with np.errstate(over="ignore"):  # a component beyond float64's squares: inf, as its energies
            return omegas, phasors.real * phasors.real + phasors.imag * phasors.imag

    @abstractmethod
    def highest_frequency(self, frequency):
        """Highest frequency [Hz] in the force of cases of fundamental ``frequency`` (array-like)."""

    @abstractmethod
    def steady_components(self, frequency: float, amplitude: float) -> list[tuple[float, complex]]:
        """``[(omega_k, F_k)]``: the force is sum_k Im(F_k e^{i omega_k t}), omega in rad/s."""

    @abstractmethod
    def harmonics(self, frequency: float) -> tuple[float, tuple[int, ...]] | None:
        """``(f0, n)``, component k at n_k f0 [Hz] (in the order of :meth:`steady_components`),
        or None where the force is not periodic."""

    @abstractmethod
    def definition(self) -> dict:
        """What defines the forcing, as its config gives it (recorded in the results)."""

    @abstractmethod
    def kernel_key(self) -> str:
        """What the generated kernel depends on (e.g. the number of components)."""

    @abstractmethod
    def param_rows(self) -> list[str]:
        """Rows of per-case constants."""

    @abstractmethod
    def parameters(self, frequency: float, amplitude: float, dt: float) -> dict[str, float]:
        """Values of :meth:`param_rows` for one case."""

    @abstractmethod
    def node_rows(self) -> list[tuple[str, str, str]]:
        """State rows as ``(row, name at node n, name at node n + 1)``."""

    @abstractmethod
    def resync_lines(self) -> list[str]:
        """Lines that set every node-n name of :meth:`node_rows` exactly at node ``n`` (from ``dt``, ``n``).

        They also set the state at the start of a run from rest (``n = 0``).
        """

    @abstractmethod
    def step_lines(self) -> list[str]:
        """Lines that give the node-(n + 1) state and the force names of the module docstring."""

    def scratch_rows(self) -> list[str]:
        """Rows that :meth:`prestep_lines` write before every step and the step reads (by their names)."""
        return []

    def prestep_lines(self) -> list[str]:
        """Lines run over the lanes of a tile before each step (from ``dt``, ``n`` and the parameter rows)
        that define every name of :meth:`scratch_rows`: reads of sampled records, kept out of the step
        so that it vectorises."""
        return []

    @abstractmethod
    def node_force_lines(self) -> list[str]:
        """Lines that give ``force0`` and ``dforce0`` from the node-n state alone (also part of
        :meth:`step_lines`); the kernels use them to start from rest with F(0) != 0."""

    @abstractmethod
    def phase_names(self) -> list[tuple[str, str, str, str]]:
        """Per sinusoidal component: names of sin and cos of its phase at node n and node n + 1
        (``(sin_n, cos_n, sin_n1, cos_n1)``), for integrators that carry steady-state terms."""

    @abstractmethod
    def kernel_components(self, frequency: float, amplitude: float) -> list[tuple[float, float]]:
        """``[(omega_k, a_k)]`` in the order of :meth:`phase_names`: component k of the force is
        a_k sin(phase_k), and phase_k advances at omega_k."""

    def peak(self) -> float:
        """The largest amplitude of a component of w(t) (0 if it has none): the kernels run a case at a
        force amplitude F0 times this within their range, and scale its results (see
        :func:`hte_sweep.results.variables.kernel_amplitude`)."""
        return max((abs(float(a)) for _, a in self.kernel_components(1.0, 1.0)), default=0.0)

    @abstractmethod
    def end_force(self, state: dict[str, np.ndarray], params: dict[str, np.ndarray]):
        """``(F, dF/dt)`` per lane from the final node rows ``state`` and the parameter rows ``params``."""

    @abstractmethod
    def start_force(self, params: dict[str, np.ndarray]) -> np.ndarray:
        """F at t = 0 per lane, from the parameter rows."""


class ForcingKind(ABC):
    """A form of a waveform's definition, ``{KIND: value}``: reads its section into a :class:`Forcing`."""

    name: str  # the config key, KIND
    keys: tuple[str, ...] = ()  # the keys its section takes (of each entry, where it is a list of them)
    summary: str  # what the section gives, in one line (the docs' table of kinds)

    @abstractmethod
    def parse(self, name: str, value, where: str, base_dir: Path) -> Forcing:
        """The waveform ``name`` that ``value`` defines, or an :class:`~hte_sweep.errors.InputError`
        ``"<where>...: <what is wrong>"``; files are found relative to ``base_dir``."""

    def section(self, value, where: str) -> dict:
        """``value`` as a mapping of :attr:`keys` (None, as YAML gives ``KIND:`` alone, is empty);
        an InputError naming a key it does not take."""
        if value is None:
            return {}
        if not isinstance(value, dict):
            takes = f"of {', '.join(self.keys)}" if self.keys else "with no keys, {}"
            raise InputError(f"{where}: expected a mapping {takes}, got {value!r}")
        for key in value:
            if key not in self.keys:
                listing = f"allowed: {', '.join(self.keys)}" if self.keys else f"{self.name} takes none"
                raise InputError(f"{where}.{key}: unknown key" + hint(key, self.keys, listing))
        return value
