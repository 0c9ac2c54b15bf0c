"""How long a waveform's kernel takes to compile against its number of components.

Each measurement is a fresh process with an empty kernel cache, which runs one short case of
``iso10068_2012_model2`` with a waveform of N components (ratios 1..N) and reports the time of the
first call less that of a second one of another frequency (the kernel then compiled and loaded).
The limit on components, ``MAX_COMPONENTS`` of ``hte_sweep/engine/forcing/sinusoids.py``, keeps the
slowest compile some seconds (docs/benchmarks.md); the measuring process lifts it, so that counts
above it can be measured.

    python benchmarks/component_compile.py                 # rk4, newmark, exact; 1, 8, 16, 32 components
                                                           # (about 3 min on 2 cores)
    python benchmarks/component_compile.py exact 64        # one integrator, other counts
"""

import subprocess
import sys
import tempfile

CASE = """
import os, sys, time
import hte_sweep
from hte_sweep.engine.forcing import sinusoids
n, integrator = int(sys.argv[1]), sys.argv[2]
sinusoids.MAX_COMPONENTS = max(n, sinusoids.MAX_COMPONENTS)
forcing = {"components": [{"ratio": k + 1, "amplitude": 1.0 / (k + 1)} for k in range(n)]}
def run(f):
    t0 = time.perf_counter()
    hte_sweep.simulate(models="iso10068_2012_model2", directions="z", frequency=f, amplitude=1.0,
                       tool_mass=1.0, duration=0.01, integrator=integrator, forcing=forcing)
    return time.perf_counter() - t0
first = run(10.0)
print(f"{first - run(11.0):.1f}")
"""


def compile_seconds(n: int, integrator: str) -> float:
    with tempfile.TemporaryDirectory() as cache:
        out = subprocess.run(
            [sys.executable, "-c", CASE, str(n), integrator],
            env={"HTE_SWEEP_CACHE_DIR": cache, "PATH": ""},
            capture_output=True,
            text=True,
            check=True,
        )
    return float(out.stdout.split()[-1])


def main(argv):
    integrators = [a for a in argv if not a.isdigit()] or ["rk4", "newmark", "exact"]
    counts = [int(a) for a in argv if a.isdigit()] or [1, 8, 16, 32]
    print("integrator  components  compile [s]")
    for integrator in integrators:
        for n in counts:
            print(f"{integrator:10}  {n:10}  {compile_seconds(n, integrator):11.1f}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
