"""The thin layer between systems and kernels: pack lanes, run, summarise.

``pack`` turns assembled systems (one per case, same point count) into the
kernel's parameter rows; ``advance`` runs a kernel over all lanes, split
across threads (the kernels release the GIL); ``summarise`` turns the final
state rows into the energies of the dataset schema.

The energy quadrature is described in :mod:`hte_sweep.kernels.energy`.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import codegen


def pack(integrator: str, systems, frequency, amplitude, dt: float) -> np.ndarray:
    """Parameter rows ``par[row, lane]`` for ``systems`` (one point count and force point)."""
    p, fp = systems[0].n_points, systems[0].force_point
    rows = {n: k for k, n in enumerate(codegen.param_rows(integrator, p))}
    method = codegen.INTEGRATOR_MODULES[integrator]
    par = np.zeros((len(rows), len(systems)))
    for lane, (sys_, f, f0) in enumerate(zip(systems, frequency, amplitude)):
        if (sys_.n_points, sys_.force_point) != (p, fp):
            raise ValueError("a batch needs one point count and one force point")
        m = sys_.mass
        kh = sys_.stiffness / m[:, None]
        chat = sys_.damping / m[:, None]
        w = 2 * np.pi * f
        col = {"gf": 1.0 / m[fp], "f0": f0, "om": w, "fr": f,
               "ch": np.cos(w * dt / 2), "sh": np.sin(w * dt / 2)}
        col |= {f"nK{i}_{j}": -kh[i, j] for i in range(p) for j in range(p)}
        col |= {f"nC{i}_{j}": -chat[i, j] for i in range(p) for j in range(p)}
        col |= method.parameters(kh, chat, dt, force_gain=f0 / m[fp], force_point=fp, omega=w)
        for name, k in rows.items():
            par[k, lane] = col[name]
    return par


def advance(integrator: str, par: np.ndarray, force_point: int, dt: float, n_steps: int,
            threads: int = 1) -> np.ndarray:
    """Run ``n_steps`` from rest for every lane; returns the final state rows ``[row, lane]``."""
    return advance_many([(integrator, par, force_point, dt, n_steps)], threads)[0]


def advance_many(batches, threads: int = 1) -> list[np.ndarray]:
    """``advance`` for several ``(integrator, par, force_point, dt, n_steps)`` at once.

    Every batch is cut into runs of whole tiles, and all runs share one
    thread pool, longest first, so small batches keep both cores busy too.
    """
    work, buffers = [], []
    for integrator, par, force_point, dt, n_steps in batches:
        n_par, n_lanes = par.shape
        p = _n_points(integrator, n_par)
        kern = codegen.kernel(integrator, p, force_point)
        n_rows = len(codegen.rows(integrator, p))
        tile = codegen.TILE
        n_tiles = -(-n_lanes // tile)
        # Padding lanes have all parameters zero: no force, they stay at rest.
        buf = np.zeros((n_tiles, n_rows, tile))
        padded = np.zeros((n_par, n_tiles * tile))
        padded[:, :n_lanes] = par
        buf[:, :n_par, :] = padded.reshape(n_par, n_tiles, tile).transpose(1, 0, 2)
        buffers.append((buf, n_par, n_lanes))
        n_runs = max(1, min(threads, n_tiles))
        bounds = np.linspace(0, n_tiles, n_runs + 1).astype(int)
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            work.append(((hi - lo) * n_steps, kern, buf[lo:hi].reshape(-1), hi - lo, float(dt), int(n_steps)))
    work.sort(key=lambda w: -w[0])
    run = lambda w: w[1](w[2], w[3], w[4], 0, w[5])  # noqa: E731
    if threads <= 1 or len(work) == 1:
        for w in work:
            run(w)
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(run, work))
    out = []
    for buf, n_par, n_lanes in buffers:
        st = buf[:, n_par:, :].transpose(1, 0, 2).reshape(buf.shape[1] - n_par, -1)
        out.append(np.ascontiguousarray(st[:, :n_lanes]))
    return out


def _n_points(integrator: str, n_par: int) -> int:
    for p in range(1, 64):
        if len(codegen.param_rows(integrator, p)) == n_par:
            return p
    raise ValueError(f"no point count gives {n_par} parameter rows")


def summarise(systems, frequency, amplitude, st: np.ndarray, dt: float) -> dict[str, np.ndarray]:
    """Energies per lane from the final state rows (see the module docstring)."""
    p = systems[0].n_points
    r = {n: k for k, n in enumerate(codegen.state_rows(p))}
    n_lanes = len(systems)
    u = np.stack([st[r[f"u{i}"]] for i in range(p)])
    v = np.stack([st[r[f"v{i}"]] for i in range(p)])
    a = np.stack([st[r[f"a{i}"]] for i in range(p)])
    gram = np.empty((p, p, n_lanes))
    for i in range(p):
        for j in range(i, p):
            # Hermite end terms of the telescoped sum; they vanish at t = 0 (rest, F = 0).
            g = st[r[f"G{i}_{j}"]] - dt**2 / 12 * (a[i] * v[j] + v[i] * a[j])
            gram[i, j] = gram[j, i] = g
    w = 2 * np.pi * np.asarray(frequency, dtype=float)
    f0 = np.asarray(amplitude, dtype=float)
    force = f0 * st[r["s"]]
    dforce = f0 * w * st[r["c"]]
    out = {k: np.empty(n_lanes) for k in ("input_energy", "work", "dissipated", "stored_energy")}
    energy_point = np.empty((n_lanes, 3, p))
    for lane, s in enumerate(systems):
        fp = s.force_point
        c, k, m = s.damping, s.stiffness, s.mass
        gl = gram[:, :, lane]
        energy_point[lane, 0] = 0.5 * m * [st[r[f"tvv{i}"], lane] for i in range(p)]
        energy_point[lane, 1] = np.diag(c) * np.diag(gl)
        energy_point[lane, 2] = 0.5 * np.diag(k) * [st[r[f"tvu{i}"], lane] for i in range(p)]
        out["dissipated"][lane] = np.sum(c * gl)
        out["work"][lane] = st[r["work"], lane] - dt**2 / 12 * (
            dforce[lane] * v[fp, lane] + force[lane] * a[fp, lane])
        out["input_energy"][lane] = st[r["inp"], lane]
        ul, vl = u[:, lane], v[:, lane]
        out["stored_energy"][lane] = 0.5 * (m @ vl**2) + 0.5 * ul @ k @ ul
    out["energy_point"] = energy_point
    return out
