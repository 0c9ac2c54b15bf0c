"""Matrix-exponential discretisation, exact for a sinusoidal force at any dt.

Internal: not part of the public API (see :mod:`hte_sweep`).

With y = (u, u'), y' = A y + b F(t) and F a sum of sinusoids, the steady
state is y_p(t) = sum_k Im(Y_k e^{i phase_k(t)}), (i w_k I - A) Y_k = b a_k,
and the step is y(t + dt) = y_p(t + dt) + expm(A dt) (y(t) - y_p(t)): one
steady-state term per forcing component. Only the energy quadrature then
depends on dt.

A sampled force (random, recorded) has no phases: over a step the force is
taken as the cubic through F and dF/dt at both nodes, and the step is
y(t + dt) = expm(A dt) y(t) + W0 F0 + W1 dt F0' + W2 F1 + W3 dt F1', exact
for that cubic (the W from one exponential of an augmented matrix). Its
error is then the cubic's, fourth order in dt.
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


@lru_cache(maxsize=4096)
def _hold(a_bytes: bytes, n: int, force_row: int, dt: float) -> np.ndarray:
    """(4, n): W_b = int_0^dt e^{A (dt - tau)} e_row phi_b(tau / dt) dtau for the cubic Hermite basis
    phi_b of a force given by F and dt dF/dt at both ends of the step (F0, dt F0', F1, dt F1'), from
    one exponential of an augmented matrix: its top-right block holds the integrals against tau^j / j!."""
    import scipy.linalg

    aug = np.zeros((n + 4, n + 4))
    aug[:n, :n] = np.frombuffer(a_bytes).reshape(n, n)
    aug[force_row, n] = 1.0
    aug[n : n + 3, n + 1 : n + 4] = np.eye(3)
    block = scipy.linalg.expm(aug * dt)[:n, n:]  # columns: int e^{A(dt - tau)} e_row tau^j / j!
    g = block.T * np.array([1.0, 1.0 / dt, 2.0 / dt**2, 6.0 / dt**3])[:, None]  # against s^j, s = tau / dt
    return np.stack([g[0] - 3 * g[2] + 2 * g[3], g[1] - 2 * g[2] + g[3], 3 * g[2] - 2 * g[3], g[3] - g[2]])


HOLD = ("force0", "h * dforce0", "force1", "h * dforce1")  # what the rows W0..W3 multiply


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
        if forcing.sampled:
            rows += [f"W{b}_{i}" for b in range(len(HOLD)) for i in range(n)]
        for k in range(len(forcing.phase_names())):
            rows += [f"Yr{k}_{i}" for i in range(n)] + [f"Yi{k}_{i}" for i in range(n)]
        return rows

    def parameters(self, kh, chat, force_mass, force_point, components, dt):
        p = len(kh)
        a = system_matrix(kh, chat)
        phi = _transition(a.tobytes(), 2 * p, float(dt))
        rows = {f"P{i}_{j}": phi[i, j] for i in range(2 * p) for j in range(2 * p)}
        if not components:  # a sampled force: exact for the cubic through F and dF/dt at both nodes
            w = _hold(a.tobytes(), 2 * p, p + force_point, float(dt)) / force_mass
            rows |= {f"W{b}_{i}": w[b, i] for b in range(len(HOLD)) for i in range(2 * p)}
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
            return " + ".join(terms) or "0.0"

        lines = []
        y0 = [f"u0{i}" for i in range(p)] + [f"v0{i}" for i in range(p)]
        for m in range(n):  # deviation from the steady state at node n
            lines.append(f"z{m} = {y0[m]} - ({steady(m, 0)})")
        y1 = [f"u1{i}" for i in range(p)] + [f"v1{i}" for i in range(p)]
        for m in range(n):
            expr = steady(m, 2)
            if forcing.sampled:
                expr = " + ".join(f"W{b}_{m} * ({term})" for b, term in enumerate(HOLD))
            for j in range(n):
                expr = f"fma(P{m}_{j}, z{j}, {expr})"
            lines.append(f"{y1[m]} = {expr}")
        return lines + accel("a1", "u1", "v1", "force1", p, fp)
