"""Cold numba compile of the seed study's kernels (2 and 3 points) in a fresh process and cache."""

import json
import os
import subprocess
import sys
import tempfile

import numpy as np

from hte_sweep.results.compute import compute
from hte_sweep.study.build import build

from .common import SEED, TIME_STEPPING, require_close

# Compiles the kernels of the seed study, then runs it for CHECK_DURATION with
# them; prints the compile time and the energies as JSON.
COMPILE_AND_RUN = """
import json, sys, time
from hte_sweep.results.compute import compile_kernels, compute
from hte_sweep.study.build import build
integrator, duration, seed = sys.argv[1], float(sys.argv[2]), json.loads(sys.argv[3])
study = build(**seed, duration=duration, integrator=integrator)
start = time.perf_counter()
compile_kernels(study)
seconds = time.perf_counter() - start
res = compute(study)
print(json.dumps({"seconds": seconds, "energy_point": res["energy_point"].tolist(),
                  "input_energy": res["input_energy"].tolist()}))
"""
CHECK_DURATION = 1.0  # s
# Over 1 s from rest the default steps agree with the exact discretisation at
# dt = 1e-5 s to 5e-7 (rk4), 3e-6 (newmark) and 2e-6 (exact), measured.
AGREEMENT_WITH_FINE_EXACT = 2e-5


class ColdCompile:
    params = TIME_STEPPING
    param_names = ["integrator"]
    unit = "s"
    timeout = 180

    def setup(self, integrator):
        # A cold compile happens once per fresh cache, so one run both measures it and checks
        # the kernels it produced; the figure is reported only if they are right.
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, HTE_SWEEP_CACHE_DIR=cache)
            out = subprocess.run(
                [sys.executable, "-c", COMPILE_AND_RUN, integrator, str(CHECK_DURATION), json.dumps(SEED)],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
        fresh = json.loads(out.stdout)
        reference = compute(build(**SEED, integrator="exact", duration=CHECK_DURATION, dt=1e-5))
        for key in ("energy_point", "input_energy"):
            require_close(
                f"freshly compiled {integrator} kernels, {key} vs exact at dt = 1e-5 s",
                np.array(fresh[key], dtype=float),
                reference[key],
                AGREEMENT_WITH_FINE_EXACT,
            )
        self.seconds = fresh["seconds"]

    def track_cold_compile_seconds(self, integrator):
        return self.seconds
