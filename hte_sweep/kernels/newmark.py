"""Newmark-beta, average acceleration by default (gamma = 1/2, beta = 1/4).

Implicit and, with these coefficients, unconditionally stable and free of
numerical damping; second order. Per case, the step matrix
S = (I + gamma dt M^-1 C + beta dt^2 M^-1 K)^-1 is formed once, so a step is
three matrix-vector products.
"""

import numpy as np

from .terms import accel, phase

GAMMA = 0.5
BETA = 0.25


def extra_rows(p: int) -> list[str]:
    return [f"S{i}_{j}" for i in range(p) for j in range(p)] + ["bh2", "gh", "b1h2", "g1h"]


def parameters(kh, chat, dt, force_gain, force_point, omega,
               gamma: float = GAMMA, beta: float = BETA) -> dict[str, float]:
    p = len(kh)
    s = np.linalg.inv(np.eye(p) + gamma * dt * chat + beta * dt**2 * kh)
    rows = {f"S{i}_{j}": s[i, j] for i in range(p) for j in range(p)}
    return rows | {"bh2": beta * dt**2, "gh": gamma * dt, "b1h2": (0.5 - beta) * dt**2, "g1h": (1 - gamma) * dt}


def advance(p: int, fp: int) -> list[str]:
    lines = phase()
    for i in range(p):
        lines += [f"us{i} = fma(b1h2, a0{i}, fma(h, v0{i}, u0{i}))", f"vs{i} = fma(g1h, a0{i}, v0{i})"]
    lines += accel("r", "us", "vs", "f1", p, fp)
    for i in range(p):
        expr = "0.0"
        for j in range(p):
            expr = f"fma(S{i}_{j}, r{j}, {expr})"
        lines.append(f"a1{i} = {expr}")
    for i in range(p):
        lines += [f"u1{i} = fma(bh2, a1{i}, us{i})", f"v1{i} = fma(gh, a1{i}, vs{i})"]
    return lines
