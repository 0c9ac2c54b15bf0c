"""The sweep engine end to end: config, local dask cluster, batches, zarr store."""

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr

from hte_sweep import simulate
from hte_sweep.study.cases import with_grid_dims

from .common import require_close

# 2 models x 3 directions x 8 frequencies x 2 amplitudes x 4 tool masses = 384
# cases, 192 of them run (the other amplitude follows by F0^2 scaling).
MID_SIZE_CONFIG = """\
models: [iso10068_2012_model1, iso10068_2012_model2]
directions: [x, y, z]
frequency: {third_octave: [20, 100]}
amplitude: [100, 200]
tool_mass: {start: 2, stop: 8, num: 4}
duration: 20
integrator: rk4
dt: auto
batch_size: 32
cluster: {workers: 2, threads_per_worker: 1}
"""
VARIABLES = ("energy", "energy_point", "input_energy", "work", "dissipated", "stored_energy", "dt")
# The store and simulate run the same cases through different paths (batches on
# workers, F0^2 scaling, region writes vs one in-process call); the scaling
# differs from a direct run by rounding only.
AGREEMENT_WITH_SIMULATE = 1e-9


def sweep_engine():
    """``(config, sweep)`` modules of the sweep engine; NotImplementedError (asv: skip) without them."""
    try:
        from hte_sweep.study import config
        from hte_sweep.sweep import runner as sweep
    except ImportError as exc:
        raise NotImplementedError(f"the sweep engine is not importable: {exc}") from None
    if not (hasattr(config, "parse") and hasattr(sweep, "run_sweep")):
        raise NotImplementedError("the sweep engine has no config.parse or sweep.run_sweep")
    return config, sweep


class SilentProgress:
    def update(self, cases, work):
        pass

    def close(self):
        pass


def run_mid_size(out: Path):
    config, sweep = sweep_engine()
    job = config.parse(MID_SIZE_CONFIG, name="mid_size", out=out)
    return job, sweep.run_sweep(job, overwrite=True, progress=SilentProgress(), echo=lambda line: None)


class MidSizeSweep:
    number = 1
    repeat = (1, 3, 60.0)
    warmup_time = 0
    timeout = 300
    tmp = None

    def setup_cache(self):
        try:
            sweep_engine()
        except NotImplementedError:
            return  # setup skips the benchmark
        with tempfile.TemporaryDirectory() as tmp:
            job, summary = run_mid_size(Path(tmp) / "mid_size.zarr")
            if summary.cases_done != job.grid.size:
                raise AssertionError(f"mid-size sweep: {summary.cases_done} of {job.grid.size} cases done")
            stored = xr.open_zarr(summary.output).load()
            g = job.grid
            direct = with_grid_dims(  # every grid dim, as the store has them
                simulate(
                    g.models,
                    g.directions,
                    g.frequency,
                    g.amplitude,
                    g.tool_mass,
                    duration=job.duration,
                    integrator=job.study.integrator.name,
                    dt=job.dt,
                )
            )
            for name in VARIABLES:
                require_close(
                    f"mid-size sweep store vs simulate: {name}", stored[name], direct[name], AGREEMENT_WITH_SIMULATE
                )
            if not np.all(stored.status == 0):
                raise AssertionError("mid-size sweep: some cases are not ok")

    setup_cache.timeout = 300

    def setup(self):
        sweep_engine()
        self.tmp = Path(tempfile.mkdtemp())

    def teardown(self):
        if self.tmp is not None:  # asv tears down a skipped benchmark too
            shutil.rmtree(self.tmp, ignore_errors=True)

    def time_run(self):
        run_mid_size(self.tmp / "mid_size.zarr")


# Model 2 (the kernels' three-point case, as KernelThroughput) x 3 directions x 15
# third-octave bands 20-500 Hz x 8 tool masses = 360 cases at one amplitude, every
# one stepped through 300 s: about 2.2e9 case-steps, some 15 s of both cores.
THROUGHPUT_CONFIG = """\
models: [iso10068_2012_model2]
directions: [x, y, z]
frequency: {third_octave: [20, 500]}
amplitude: 200
tool_mass: {start: 1, stop: 8, num: 8}
duration: 300
integrator: rk4
steady_state: "off"
"""
KERNEL_CASES = 4096  # a full batch of lanes: the kernels' best rate
# The kernel's reference runs just before and just after the sweep, each about a quarter of its
# work, so that it covers seconds of the same stretch of time as the sweep: single 50 ms runs of
# it ranged over 1.2-1.96e8 case-steps/s within a minute.
REFERENCE_SHARE = 0.25
# Single sweeps measured 0.77-0.97 of the kernel within a day (other jobs share the cores): the
# median of three, each against the kernel's runs on either side of it.
SWEEP_ROUNDS = 3


class SweepThroughput:
    """Case-steps per second of a sweep that steps every case through its whole duration, wall
    clock from the call to its return (cluster start and store writes included), over the rate of
    the kernel alone on two threads, measured over seconds just before and just after it; the
    median of :data:`SWEEP_ROUNDS` such sweeps, run in turn with the kernel's runs."""

    number = 1
    repeat = 1
    warmup_time = 0
    timeout = 600
    unit = "sweep rate / kernel rate"
    tmp = None

    def setup(self):
        config, _ = sweep_engine()
        from .common import KernelBatch

        self.tmp = Path(tempfile.mkdtemp())
        self.job = config.parse(THROUGHPUT_CONFIG, name="throughput", out=self.tmp / "throughput.zarr")
        self.kernel = KernelBatch("rk4", KERNEL_CASES)
        self.kernel.check_against_steady_state()
        work = float(np.sum(self.job.study.case_steps()))
        self.kernel_steps = max(2000, round(REFERENCE_SHARE * work / KERNEL_CASES))
        self.kernel.advance(2000, 2)  # warm

    def teardown(self):
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)

    def _kernel_seconds(self) -> float:
        start = time.perf_counter()
        self.kernel.advance(self.kernel_steps, 2)
        return time.perf_counter() - start

    def track_off_over_kernel(self):
        _, sweep = sweep_engine()
        kernel_seconds = [self._kernel_seconds()]
        ratios = []
        for _ in range(SWEEP_ROUNDS):
            summary = sweep.run_sweep(self.job, overwrite=True, progress=SilentProgress(), echo=lambda line: None)
            kernel_seconds.append(self._kernel_seconds())
            if summary.cases_done != self.job.grid.size:
                raise AssertionError(f"throughput sweep: {summary.cases_done} of {self.job.grid.size} cases done")
            stored = xr.open_zarr(summary.output)
            if not np.all(stored.status == 0) or not np.all(stored.simulated_time == self.job.duration):
                raise AssertionError("throughput sweep: a case failed or did not run its whole duration")
            kernel_rate = 2 * KERNEL_CASES * self.kernel_steps / (kernel_seconds[-2] + kernel_seconds[-1])
            ratios.append(summary.case_steps_per_second / kernel_rate)
        return float(np.median(ratios))


SEED_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "seed.yaml"


class SeedSweep:
    """``hte_sweep.sweep.runner.run_sweep`` of configs/seed.yaml into a new store, on the cluster it chooses."""

    number = 1
    repeat = (1, 5, 30.0)
    warmup_time = 0
    tmp = None

    def setup(self):
        self.config, self.sweep = sweep_engine()
        self.tmp = Path(tempfile.mkdtemp())
        self.n = 0
        job = self.config.load(SEED_CONFIG, out=self.tmp / "check.zarr")
        self.sweep.run_sweep(job, progress=SilentProgress(), echo=lambda line: None)
        stored = xr.open_zarr(job.output).load()
        direct = with_grid_dims(simulate(duration=job.duration))  # every grid dim, as the store has them
        for name in VARIABLES:
            require_close(f"seed sweep store vs simulate: {name}", stored[name], direct[name], AGREEMENT_WITH_SIMULATE)

    def teardown(self):
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)

    def time_run(self):
        self.n += 1
        job = self.config.load(SEED_CONFIG, out=self.tmp / f"run{self.n}.zarr")
        self.sweep.run_sweep(job, progress=SilentProgress(), echo=lambda line: None)
