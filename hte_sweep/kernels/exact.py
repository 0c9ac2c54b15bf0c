"""Matrix-exponential discretisation, exact for the sinusoidal force at any dt.

With y = (u, u'), y' = A y + b F0 sin(w t) and the steady state
y_p(t) = Im(Y e^{iwt}), (iw I - A) Y = b F0, the step is
y(t + dt) = y_p(t + dt) + expm(A dt) (y(t) - y_p(t)). Only the energy
quadrature then depends on dt.
"""

from functools import lru_cache

import numpy as np
import scipy.linalg

from .terms import accel, phase


def extra_rows(p: int) -> list[str]:
    n = 2 * p
    return [f"P{i}_{j}" for i in range(n) for j in range(n)] + [f"Yr{i}" for i in range(n)] + [f"Yi{i}" for i in range(n)]


def system_matrix(kh, chat) -> np.ndarray:
    p = len(kh)
    return np.block([[np.zeros((p, p)), np.eye(p)], [-kh, -chat]])


@lru_cache(maxsize=4096)
def _transition(a_bytes: bytes, n: int, dt: float) -> np.ndarray:
    # Cases of a batch often share a system and dt; expm is the costly part of packing.
    return scipy.linalg.expm(np.frombuffer(a_bytes).reshape(n, n) * dt)


def parameters(kh, chat, dt, force_gain, force_point, omega) -> dict[str, float]:
    p = len(kh)
    a = system_matrix(kh, chat)
    phi = _transition(a.tobytes(), 2 * p, float(dt))
    b = np.zeros(2 * p)
    b[p + force_point] = force_gain
    y = np.linalg.solve(1j * omega * np.eye(2 * p) - a, b)
    rows = {f"P{i}_{j}": phi[i, j] for i in range(2 * p) for j in range(2 * p)}
    rows |= {f"Yr{i}": y[i].real for i in range(2 * p)}
    return rows | {f"Yi{i}": y[i].imag for i in range(2 * p)}


def advance(p: int, fp: int) -> list[str]:
    n = 2 * p
    lines = phase()
    y0 = [f"u0{i}" for i in range(p)] + [f"v0{i}" for i in range(p)]
    for k in range(n):  # deviation from the steady state at node n
        lines.append(f"z{k} = {y0[k]} - (Yr{k} * s0 + Yi{k} * c0)")
    y1 = [f"u1{i}" for i in range(p)] + [f"v1{i}" for i in range(p)]
    for k in range(n):
        expr = f"Yr{k} * s1 + Yi{k} * c1"
        for m in range(n):
            expr = f"fma(P{k}_{m}, z{m}, {expr})"
        lines.append(f"{y1[k]} = {expr}")
    return lines + accel("a1", "u1", "v1", "f1", p, fp)
