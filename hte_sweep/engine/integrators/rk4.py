"""Classical fixed-step fourth-order Runge-Kutta on u'' = M^-1 (F - C u' - K u).

Internal: not part of the public API (see :mod:`hte_sweep`).

Explicit, so stable only for |lambda| dt inside RK4's region. The
acceleration at the end of a step is the first stage of the next one, so a
step costs four evaluations.
"""

from __future__ import annotations

import math

import numpy as np

from hte_sweep.engine.integrators.base import TimeStepping
from hte_sweep.engine.kernels.terms import accel

# Largest |lambda| dt at dt="auto" (RK4's real-axis limit is 2.785). Measured on
# the seed study (300 s): 64 steps per period are within 3e-5 of the converged
# energies but leave an energy-balance residual of 4e-6, falling as dt^4;
# 128 steps and |lambda| dt <= 0.5 bring it to 3e-7.
AUTO_LAMBDA_DT = 0.5


def amplification(z: np.ndarray) -> np.ndarray:
    """RK4's stability polynomial R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24."""
    return 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24


class RK4(TimeStepping):
    name = "rk4"
    order = 4
    summary = "classical fixed-step Runge-Kutta, explicit"
    steps_per_period = 128
    # Its period error, (w dt)^4 / 120, is 1.3e-3 at 10 steps; the energy quadrature's error, fourth
    # order as well, is as large (see Exact). Measured worst on the built-in models, 8-1000 Hz, where
    # stable: 0.89 % at 8 steps, 0.40 % at 10.
    min_steps_per_period = 10
    # Rounded up from one core of a 2.1 GHz Xeon (AVX-512): 11.6 / 15.3 ns per case-step for 2 / 3 points.
    ns_per_case_step_per_point = 7.0

    def max_stable_dt(self, eigenvalues):
        """Largest dt with |R(lambda dt)| <= 1 for every eigenvalue."""
        lam = eigenvalues[np.abs(eigenvalues) > 1e-12 * max(np.abs(eigenvalues).max(), 1.0)]
        if lam.size == 0:
            return math.inf
        if np.any(lam.real > 0):
            return 0.0
        lo, hi = 0.0, 3.0 / np.abs(lam).max()
        # |R| <= 1 on an interval starting at 0 along each ray in the left half plane.
        while np.all(np.abs(amplification(hi * lam)) <= 1 + 1e-12):
            hi *= 2
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if np.all(np.abs(amplification(mid * lam)) <= 1 + 1e-12):
                lo = mid
            else:
                hi = mid
        return lo

    def auto_dt(self, eigenvalues, highest_frequency):
        return np.minimum(super().auto_dt(eigenvalues, highest_frequency), AUTO_LAMBDA_DT / np.abs(eigenvalues).max())

    def step_constants(self, dt):
        return {"h": dt, "h2": 0.5 * dt, "h6": dt / 6.0}

    def step_lines(self, p, fp, forcing):
        lines = []
        for i in range(p):
            lines += [f"ub{i} = fma(h2, v0{i}, u0{i})", f"vb{i} = fma(h2, a0{i}, v0{i})"]
        lines += accel("kb", "ub", "vb", "forcem", p, fp)
        for i in range(p):
            lines += [f"uc{i} = fma(h2, vb{i}, u0{i})", f"vc{i} = fma(h2, kb{i}, v0{i})"]
        lines += accel("kc", "uc", "vc", "forcem", p, fp)
        for i in range(p):
            lines += [f"ud{i} = fma(h, vc{i}, u0{i})", f"vd{i} = fma(h, kc{i}, v0{i})"]
        lines += accel("kd", "ud", "vd", "force1", p, fp)
        for i in range(p):
            lines += [
                f"u1{i} = fma(h6, v0{i} + 2.0 * (vb{i} + vc{i}) + vd{i}, u0{i})",
                f"v1{i} = fma(h6, a0{i} + 2.0 * (kb{i} + kc{i}) + kd{i}, v0{i})",
            ]
        return lines + accel("a1", "u1", "v1", "force1", p, fp)
