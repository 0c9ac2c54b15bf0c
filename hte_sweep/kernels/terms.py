"""Source-line builders shared by the integrators and the energy sums.

Each returns lines of straight-line Python for one lane of a kernel body;
names follow the kernel's conventions: ``u0{i}, v0{i}, a0{i}`` at node n,
``u1{i}, v1{i}, a1{i}`` at node n + 1, parameter rows by their row names.
"""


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


def rotate(s_out, c_out, s, c) -> list[str]:
    return [f"{s_out} = {s} * ch + {c} * sh", f"{c_out} = {c} * ch - {s} * sh"]


def phase() -> list[str]:
    """sin/cos(w t) at the middle and the end of the step, by two half-step rotations."""
    return rotate("sm", "cm", "s0", "c0") + rotate("s1", "c1", "sm", "cm") + ["f1 = f0 * s1"]
