"""The system's part of a kernel: its rows, their values for a case, and M^-1 (F - C v - K u).

Internal: not part of the public API (see :mod:`hte_sweep`).

Names follow :mod:`.codegen`'s conventions: ``u0{i}, v0{i}, a0{i}`` at node
n, ``u1{i}, v1{i}, a1{i}`` at node n + 1. The rows are ``nK{i}_{j}`` =
-(M^-1 K)_ij, ``nC{i}_{j}`` = -(M^-1 C)_ij and ``gf`` = 1 / M at the force point.
"""

from __future__ import annotations

import numpy as np


def system_rows(p: int) -> list[str]:
    rows = [f"nK{i}_{j}" for i in range(p) for j in range(p)]
    return rows + [f"nC{i}_{j}" for i in range(p) for j in range(p)] + ["gf"]


def normalised(system) -> tuple[np.ndarray, np.ndarray]:
    """(M^-1 K, M^-1 C) of ``system``."""
    m = system.mass
    return system.stiffness / m[:, None], system.damping / m[:, None]


def system_parameters(kh: np.ndarray, chat: np.ndarray, mass: np.ndarray, fp: int) -> dict[str, float]:
    p = len(kh)
    rows = {f"nK{i}_{j}": -kh[i, j] for i in range(p) for j in range(p)}
    rows |= {f"nC{i}_{j}": -chat[i, j] for i in range(p) for j in range(p)}
    return rows | {"gf": 1.0 / mass[fp]}


def node_rows(p: int) -> list[tuple[str, str, str]]:
    """The mechanical state: (row, name at node n, name at node n + 1) of u, v, a of every point."""
    return [(f"{q}{i}", f"{q}0{i}", f"{q}1{i}") for q in "uva" for i in range(p)]


def accel(out: str, u: str, v: str, force: str, p: int, fp: int) -> list[str]:
    """``out = M^-1 (F e_fp - C v - K u)`` as chains of fused multiply-adds."""
    lines = []
    for i in range(p):
        expr = f"gf * {force}" if i == fp else "0.0"
        for j in range(p):
            expr = f"fma(nK{i}_{j}, {u}{j}, {expr})"
        for j in range(p):
            expr = f"fma(nC{i}_{j}, {v}{j}, {expr})"
        lines.append(f"{out}{i} = {expr}")
    return lines
