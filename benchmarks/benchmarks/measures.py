"""The cost of the vibration measures that every case carries: microseconds per case of the three
derive functions (tool_acceleration_rms, weighted_acceleration, absorbed_power) on one block of cases."""

import time

import numpy as np
from scipy import signal

from hte_sweep.engine.integrators.harmonic import steady_phasors
from hte_sweep.results.compute import CaseBlock, systems_of
from hte_sweep.results.measures import MEASURES, block_measures
from hte_sweep.study.build import build

from .common import SEED, require_close

# The seed study (6 cases); 4096 cases of both models, x and y, 32 frequencies 10-500 Hz, 4 amplitudes
# and 8 tool masses, as simulate computes them (the amplitudes share their solves); and 4096 cases at
# one amplitude, 128 frequencies, as a sweep's batches hold them (it runs one amplitude and scales).
GRIDS = {
    "seed": dict(SEED),
    "grid4096": dict(
        models=SEED["models"],
        directions=("x", "y"),
        frequency=np.geomspace(10.0, 500.0, 32),
        amplitude=[50.0, 100.0, 200.0, 400.0],
        tool_mass=np.arange(1.0, 9.0),
    ),
    "sweep4096": dict(
        models=SEED["models"],
        directions=("x", "y"),
        frequency=np.geomspace(10.0, 500.0, 128),
        amplitude=[200.0],
        tool_mass=np.arange(1.0, 9.0),
    ),
}
ROUNDS = 7  # best of: the cores are shared


def wh_analog(frequency):
    """W_h from its poles and zeros through scipy (ISO 8041-1: f1 = 10^0.8 Hz, f2 = 10^3.1 Hz,
    w3 = w4 = 100 1/s, Q1 = Q2 = 1/sqrt(2), Q4 = 0.64)."""
    w1, w2, w4 = 2 * np.pi * 10**0.8, 2 * np.pi * 10**3.1, 100.0
    poles = np.concatenate(
        [np.roots([1, w1 * np.sqrt(2), w1**2]), np.roots([1, w2 * np.sqrt(2), w2**2]), np.roots([1, w4 / 0.64, w4**2])]
    )
    return signal.freqs_zpk([0.0, 0.0, -100.0], poles, w2**2 * w4, worN=2 * np.pi * np.atleast_1d(frequency))[1]


def reference(block):
    """The measures case by case, by another route: the steady phasors of the harmonic integrator,
    W_h through scipy, the power as the mean power of the force (not of the dampers)."""
    out = {name: [] for name in MEASURES}
    for system, forcing, f, f0 in zip(block.systems, block.cases.forcing, block.cases.frequency, block.cases.amplitude):
        ((omega, force),) = forcing.steady_components(float(f), float(f0))
        _, v, a = steady_phasors(system.mass, system.damping, system.stiffness, system.force_point, omega, force)
        rms = abs(a[system.tool_point]) / np.sqrt(2)
        out["tool_acceleration_rms"].append(rms)
        out["weighted_acceleration"].append(abs(wh_analog(omega / (2 * np.pi))[0]) * rms)
        out["absorbed_power"].append(0.5 * np.real(force * np.conj(v[system.force_point])))
    return out


class MeasuresCost:
    params = list(GRIDS)
    param_names = ["cases"]
    unit = "us/case"
    timeout = 120

    def setup(self, grid):
        self.study = build(**GRIDS[grid], duration=10.0)
        self.cases = self.study.cases()
        block = self.block()
        got, want = block_measures(block), reference(block)
        for name in MEASURES:
            require_close(f"{grid}: {name} against the harmonic phasors", got[name], want[name], 1e-10)

    def block(self):
        """A fresh block, as the engine makes one for every call (its systems are built anyway)."""
        return CaseBlock(self.study, self.cases, systems_of(self.study, self.cases))

    def track_us_per_case(self, grid):
        """The three derive functions of the registry on one block of every case of the grid."""
        from hte_sweep.results.variables import VARIABLES

        derives = [VARIABLES[name].derive for name in MEASURES]
        best = float("inf")
        for _ in range(ROUNDS):
            block = self.block()
            start = time.perf_counter()
            for derive in derives:
                derive({}, block)
            best = min(best, time.perf_counter() - start)
        return best / len(self.cases) * 1e6
