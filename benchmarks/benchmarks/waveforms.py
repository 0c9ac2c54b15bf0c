"""The cost of a waveform's components: time per case-step of a K-component waveform over a sine's."""

import time

from hte_sweep.engine.forcing import SINE, Component, Sinusoids

from .common import TIME_STEPPING, KernelBatch

# The rotary-tool waveform of configs/tools.yaml: the rotation rate and two harmonics.
ROTARY = Sinusoids(
    "rotary",
    (
        Component(ratio=1.0),
        Component(ratio=2.0, amplitude=0.5, phase=1.5707963267948966),
        Component(ratio=3.0, amplitude=0.25, phase=0.7853981633974483),
    ),
)
N_CASES = 4096
N_STEPS = 2**23 // N_CASES
ROUNDS = 5  # sine and waveform timed in turn, best of each: the cores are shared


class WaveformCost:
    """Both batches are checked against the closed-form or periodic steady state before timing."""

    params = TIME_STEPPING
    param_names = ["integrator"]
    unit = "ratio"
    timeout = 180

    def setup(self, integrator):
        self.batches = {}
        for forcing in (SINE, ROTARY):
            batch = KernelBatch(integrator, N_CASES, forcing=forcing)
            batch.check_against_steady_state()
            self.batches[forcing.name] = batch

    def track_three_components_over_sine(self, integrator):
        """Time per case-step of the 3-component waveform divided by the sine's, one thread."""
        best = dict.fromkeys(self.batches, float("inf"))
        for _ in range(ROUNDS):
            for name, batch in self.batches.items():
                start = time.perf_counter()
                batch.advance(N_STEPS, 1)
                best[name] = min(best[name], time.perf_counter() - start)
        return best["rotary"] / best["sine"]
