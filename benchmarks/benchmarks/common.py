"""Cases and independent references shared by the benchmarks.

Every benchmark checks its numbers in ``setup`` before anything is timed,
so that a fast but wrong kernel or engine fails the suite instead of
winning it. The references are independent of the code being timed: the
closed-form steady state (:mod:`hte_sweep.engine.integrators.harmonic`), the
physics of the start-up transient (docs/physics.md, section 6) and the
matrix-exponential discretisation.
"""

from __future__ import annotations

import numpy as np

from hte_sweep.engine import integrators
from hte_sweep.engine.forcing import SINE
from hte_sweep.engine.integrators import TimeStepping
from hte_sweep.engine.integrators.harmonic import steady_phasors
from hte_sweep.engine.kernels import energy, lanes
from hte_sweep.study.models import builtin_library

# The benchmarks' parametrisations: every registered time-stepping integrator.
TIME_STEPPING = [name for name, m in integrators.INTEGRATORS.items() if isinstance(m, TimeStepping)]

MODEL1 = "iso10068_2012_model1"
MODEL2 = "iso10068_2012_model2"
SEED = dict(models=(MODEL1, MODEL2), directions=("x", "y", "z"), frequency=30.0, amplitude=200.0, tool_mass=5.0)
SEED_DURATION = 300.0
ENERGY_KEYS = ("energy_point", "input_energy")
# Tolerances of KernelBatch.check_against_steady_state at dt = 1e-4 s, a few
# times the errors measured: 2e-6 for rk4 and exact (the quadrature),
# 3e-4 for newmark (second order: its discrete steady state is off by that).
STEADY_STATE_RTOL = {"rk4": 1e-5, "exact": 1e-5, "newmark": 1e-3}


def max_rel_error(got, want) -> float:
    """Largest relative difference where ``want`` is nonzero; infinite unless ``got`` is zero
    where ``want`` is and NaN where ``want`` is (the padding of the point axis)."""
    got, want = np.asarray(got, float), np.asarray(want, float)
    absent = np.isnan(want)
    mask = ~absent & (want != 0)
    if np.any(~np.isnan(got[absent])) or np.any(got[~absent & ~mask] != 0):
        return np.inf
    return float(np.max(np.abs(got[mask] - want[mask]) / np.abs(want[mask]), initial=0.0))


def require_close(what: str, got, want, rtol: float) -> None:
    err = max_rel_error(got, want)
    if not err <= rtol:
        raise AssertionError(f"{what}: relative error {err:.3g} exceeds {rtol:g}")


class KernelBatch:
    """A batch of ``n_cases`` model 2 cases for one integrator, with a fixed step ``dt``.

    Lanes cycle through the three directions, tool masses 1-7 kg and
    frequencies 20-40 Hz in 5 Hz steps, so neighbouring lanes differ and a
    window of 0.2 s holds whole periods of every lane.
    """

    DIRECTIONS = ("x", "y", "z")
    TOOL_MASSES = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0)
    FREQUENCIES = (20.0, 25.0, 30.0, 35.0, 40.0)
    AMPLITUDE = 200.0
    WINDOW = 0.2  # s: whole periods of every frequency above

    def __init__(self, integrator: str, n_cases: int, dt: float = 1e-4, forcing=SINE):
        lib = builtin_library()
        self.integrator, self.n_cases, self.dt = integrator, n_cases, dt
        self.method = integrators.get(integrator)
        self.forcing = forcing
        keys = [(self.DIRECTIONS[n % 3], self.TOOL_MASSES[n % 7], self.FREQUENCIES[n % 5]) for n in range(n_cases)]
        distinct = sorted(set(keys))
        where = {key: k for k, key in enumerate(distinct)}
        self.lane_of = np.array([where[key] for key in keys])
        self.distinct_systems = [lib.system(MODEL2, d, m) for d, m, _ in distinct]
        self.distinct_frequency = np.array([f for _, _, f in distinct])
        self.systems = [self.distinct_systems[k] for k in self.lane_of]
        self.frequency = self.distinct_frequency[self.lane_of]
        self.amplitude = np.full(n_cases, self.AMPLITUDE)
        self.force_point = self.systems[0].force_point
        self.n_points = self.systems[0].n_points
        # Packing runs a matrix exponential per lane for "exact"; a batch has
        # at most 105 distinct cases, so pack those and repeat their columns.
        par = lanes.pack(
            self.method,
            self.forcing,
            self.distinct_systems,
            self.distinct_frequency,
            np.full(len(distinct), self.AMPLITUDE),
            dt,
        )
        self.par = np.ascontiguousarray(par[:, self.lane_of])

    def lanes(self) -> lanes.Lanes:
        return lanes.Lanes(self.method, self.forcing, self.n_points, self.force_point, self.par)

    def advance(self, n_steps: int, threads: int) -> dict[str, np.ndarray]:
        """The engine's call: ``n_steps`` from rest on ``threads`` threads; final state rows by name."""
        run = self.lanes()
        run.run(n_steps, threads)
        return run.state()

    def run_kernel(self, n_steps: int, initial: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """The compiled kernel called once on one thread over all tiles from ``initial`` state rows
        at t = 0 (every other state row starts at zero, the forcing's own state and the
        acceleration are set by the kernel at step 0); final state rows by name."""
        run = self.lanes()
        run.set_rows(initial or {})
        run.kernel()(run.buf.reshape(-1), run.sig, run.n_tiles, 0, n_steps)
        return run.state()

    def summarise(self, state: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        params = self.lanes().params()
        force, dforce = self.forcing.end_force(state, params)
        return energy.finish(state, self.systems, force, dforce, self.dt)

    def check_against_steady_state(self) -> None:
        """Started on the closed-form steady state, every lane must carry the closed-form
        period-mean powers over whole periods (no transient to wait for)."""
        initial = {}
        # One phasor per component; u(t) = sum_k Im(U_k e^{i w_k t}): the value at t = 0 is sum_k Im(U_k).
        phasors = [
            [
                steady_phasors(s.mass, s.damping, s.stiffness, s.force_point, omega, force)
                for omega, force in self.forcing.steady_components(f, self.AMPLITUDE)
            ]
            for s, f in zip(self.distinct_systems, self.distinct_frequency)
        ]
        for part, q in enumerate("uva"):
            for i in range(self.n_points):
                initial[f"{q}{i}"] = np.array([sum(c[part][i].imag for c in ph) for ph in phasors])[self.lane_of]
        n_steps = round(self.WINDOW / self.dt)
        # summarise adds the quadrature's end terms for a start at rest; from the steady
        # state it misses a start term of relative order dt^2, far below the tolerance.
        got = self.summarise(self.run_kernel(n_steps, initial))
        window = n_steps * self.dt
        for key in ENERGY_KEYS:
            harmonic = integrators.get("harmonic")
            want = np.stack(
                [
                    np.asarray(harmonic.energies(s, self.forcing, f, self.AMPLITUDE, window)[key])
                    for s, f in zip(self.distinct_systems, self.distinct_frequency)
                ]
            )
            require_close(
                f"{self.integrator} kernel, {self.n_cases} cases, {key} vs closed-form steady state",
                got[key],
                want[self.lane_of],
                STEADY_STATE_RTOL[self.integrator],
            )

    def check_threads(self, n_steps: int, threads: int) -> None:
        """``advance`` on ``threads`` threads must give every lane what one kernel call gives it."""
        got = self.advance(n_steps, threads)
        want = self.run_kernel(n_steps)
        require_close(
            f"{self.integrator}, {self.n_cases} cases, advance on {threads} threads vs one kernel call",
            np.stack(list(got.values())),
            np.stack([want[row] for row in got]),
            1e-12,
        )
