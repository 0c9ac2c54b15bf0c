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
    parts = [
        _abs_terms(
            "inp",
            "pin0",
            f"h * fma(dforce0, v0{fp}, force0 * a0{fp})",
            "pin1",
            f"h * fma(dforce1, v1{fp}, force1 * a1{fp})",
        )
    ]
    names = ["inp"]
    for i in range(p):
        lines += [
            f"vv0_{i} = v0{i} * v0{i}",
            f"vv1_{i} = v1{i} * v1{i}",
            f"uu0_{i} = u0{i} * u0{i}",
            f"uu1_{i} = u1{i} * u1{i}",
        ]
        # h d(v^2)/dt = 2 h v a and h d(u^2)/dt = 2 h u v
        parts.append(
            _variation_terms(f"tvv{i}", f"vv0_{i}", f"vv1_{i}", f"hh * (v0{i} * a0{i})", f"hh * (v1{i} * a1{i})")
        )
        parts.append(
            _variation_terms(f"tvu{i}", f"uu0_{i}", f"uu1_{i}", f"hh * (u0{i} * v0{i})", f"hh * (u1{i} * v1{i})")
        )
        names += [f"tvv{i}", f"tvu{i}"]
    lines += [line for before, _ in parts for line in before]
    lines += _reciprocals(names)
    lines += [line for _, after in parts for line in after]
    for i, j in pairs(p):
        lines.append(f"G{i}_{j} += h2 * fma(v0{i}, v0{j}, v1{i} * v1{j})")
    return lines


def _stacked(systems):
    """Mass (lanes, p), damping and stiffness (lanes, p, p) and the force point of ``systems``."""
    return (
        np.stack([s.mass for s in systems]),
        np.stack([s.damping for s in systems]),
        np.stack([s.stiffness for s in systems]),
        systems[0].force_point,
    )


def _nodes(state, p):
    return tuple(np.stack([state[f"{q}{i}"] for i in range(p)]) for q in "uva")


def switch_step(state: dict[str, np.ndarray], systems, force, dforce, dt_old, dt_new) -> None:
    """Change the step of a run at its current node, in place: the telescoped Hermite end terms of
    the trapezoid sums (the Gram terms and the work) that steps ``dt_old`` leave at this node and
    steps ``dt_new`` take from it, (dt_new^2 - dt_old^2) / 12 times the derivative of the integrand."""
    p = systems[0].n_points
    fp = systems[0].force_point
    _, v, a = _nodes(state, p)
    factor = (np.asarray(dt_new, dtype=float) ** 2 - np.asarray(dt_old, dtype=float) ** 2) / 12
    for i, j in pairs(p):
        state[f"G{i}_{j}"] = state[f"G{i}_{j}"] + factor * (a[i] * v[j] + v[i] * a[j])
    state["work"] = state["work"] + factor * (dforce * v[fp] + force * a[fp])


def stored(state: dict[str, np.ndarray], systems) -> np.ndarray:
    """Kinetic and elastic energy per lane at the node of ``state``."""
    p = systems[0].n_points
    m, _, k, _ = _stacked(systems)
    u, v, _ = _nodes(state, p)
    out = np.zeros(len(systems))
    for i in range(p):
        out += 0.5 * m[:, i] * v[i] ** 2
        for j in range(p):
            out += 0.5 * u[i] * k[:, i, j] * u[j]
    return out


def restart(state: dict[str, np.ndarray], systems, force, dforce, dt) -> np.ndarray:
    """Start the sums afresh at the node of ``state``, in place: every sum zero but the Hermite start
    terms of the trapezoid sums for steps ``dt``; returns the energy stored at that node, which
    :func:`finish`'s ``stored_energy`` must lose to be the change over the sums' time."""
    p = systems[0].n_points
    for name in sum_rows(p):
        state[name] = np.zeros_like(state[name])
    switch_step(state, systems, force, dforce, 0.0, dt)
    return stored(state, systems)


def finish(
    state: dict[str, np.ndarray],
    systems,
    force: np.ndarray,
    dforce: np.ndarray,
    dt,
    start_force: np.ndarray | None = None,
    dt_start=None,
) -> dict[str, np.ndarray]:
    """Energies per lane from the final state rows (``state[row]``, one value per lane), the
    systems of the lanes, F and dF/dt at the final node, the final step ``dt``, F at the start (a
    run from rest) and the first step ``dt_start`` (default ``dt``; steps one per lane or one for
    all); adds the Hermite end terms.

    Every lane's numbers depend on that lane's rows alone.
    """
    p = systems[0].n_points
    n_lanes = len(systems)
    m, c, k, fp = _stacked(systems)
    u, v, a = _nodes(state, p)
    end = np.broadcast_to(np.asarray(dt, dtype=float), (n_lanes,)) ** 2 / 12
    gram = np.empty((p, p, n_lanes))
    for i, j in pairs(p):
        # Hermite end terms of the telescoped sum; they vanish at t = 0 (rest, F = 0).
        g = state[f"G{i}_{j}"] - end * (a[i] * v[j] + v[i] * a[j])
        gram[i, j] = gram[j, i] = g
    energy_point = np.empty((n_lanes, 3, p))
    dissipated = np.zeros(n_lanes)
    stored = np.zeros(n_lanes)
    for i in range(p):
        energy_point[:, 0, i] = 0.5 * m[:, i] * state[f"tvv{i}"]
        energy_point[:, 1, i] = c[:, i, i] * gram[i, i]
        energy_point[:, 2, i] = 0.5 * k[:, i, i] * state[f"tvu{i}"]
        stored += 0.5 * m[:, i] * v[i] ** 2
        for j in range(p):
            dissipated += c[:, i, j] * gram[i, j]
            stored += 0.5 * u[i] * k[:, i, j] * u[j]
    work = state["work"] - end * (dforce * v[fp] + force * a[fp])
    if start_force is not None:
        # The start term of the work's Hermite correction: F(0) a(0), with a(0) = F(0) / M at rest.
        start = np.asarray(start_force, dtype=float)
        first = np.broadcast_to(np.asarray(dt if dt_start is None else dt_start, dtype=float), (n_lanes,)) ** 2 / 12
        work = np.where(start != 0, work + first * start**2 / m[:, fp], work)
    return {
        "energy_point": energy_point,
        "input_energy": state["inp"].copy(),
        "work": work,
        "dissipated": dissipated,
        "stored_energy": stored,
    }
