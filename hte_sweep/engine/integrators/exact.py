"""Matrix-exponential discretisation, exact for a sinusoidal force at any dt.

Internal: not part of the public API (see :mod:`hte_sweep`).

With y = (u, u'), y' = A y + b F(t) and F a sum of sinusoids, the steady
state is y_p(t) = sum_k Im(Y_k e^{i phase_k(t)}), (i w_k I - A) Y_k = b a_k,
and the step is y(t + dt) = y_p(t + dt) + expm(A dt) (y(t) - y_p(t)): one
steady-state term per forcing component. Only the energy quadrature then
depends on dt.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from hte_sweep.engine.integrators.base import TimeStepping
from hte_sweep.engine.kernels.terms import accel


def system_matrix(kh, chat) -> np.ndarray:
    p = len(kh)
    return np.block([[np.zeros((p, p)), np.eye(p)], [-kh, -chat]])


@lru_cache(maxsize=4096)
def _transition(a_bytes: bytes, n: int, dt: float) -> np.ndarray:
    # Cases of a batch often share a system and dt; expm is the costly part of packing.
    import scipy.linalg  # here: every command imports the registry of integrators

    return scipy.linalg.expm(np.frombuffer(a_bytes).reshape(n, n) * dt)


class Exact(TimeStepping):
    name = "exact"
    order = 4
    summary = (
        "matrix-exponential discretisation: the state is exact at every step for the sinusoidal "
        "force, whatever dt; only the energy quadrature depends on dt"
    )
    # Only the fourth-order quadrature depends on dt: 2e-6 of the converged seed study at 64 steps.
    steps_per_period = 64
    # The state has no error at any dt; the energy quadrature's, fourth order, is at most 1.4 % at
    # 8 steps and 0.42 % at 10 (measured on the built-in models, 8-1000 Hz).
    min_steps_per_period = 10
    # Rounded up from one core of a 2.1 GHz Xeon (AVX-512): 9.7 / 15.1 ns per case-step for 2 / 3 points.
    ns_per_case_step_per_point = 7.0

    def param_rows(self, p, forcing):
        n = 2 * p
        rows = [f"P{i}_{j}" for i in range(n) for j in range(n)]
        for k in range(len(forcing.phase_names())):
            rows += [f"Yr{k}_{i}" for i in range(n)] + [f"Yi{k}_{i}" for i in range(n)]
        return rows

    def parameters(self, kh, chat, force_mass, force_point, components, dt):
        p = len(kh)
        a = system_matrix(kh, chat)
        phi = _transition(a.tobytes(), 2 * p, float(dt))
        rows = {f"P{i}_{j}": phi[i, j] for i in range(2 * p) for j in range(2 * p)}
        for k, (omega, amplitude) in enumerate(components):
            b = np.zeros(2 * p)
            b[p + force_point] = amplitude / force_mass
            y = np.linalg.solve(1j * omega * np.eye(2 * p) - a, b)
            rows |= {f"Yr{k}_{i}": y[i].real for i in range(2 * p)}
            rows |= {f"Yi{k}_{i}": y[i].imag for i in range(2 * p)}
        return rows

    def step_lines(self, p, fp, forcing):
        n = 2 * p
        phases = forcing.phase_names()

        def steady(k_state, node):
            terms = [f"Yr{k}_{k_state} * {ph[node]} + Yi{k}_{k_state} * {ph[node + 1]}" for k, ph in enumerate(phases)]
            return " + ".join(terms)

        lines = []
        y0 = [f"u0{i}" for i in range(p)] + [f"v0{i}" for i in range(p)]
        for m in range(n):  # deviation from the steady state at node n
            lines.append(f"z{m} = {y0[m]} - ({steady(m, 0)})")
        y1 = [f"u1{i}" for i in range(p)] + [f"v1{i}" for i in range(p)]
        for m in range(n):
            expr = steady(m, 2)
            for j in range(n):
                expr = f"fma(P{m}_{j}, z{j}, {expr})"
            lines.append(f"{y1[m]} = {expr}")
        return lines + accel("a1", "u1", "v1", "force1", p, fp)
