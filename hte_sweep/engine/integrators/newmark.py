"""Newmark-beta, average acceleration (gamma = 1/2, beta = 1/4).

Internal: not part of the public API (see :mod:`hte_sweep`).

Implicit and, with these coefficients, unconditionally stable and free of
numerical damping; second order. Per case, the step matrix
S = (I + gamma dt M^-1 C + beta dt^2 M^-1 K)^-1 is formed once, so a step is
three matrix-vector products.
"""

from __future__ import annotations

import numpy as np

from hte_sweep.engine.integrators.base import TimeStepping
from hte_sweep.engine.kernels.terms import accel


class Newmark(TimeStepping):
    name = "newmark"
    order = 2
    summary = "Newmark-beta, average acceleration (gamma = 1/2, beta = 1/4), implicit, unconditionally stable"
    gamma = 0.5
    beta = 0.25
    # Second order: within 3e-6 of the converged seed-study energies at 2048 steps per period.
    steps_per_period = 2048
    # Its period error, (w dt)^2 / 12 to leading order, puts the energies off by about 4 times that
    # (2 as they go with the amplitude squared, the rest from the slope of the response in frequency;
    # 3-3.8 measured on the built-in models, 8-1000 Hz): within 1 % needs w dt <= 0.17, 36.3 steps.
    # Measured worst: 1.2 % at 32 steps, 0.79 % at 40, 15-19 % at 8.
    min_steps_per_period = 40
    # Rounded up from one core of a 2.1 GHz Xeon (AVX-512): 10.6 / 12.4 ns per case-step for 2 / 3 points.
    ns_per_case_step_per_point = 6.0

    def step_constants(self, dt):
        return {
            "h": dt,
            "bh2": self.beta * dt**2,
            "gh": self.gamma * dt,
            "b1h2": (0.5 - self.beta) * dt**2,
            "g1h": (1 - self.gamma) * dt,
        }

    def param_rows(self, p, forcing):
        return [f"S{i}_{j}" for i in range(p) for j in range(p)]

    def parameters(self, kh, chat, force_mass, force_point, components, dt):
        p = len(kh)
        s = np.linalg.inv(np.eye(p) + self.gamma * dt * chat + self.beta * dt**2 * kh)
        return {f"S{i}_{j}": s[i, j] for i in range(p) for j in range(p)}

    def step_lines(self, p, fp, forcing):
        lines = []
        for i in range(p):
            lines += [f"us{i} = fma(b1h2, a0{i}, fma(h, v0{i}, u0{i}))", f"vs{i} = fma(g1h, a0{i}, v0{i})"]
        lines += accel("r", "us", "vs", "force1", p, fp)
        for i in range(p):
            expr = "0.0"
            for j in range(p):
                expr = f"fma(S{i}_{j}, r{j}, {expr})"
            lines.append(f"a1{i} = {expr}")
        for i in range(p):
            lines += [f"u1{i} = fma(bh2, a1{i}, us{i})", f"v1{i} = fma(gh, a1{i}, vs{i})"]
        return lines
