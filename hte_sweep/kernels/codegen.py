"""Generate the batch kernels: one flat numba loop per integrator and point count.

A kernel advances every case (lane) of a batch by whole steps. Lanes come
in tiles of ``TILE``; a tile is a block of rows (the case parameters, then
the state and energy sums), each row ``TILE`` contiguous lanes, and tiles
follow each other in one flat float64 buffer. The loop body is written out
as straight-line scalar code for the given point count, with every row at
a constant offset: LLVM then sees that no two rows overlap, keeps a lane's
numbers in registers and vectorises across the lanes of a tile with no
scalar remainder. Trajectories never leave the kernel.

Every kernel has the signature ``kernel(buf, n_tiles, dt, n_start, n_steps)``:
steps ``n_start .. n_start + n_steps - 1`` of size ``dt``.

The integrator-specific part (``ADVANCE``) maps the state at node n
(u0, v0, a0 and the phase s0, c0 of sin/cos(w t)) to u1, v1, a1 at node
n + 1; the shared part (``_energy``) accumulates the energy integrals over
the step. Kernels are specialised on the point count and the point the
force acts on.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from functools import lru_cache
from pathlib import Path

RESYNC = 1024  # steps between exact re-evaluations of sin/cos(w t)
TILE = 8  # lanes per tile: one 512-bit vector; a tile stays in L1 through all steps


def pairs(p: int):
    return [(i, j) for i in range(p) for j in range(i, p)]


def param_rows(integrator: str, p: int) -> list[str]:
    """Row names of a tile's parameters: per-lane constants of a case (see lanes.pack)."""
    rows = [f"nK{i}_{j}" for i in range(p) for j in range(p)]
    rows += [f"nC{i}_{j}" for i in range(p) for j in range(p)]
    rows += ["gf", "f0", "om", "fr", "ch", "sh"]
    if integrator == "newmark":
        rows += [f"S{i}_{j}" for i in range(p) for j in range(p)]
        rows += ["bh2", "gh", "b1h2", "g1h"]
    elif integrator == "exact":
        n = 2 * p
        rows += [f"P{i}_{j}" for i in range(n) for j in range(n)]
        rows += [f"Yr{i}" for i in range(n)] + [f"Yi{i}" for i in range(n)]
    return rows


def state_rows(p: int) -> list[str]:
    """Row names of a tile's state at the current node and its energy sums."""
    rows = [f"{q}{i}" for q in "uva" for i in range(p)] + ["s", "c"]
    rows += [f"G{i}_{j}" for i, j in pairs(p)]
    rows += [f"tvv{i}" for i in range(p)] + [f"tvu{i}" for i in range(p)]
    rows += ["inp", "work"]
    return rows


def _accel(out: str, u: str, v: str, force: str, p: int, fp: int) -> list[str]:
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


def _rotate(s_out, c_out, s, c) -> list[str]:
    return [f"{s_out} = {s} * ch + {c} * sh", f"{c_out} = {c} * ch - {s} * sh"]


def _phase() -> list[str]:
    """sin/cos(w t) at the middle and the end of the step, by two half-step rotations."""
    return _rotate("sm", "cm", "s0", "c0") + _rotate("s1", "c1", "sm", "cm") + ["f1 = f0 * s1"]


def _advance_rk4(p: int, fp: int) -> list[str]:
    lines = _phase() + ["fm = f0 * sm"]
    for i in range(p):
        lines += [f"ub{i} = fma(h2, v0{i}, u0{i})", f"vb{i} = fma(h2, a0{i}, v0{i})"]
    lines += _accel("kb", "ub", "vb", "fm", p, fp)
    for i in range(p):
        lines += [f"uc{i} = fma(h2, vb{i}, u0{i})", f"vc{i} = fma(h2, kb{i}, v0{i})"]
    lines += _accel("kc", "uc", "vc", "fm", p, fp)
    for i in range(p):
        lines += [f"ud{i} = fma(h, vc{i}, u0{i})", f"vd{i} = fma(h, kc{i}, v0{i})"]
    lines += _accel("kd", "ud", "vd", "f1", p, fp)
    for i in range(p):
        lines += [
            f"u1{i} = fma(h6, v0{i} + 2.0 * (vb{i} + vc{i}) + vd{i}, u0{i})",
            f"v1{i} = fma(h6, a0{i} + 2.0 * (kb{i} + kc{i}) + kd{i}, v0{i})",
        ]
    return lines + _accel("a1", "u1", "v1", "f1", p, fp)


def _advance_newmark(p: int, fp: int) -> list[str]:
    lines = _phase()
    for i in range(p):
        lines += [f"us{i} = fma(b1h2, a0{i}, fma(h, v0{i}, u0{i}))", f"vs{i} = fma(g1h, a0{i}, v0{i})"]
    lines += _accel("r", "us", "vs", "f1", p, fp)
    for i in range(p):
        expr = "0.0"
        for j in range(p):
            expr = f"fma(S{i}_{j}, r{j}, {expr})"
        lines.append(f"a1{i} = {expr}")
    for i in range(p):
        lines += [f"u1{i} = fma(bh2, a1{i}, us{i})", f"v1{i} = fma(gh, a1{i}, vs{i})"]
    return lines


def _advance_exact(p: int, fp: int) -> list[str]:
    n = 2 * p
    lines = _phase()
    y0 = [f"u0{i}" for i in range(p)] + [f"v0{i}" for i in range(p)]
    for k in range(n):  # deviation from the steady state at node n
        lines.append(f"z{k} = {y0[k]} - (Yr{k} * s0 + Yi{k} * c0)")
    y1 = [f"u1{i}" for i in range(p)] + [f"v1{i}" for i in range(p)]
    for k in range(n):
        expr = f"Yr{k} * s1 + Yi{k} * c1"
        for m in range(n):
            expr = f"fma(P{k}_{m}, z{m}, {expr})"
        lines.append(f"{y1[k]} = {expr}")
    return lines + _accel("a1", "u1", "v1", "f1", p, fp)


ADVANCE = {"rk4": _advance_rk4, "newmark": _advance_newmark, "exact": _advance_exact}


def _variation_terms(t: str, f0: str, f1: str, d0: str, d1: str) -> tuple[list[str], list[str]]:
    """Total variation over the step of f, given f and h df/dt at both nodes.

    Where df/dt keeps its sign this is |f1 - f0|, exactly. Where it changes
    sign, f has an extremum inside the step: its value is taken from the
    cubic Hermite interpolant at the chord root of df/dt (an error in that
    root enters the extremum only to second order).
    """
    before = [
        f"x_{t} = {d0} * {d1} < 0.0",
        f"den_{t} = ({d0} - {d1}) if x_{t} else 1.0",
    ]
    after = [
        f"df_{t} = {f1} - {f0}",
        f"r_{t} = {d0} * inv_{t}",
        f"c3_{t} = fma(-2.0, df_{t}, {d0} + {d1})",
        f"c2_{t} = fma(3.0, df_{t}, -(2.0 * {d0} + {d1}))",
        f"fx_{t} = fma(r_{t}, fma(r_{t}, fma(r_{t}, c3_{t}, c2_{t}), {d0}), {f0})",
        f"{t} += (abs(fx_{t} - {f0}) + abs({f1} - fx_{t})) if x_{t} else abs(df_{t})",
    ]
    return before, after


def _abs_terms(t: str, p0: str, d0: str, p1: str, d1: str) -> tuple[list[str], list[str]]:
    """Integral over the step of |q|, q the cubic Hermite interpolant of p (h dp/dt = d).

    Where p changes sign the cubic is split at the chord's root (whose error
    enters the area only to second order) and the pieces are added.
    """
    before = [
        f"x_{t} = {p0} * {p1} < 0.0",
        f"den_{t} = ({p0} - {p1}) if x_{t} else 1.0",
    ]
    after = [
        f"q_{t} = 0.5 * ({p0} + {p1}) + ({d0} - {d1}) * (1.0 / 12.0)",
        f"c2_{t} = 3.0 * ({p1} - {p0}) - 2.0 * {d0} - {d1}",
        f"c3_{t} = 2.0 * ({p0} - {p1}) + {d0} + {d1}",
        f"r_{t} = {p0} * inv_{t}",
        f"A_{t} = r_{t} * fma(r_{t}, fma(r_{t}, fma(r_{t}, 0.25 * c3_{t}, c2_{t} * (1.0 / 3.0)), 0.5 * {d0}), {p0})",
        f"{t} += h * (abs(2.0 * A_{t} - q_{t}) if x_{t} else abs(q_{t}))",
    ]
    return before, after


def _reciprocals(names: list[str]) -> list[str]:
    """``inv_<n> = 1 / den_<n>`` for all names with one division (prefix products)."""
    lines = [f"pre_0 = den_{names[0]}"]
    for k in range(1, len(names)):
        lines.append(f"pre_{k} = pre_{k - 1} * den_{names[k]}")
    lines.append(f"rest = 1.0 / pre_{len(names) - 1}")
    for k in range(len(names) - 1, 0, -1):
        lines += [f"inv_{names[k]} = rest * pre_{k - 1}", f"rest = rest * den_{names[k]}"]
    lines.append(f"inv_{names[0]} = rest")
    return lines


def _energy(p: int, fp: int) -> list[str]:
    """Energy sums over the step from the nodes n (u0, v0, a0) and n + 1 (u1, v1, a1).

    INE_i = int |M_ii a_i v_i| dt and ELA_i = int |K_ii u_i v_i| dt are the
    total variations of M_ii v_i^2 / 2 and K_ii u_i^2 / 2: the kernel sums the
    variations of v_i^2 and u_i^2 and the summary scales them. The input
    |F v_tool| uses the Hermite rule with a split at sign changes; the signed
    work and the velocity products G_ij = int v_i v_j dt use the trapezoid
    rule, whose Hermite end terms telescope and are added in the summary.
    """
    lines = ["f0n = f0 * s0", "df0n = f0 * om * c0", "df1 = f0 * om * c1"]
    lines += [f"pin0 = f0n * v0{fp}", f"pin1 = f1 * v1{fp}", "work += h2 * (pin0 + pin1)"]
    parts = [_abs_terms("inp", "pin0", f"h * fma(df0n, v0{fp}, f0n * a0{fp})",
                        "pin1", f"h * fma(df1, v1{fp}, f1 * a1{fp})")]
    names = ["inp"]
    for i in range(p):
        lines += [
            f"vv0_{i} = v0{i} * v0{i}", f"vv1_{i} = v1{i} * v1{i}",
            f"uu0_{i} = u0{i} * u0{i}", f"uu1_{i} = u1{i} * u1{i}",
        ]
        # h d(v^2)/dt = 2 h v a and h d(u^2)/dt = 2 h u v
        parts.append(_variation_terms(f"tvv{i}", f"vv0_{i}", f"vv1_{i}",
                                      f"hh * (v0{i} * a0{i})", f"hh * (v1{i} * a1{i})"))
        parts.append(_variation_terms(f"tvu{i}", f"uu0_{i}", f"uu1_{i}",
                                      f"hh * (u0{i} * v0{i})", f"hh * (u1{i} * v1{i})"))
        names += [f"tvv{i}", f"tvu{i}"]
    lines += [line for before, _ in parts for line in before]
    lines += _reciprocals(names)
    lines += [line for _, after in parts for line in after]
    for i, j in pairs(p):
        lines.append(f"G{i}_{j} += h2 * fma(v0{i}, v0{j}, v1{i} * v1{j})")
    return lines


def rows(integrator: str, p: int) -> dict[str, int]:
    """Row index within a tile: parameter rows first, then state rows."""
    names = param_rows(integrator, p) + state_rows(p)
    return {name: k for k, name in enumerate(names)}


def source(integrator: str, p: int, fp: int) -> str:
    """Python source of the kernel for ``integrator``, ``p`` points, the force on point ``fp`` (0-based)."""
    row = rows(integrator, p)
    n_par = len(param_rows(integrator, p))
    at = {name: f"buf[o + {k * TILE} + b]" for name, k in row.items()}
    state_at_node = {f"{q}{i}": f"{q}0{i}" for q in "uva" for i in range(p)} | {"s": "s0", "c": "c0"}
    new_node = {f"{q}{i}": f"{q}1{i}" for q in "uva" for i in range(p)} | {"s": "s1", "c": "c1"}
    names = list(row)
    load = [f"{state_at_node.get(n, n)} = {at[n]}" for n in names]
    store = [f"{at[n]} = {new_node.get(n, n)}" for n in names[n_par:]]
    body = load + ADVANCE[integrator](p, fp) + _energy(p, fp) + store
    ind = " " * 16
    tile_size = len(row) * TILE
    s_at, c_at, fr_at = row["s"] * TILE, row["c"] * TILE, row["fr"] * TILE
    return f'''"""Generated by hte_sweep.kernels.codegen: {integrator}, {p} points, force on point {fp + 1}. Do not edit."""
import math
from numba import njit
from hte_sweep.kernels.intrinsics import fma, prefer_wide_vectors


@njit("void(float64[::1], int64, float64, int64, int64)", nogil=True, cache=True, boundscheck=False,
      error_model="numpy")
def kernel(buf, n_tiles, dt, n_start, n_steps):
    prefer_wide_vectors()
    h = dt
    h2 = 0.5 * dt
    h6 = dt / 6.0
    hh = 2.0 * dt
    for t in range(n_tiles):
        o = t * {tile_size}
        for n in range(n_start, n_start + n_steps):
            if n % {RESYNC} == 0:
                for b in range({TILE}):
                    cycles = buf[o + {fr_at} + b] * dt * n
                    theta = 2.0 * math.pi * (cycles - math.floor(cycles))
                    buf[o + {s_at} + b] = math.sin(theta)
                    buf[o + {c_at} + b] = math.cos(theta)
            for b in range({TILE}):
{chr(10).join(ind + line for line in body)}
'''


def _cache_dir() -> Path:
    root = os.environ.get("HTE_SWEEP_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "hte-sweep"
    )
    path = Path(root) / "kernels"
    path.mkdir(parents=True, exist_ok=True)
    return path


@lru_cache(maxsize=None)
def kernel(integrator: str, p: int, fp: int | None = None):
    """The compiled kernel for ``integrator``, ``p`` points, force on ``fp`` (numba-cached on disk).

    ``fp`` defaults to the last point, where the tool sits in the built-in models.
    """
    fp = p - 1 if fp is None else fp
    text = source(integrator, p, fp)
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    name = f"hte_kernel_{integrator}_p{p}_f{fp}_{digest}"
    path = _cache_dir() / f"{name}.py"
    if not path.exists() or path.read_text() != text:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)  # atomic: concurrent workers never see half a file
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module.kernel
