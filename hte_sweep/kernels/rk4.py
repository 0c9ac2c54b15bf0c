"""Classical fixed-step fourth-order Runge-Kutta on u'' = M^-1 (F - C u' - K u).

Explicit, so stable only for |lambda| dt inside RK4's region (see
:mod:`hte_sweep.stepping`). The acceleration at the end of a step is the
first stage of the next one, so a step costs four evaluations.
"""

from .terms import accel, phase


def extra_rows(p: int) -> list[str]:
    return []


def parameters(kh, chat, dt, force_gain, force_point, omega) -> dict[str, float]:
    return {}


def advance(p: int, fp: int) -> list[str]:
    lines = phase() + ["fm = f0 * sm"]
    for i in range(p):
        lines += [f"ub{i} = fma(h2, v0{i}, u0{i})", f"vb{i} = fma(h2, a0{i}, v0{i})"]
    lines += accel("kb", "ub", "vb", "fm", p, fp)
    for i in range(p):
        lines += [f"uc{i} = fma(h2, vb{i}, u0{i})", f"vc{i} = fma(h2, kb{i}, v0{i})"]
    lines += accel("kc", "uc", "vc", "fm", p, fp)
    for i in range(p):
        lines += [f"ud{i} = fma(h, vc{i}, u0{i})", f"vd{i} = fma(h, kc{i}, v0{i})"]
    lines += accel("kd", "ud", "vd", "f1", p, fp)
    for i in range(p):
        lines += [
            f"u1{i} = fma(h6, v0{i} + 2.0 * (vb{i} + vc{i}) + vd{i}, u0{i})",
            f"v1{i} = fma(h6, a0{i} + 2.0 * (kb{i} + kc{i}) + kd{i}, v0{i})",
        ]
    return lines + accel("a1", "u1", "v1", "f1", p, fp)
