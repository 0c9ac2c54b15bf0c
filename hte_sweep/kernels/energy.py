"""The whole energy quadrature: the sums of every step in the kernels, and their end terms.

Internal: not part of the public API (see :mod:`hte_sweep`).

INE_i = int |M_ii a_i v_i| dt and ELA_i = int |K_ii u_i v_i| dt are the
total variations of M_ii v_i^2 / 2 and K_ii u_i^2 / 2 (docs/physics.md,
section 7.2): the kernel sums the variations of v_i^2 and u_i^2 (``tvv``,
``tvu``) and :func:`finish` scales them. Over a step where the power keeps
its sign the variation is the exact difference of the node values; a step
where it changes sign holds an extremum, taken from the cubic Hermite
interpolant. The input |F v_tool| (``inp``) uses the cubic Hermite rule
split at sign changes. The signed work and G_ij = int v_i v_j dt use the
trapezoid rule, whose Hermite end terms telescope and are added once, by
:func:`finish`. All are fourth order.
"""

from __future__ import annotations

import numpy as np


def pairs(p: int):
    return [(i, j) for i in range(p) for j in range(i, p)]


def step_constants(dt: float) -> dict[str, float]:
    """Constants the lines of :func:`step_lines` read."""
    return {"h": dt, "h2": 0.5 * dt, "hh": 2.0 * dt}


def sum_rows(p: int) -> list[str]:
    """Rows of the energy sums in a tile."""
    rows = [f"G{i}_{j}" for i, j in pairs(p)]
    rows += [f"tvv{i}" for i in range(p)] + [f"tvu{i}" for i in range(p)]
    return rows + ["inp", "work"]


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


def step_lines(p: int, fp: int) -> list[str]:
    """Energy sums over the step from the nodes n (u0, v0, a0) and n + 1 (u1, v1, a1)."""
    lines = [f"pin0 = force0 * v0{fp}", f"pin1 = force1 * v1{fp}", "work += h2 * (pin0 + pin1)"]
    parts = [_abs_terms("inp", "pin0", f"h * fma(dforce0, v0{fp}, force0 * a0{fp})",
                        "pin1", f"h * fma(dforce1, v1{fp}, force1 * a1{fp})")]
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


def finish(state: dict[str, np.ndarray], systems, force: np.ndarray, dforce: np.ndarray,
           dt: float, start_force: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Energies per lane from the final state rows (``state[row]``, one value per lane), the
    systems of the lanes, F and dF/dt at the final node and F at the start (a run from
    rest); adds the Hermite end terms."""
    p = systems[0].n_points
    n_lanes = len(systems)
    u = np.stack([state[f"u{i}"] for i in range(p)])
    v = np.stack([state[f"v{i}"] for i in range(p)])
    a = np.stack([state[f"a{i}"] for i in range(p)])
    gram = np.empty((p, p, n_lanes))
    for i, j in pairs(p):
        # Hermite end terms of the telescoped sum; they vanish at t = 0 (rest, F = 0).
        g = state[f"G{i}_{j}"] - dt**2 / 12 * (a[i] * v[j] + v[i] * a[j])
        gram[i, j] = gram[j, i] = g
    out = {k: np.empty(n_lanes) for k in ("input_energy", "work", "dissipated", "stored_energy")}
    energy_point = np.empty((n_lanes, 3, p))
    for lane, s in enumerate(systems):
        fp = s.force_point
        c, k, m = s.damping, s.stiffness, s.mass
        gl = gram[:, :, lane]
        energy_point[lane, 0] = 0.5 * m * [state[f"tvv{i}"][lane] for i in range(p)]
        energy_point[lane, 1] = np.diag(c) * np.diag(gl)
        energy_point[lane, 2] = 0.5 * np.diag(k) * [state[f"tvu{i}"][lane] for i in range(p)]
        out["dissipated"][lane] = np.sum(c * gl)
        out["work"][lane] = state["work"][lane] - dt**2 / 12 * (dforce[lane] * v[fp, lane] + force[lane] * a[fp, lane])
        if start_force is not None and start_force[lane] != 0:
            # The start term of the work's Hermite correction: F(0) a(0), with a(0) = F(0) / M at rest.
            out["work"][lane] += dt**2 / 12 * start_force[lane] ** 2 / s.mass[fp]
        out["input_energy"][lane] = state["inp"][lane]
        ul, vl = u[:, lane], v[:, lane]
        out["stored_energy"][lane] = 0.5 * (m @ vl**2) + 0.5 * ul @ k @ ul
    out["energy_point"] = energy_point
    return out
