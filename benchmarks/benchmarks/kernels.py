"""Throughput of the batch kernels in ns per case-step, as the engine calls them."""

import time

from hte_sweep.engine.kernels.codegen import TILE

from .common import TIME_STEPPING, KernelBatch

# Lane-steps per timed call: about 0.1 s of work, so that laying out the
# buffer and starting threads stay within a few percent of the total.
LANE_STEPS_PER_CALL = 2**23
REPEATS = 5  # best of: the cores are shared, the minimum is the least disturbed run


class KernelThroughput:
    params = (TIME_STEPPING, [1, 64, 4096], [1, 2])
    param_names = ["integrator", "cases", "threads"]
    unit = "ns/case-step"
    timeout = 120

    def setup(self, integrator, n_cases, threads):
        self.batch = KernelBatch(integrator, n_cases)
        self.batch.check_against_steady_state()
        # Padding lanes of a part-filled tile cost as much as real ones: they count in the
        # work of a call but not in the case-steps it is charged for.
        padded = -(-n_cases // TILE) * TILE
        self.n_steps = max(1000, LANE_STEPS_PER_CALL // padded)
        self.batch.check_threads(self.n_steps, threads)

    def track_ns_per_case_step(self, integrator, n_cases, threads):
        best = float("inf")
        for _ in range(REPEATS):
            start = time.perf_counter()
            self.batch.advance(self.n_steps, threads)
            best = min(best, time.perf_counter() - start)
        return best / (n_cases * self.n_steps) * 1e9
