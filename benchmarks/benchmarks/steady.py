"""What the periodic steady state saves, and what simulate() costs beyond its kernels, as ratios
measured side by side in one run (the cores are shared: absolute times move, ratios less)."""

import time

import numpy as np

from hte_sweep import simulate
from hte_sweep.engine.kernels import lanes
from hte_sweep.results.compute import compute, systems_of
from hte_sweep.study.build import build

from .common import SEED, SEED_DURATION, require_close

ROUNDS = 5
# Steady state on and off differ by the extrapolation alone: 2e-10 on the seed study (measured);
# the README promises 1e-7.
AGREEMENT_WITH_OFF = 1e-7


def best_of(rounds, *calls):
    """Best wall time of each call, the calls timed in turn ``rounds`` times."""
    best = [float("inf")] * len(calls)
    for _ in range(rounds):
        for k, call in enumerate(calls):
            start = time.perf_counter()
            call()
            best[k] = min(best[k], time.perf_counter() - start)
    return best


class SeedSteadyState:
    """``simulate`` of the seed study (rk4, defaults, 300 s) with the steady state off over on; and of
    the seed study at 64 frequencies of 25-35 Hz (384 cases), where the fixed cost of a call and the
    one slowest case weigh less."""

    unit = "ratio"
    timeout = 300
    params = ["seed", "seed at 64 frequencies"]
    param_names = ["grid"]
    GRIDS = {"seed": SEED, "seed at 64 frequencies": {**SEED, "frequency": np.linspace(25.0, 35.0, 64)}}

    def setup(self, grid):
        kwargs = self.GRIDS[grid]
        self.auto = lambda: simulate(**kwargs, duration=SEED_DURATION)
        self.off = lambda: simulate(**kwargs, duration=SEED_DURATION, steady_state="off")
        auto, off = self.auto(), self.off()
        for name in ("energy_point", "input_energy", "work", "dissipated", "stored_energy"):
            require_close(f"{grid}, steady state auto vs off: {name}", auto[name], off[name], AGREEMENT_WITH_OFF)

    def track_off_over_auto(self, grid):
        auto, off = best_of(ROUNDS if grid == "seed" else 2, self.auto, self.off)
        return off / auto


class SimulateOverhead:
    """``simulate`` over 4096 frequencies of one system, 2 s each at a fixed dt, over the time of
    its kernels alone on the same lanes (both on every core)."""

    unit = "ratio"
    timeout = 300
    GRID = dict(
        models="iso10068_2012_model2",
        directions="z",
        frequency=np.linspace(20.0, 400.0, 4096),
        amplitude=200.0,
        tool_mass=5.0,
        duration=2.0,
        dt=1e-4,
    )

    def setup(self):
        study = build(**self.GRID)
        cases = study.cases()
        systems = systems_of(study, cases)
        par = lanes.pack(study.integrator, cases.forcing, systems, cases.frequency, cases.amplitude, 1e-4)
        n_steps = int(study.case_steps()[0])

        def kernels():
            run = lanes.Lanes(study.integrator, cases.forcing[0], systems[0].n_points, systems[0].force_point, par)
            run.run(n_steps, threads=2)

        self.kernels = kernels
        self.call = lambda: simulate(**self.GRID)
        ds = self.call()
        direct = compute(study)
        require_close(
            "4096 frequencies: simulate vs compute",
            ds.energy_point.values.reshape(direct["energy_point"].shape),
            direct["energy_point"],
            0.0,
        )

    def track_call_over_kernels(self):
        call, kernels = best_of(3, self.call, self.kernels)
        return call / kernels
