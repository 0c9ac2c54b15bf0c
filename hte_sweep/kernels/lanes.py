"""The thin layer between systems and kernels: pack lanes, run them on threads, read the state.

Internal: not part of the public API (see :mod:`hte_sweep`).

:func:`pack` turns assembled systems (one per case, same point count and
force point) into the kernel's parameter rows; :func:`advance_many` runs
kernels over all lanes of several batches on one thread pool (the kernels
release the GIL) and returns each batch's final state rows by name.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from . import codegen, terms


def pack(integrator, forcings, systems, frequency, amplitude, dt: float) -> np.ndarray:
    """Parameter rows ``par[row, lane]`` for ``systems`` (one point count and force point) driven by
    ``forcings`` (one per lane, or one for all; all with one kernel key)."""
    p, fp = systems[0].n_points, systems[0].force_point
    if not isinstance(forcings, (list, tuple, np.ndarray)):
        forcings = [forcings] * len(systems)
    lay = codegen.layout(integrator, forcings[0], p)
    par = np.zeros((lay.n_params, len(systems)))
    for lane, (system, forcing, f, f0) in enumerate(zip(systems, forcings, frequency, amplitude)):
        if (system.n_points, system.force_point, forcing.kernel_key()) != (p, fp, forcings[0].kernel_key()):
            raise ValueError("a batch needs one point count, one force point and one forcing kernel")
        kh, chat = terms.normalised(system)
        col = terms.system_parameters(kh, chat, system.mass, fp)
        col |= forcing.parameters(f, f0, dt)
        col |= integrator.parameters(kh, chat, system.mass[fp], fp, forcing.kernel_components(f, f0), dt)
        for k, name in enumerate(lay.params):
            par[k, lane] = col[name]
    return par


@dataclass(frozen=True)
class Run:
    """One batch of lanes for :func:`advance_many`: ``par`` from :func:`pack`, steps of ``dt``."""

    integrator: object
    forcing: object
    par: np.ndarray
    n_points: int
    force_point: int
    dt: float
    n_steps: int

    def layout(self) -> codegen.Layout:
        return codegen.layout(self.integrator, self.forcing, self.n_points)


def advance(run: Run, threads: int = 1) -> dict[str, np.ndarray]:
    """Run ``run.n_steps`` from rest for every lane; the final state rows by name, one value per lane."""
    return advance_many([run], threads)[0]


def advance_many(runs, threads: int = 1) -> list[dict[str, np.ndarray]]:
    """:func:`advance` for several runs at once.

    Every run is cut into pieces of whole tiles, and all pieces share one
    thread pool, longest first, so small batches keep both cores busy too.
    """
    work, buffers = [], []
    tile = codegen.TILE
    for run in runs:
        lay = run.layout()
        kern = codegen.kernel(run.integrator, run.forcing, run.n_points, run.force_point)
        consts = codegen.constants(run.integrator, run.dt)
        n_par, n_lanes = run.par.shape
        n_tiles = -(-n_lanes // tile)
        # Padding lanes have all parameters zero: no force, they stay at rest.
        buf = np.zeros((n_tiles, len(lay.rows), tile))
        padded = np.zeros((n_par, n_tiles * tile))
        padded[:, :n_lanes] = run.par
        buf[:, :n_par, :] = padded.reshape(n_par, n_tiles, tile).transpose(1, 0, 2)
        buffers.append((buf, lay, n_lanes))
        n_pieces = max(1, min(threads, n_tiles))
        bounds = np.linspace(0, n_tiles, n_pieces + 1).astype(int)
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            work.append(((hi - lo) * run.n_steps, kern, buf[lo:hi].reshape(-1), hi - lo, consts, int(run.n_steps)))
    work.sort(key=lambda w: -w[0])

    def call(w):
        w[1](w[2], w[3], w[4], 0, w[5])

    if threads <= 1 or len(work) == 1:
        for w in work:
            call(w)
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(call, work))
    out = []
    for buf, lay, n_lanes in buffers:
        state = buf[:, lay.n_params:, :].transpose(1, 0, 2).reshape(len(lay.state_rows), -1)[:, :n_lanes]
        out.append({row: np.ascontiguousarray(state[k]) for k, row in enumerate(lay.state_rows)})
    return out


def parameter_rows(run: Run) -> dict[str, np.ndarray]:
    """The parameter rows of ``run`` by name, one value per lane."""
    return {name: run.par[k] for k, name in enumerate(run.layout().params)}
