"""The thin layer between systems and kernels: lanes in tiles, runs on threads, state by name.

Internal: not part of the public API (see :mod:`hte_sweep`).

:func:`pack` turns assembled systems (one per case, one point count and
force point) into the kernel's parameter rows, each lane with its own step.
:class:`Lanes` holds the tiles of one kernel: it runs them (the kernels
release the GIL, so tiles run on threads), reads and writes rows by name,
keeps a subset of its lanes in fresh tiles (:meth:`Lanes.take`) and changes
their parameters (a new step) while keeping their state.
"""

from __future__ import annotations

import itertools
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from hte_sweep.engine.forcing import sampled
from hte_sweep.engine.kernels import codegen, terms


def pack(integrator, forcings, systems, frequency, amplitude, dt) -> np.ndarray:
    """Parameter rows ``par[row, lane]`` for ``systems`` (one point count and force point) driven by
    ``forcings`` (one per lane, or one for all; all with one kernel key), steps ``dt`` (one per
    lane, or one for all).

    Lanes that share a system and a forcing are packed together, with array arithmetic that
    treats every element alike, so a lane's numbers depend on that lane's inputs alone.
    """
    n = len(systems)
    p, fp = systems[0].n_points, systems[0].force_point
    if not isinstance(forcings, (list, tuple, np.ndarray)):
        forcings = [forcings] * n
    frequency = np.broadcast_to(np.asarray(frequency, dtype=float), (n,))
    amplitude = np.broadcast_to(np.asarray(amplitude, dtype=float), (n,))
    dt = np.broadcast_to(np.asarray(dt, dtype=float), (n,))
    lay = codegen.layout(integrator, forcings[0], p)
    index = {name: k for k, name in enumerate(lay.params)}
    par = np.zeros((lay.n_params, n))
    for name, values in codegen.constants(integrator, dt).items():
        par[index[name]] = values
    together: dict[tuple[int, int], list[int]] = {}
    for lane, (system, forcing) in enumerate(zip(systems, forcings)):
        if (system.n_points, system.force_point, forcing.kernel_key()) != (p, fp, forcings[0].kernel_key()):
            raise ValueError("a batch needs one point count, one force point and one forcing kernel")
        together.setdefault((id(system), id(forcing)), []).append(lane)
    own_rows = bool(integrator.param_rows(p, forcings[0]))
    for lanes in together.values():
        members = np.asarray(lanes)
        system, forcing = systems[members[0]], forcings[members[0]]
        kh, chat = terms.normalised(system)
        for name, value in terms.system_parameters(kh, chat, system.mass, fp).items():
            par[index[name], members] = value
        for name, values in forcing.parameters(frequency[members], amplitude[members], dt[members]).items():
            par[index[name], members] = values
        if not own_rows:
            continue
        for lane in members:
            f, f0, h = float(frequency[lane]), float(amplitude[lane]), float(dt[lane])
            rows = integrator.parameters(kh, chat, system.mass[fp], fp, forcing.kernel_components(f, f0), h)
            for name, value in rows.items():
                par[index[name], lane] = value
    return par


NO_RECORDS = np.zeros(4)  # the records of a kernel whose forcing reads none


def records(forcings, par: np.ndarray, index: dict[str, int]) -> np.ndarray:
    """The records of sampled ``forcings`` (one per lane) in one flat array, each distinct one
    once; writes each lane's offset, last interval and w(0) into its rows of ``par``."""
    offsets: dict[int, tuple[int, int, float]] = {}
    parts, size = [], 0
    for lane, forcing in enumerate(forcings):
        if id(forcing) not in offsets:
            table = np.ascontiguousarray(forcing.table(), dtype=np.float64)
            offsets[id(forcing)] = (size, len(table) - 2, float(table[0, 0]))
            parts.append(table.reshape(-1))
            size += table.size
        rows = (sampled.OFFSET_ROW, sampled.LAST_ROW, sampled.START_ROW)
        for row, value in zip(rows, offsets[id(forcing)]):
            par[index[row], lane] = value
    return np.concatenate(parts) if parts else NO_RECORDS


class Lanes:
    """The tiles of one kernel (``integrator``, ``forcing``'s kernel, ``p`` points, force on ``fp``).

    A sampled forcing needs ``forcings``, the forcing of every lane, whose records the kernel reads
    (or ``sig``, records laid out already, whose offsets ``par`` holds).
    """

    def __init__(self, integrator, forcing, p: int, fp: int, par: np.ndarray, forcings=None, sig=None):
        self.integrator, self.forcing, self.p, self.fp = integrator, forcing, p, fp
        self.layout = codegen.layout(integrator, forcing, p)
        self._kernel = None
        n_par, self.n_lanes = par.shape
        self.sig = NO_RECORDS if sig is None else sig
        if forcing.sampled and sig is None:
            assert forcings is not None and len(forcings) == self.n_lanes, "a sampled forcing needs each lane's"
            par = par.copy()
            self.sig = records(forcings, par, {name: k for k, name in enumerate(self.layout.params)})
        tile = codegen.TILE
        self.n_tiles = -(-self.n_lanes // tile)
        # Padding lanes have all parameters zero: no force and no step, they stay at rest.
        self.buf = np.zeros((self.n_tiles, len(self.layout.rows), tile))
        padded = np.zeros((n_par, self.n_tiles * tile))
        padded[:, : self.n_lanes] = par
        self.buf[:, :n_par, :] = padded.reshape(n_par, self.n_tiles, tile).transpose(1, 0, 2)

    def kernel(self):
        if self._kernel is None:
            self._kernel = codegen.kernel(self.integrator, self.forcing, self.p, self.fp)
        return self._kernel

    def pieces(self, n_steps: int, threads: int, n_start: int = 0) -> list[tuple]:
        """The work of a run as ``(case-steps, kernel, buffer slice, records, tiles, n_start, n_steps)``,
        cut into runs of whole tiles, one per thread."""
        kern = self.kernel()
        n = max(1, min(threads, self.n_tiles))
        bounds = np.linspace(0, self.n_tiles, n + 1).astype(int)
        return [
            ((hi - lo) * n_steps, kern, self.buf[lo:hi].reshape(-1), self.sig, hi - lo, n_start, n_steps)
            for lo, hi in itertools.pairwise(bounds)
            if hi > lo
        ]

    def run(self, n_steps: int, threads: int = 1, n_start: int = 0) -> None:
        """Advance every lane ``n_steps`` steps of its own dt: steps ``n_start`` .. (step 0 starts
        the forcing and the acceleration afresh, see :mod:`.codegen`)."""
        if threads <= 1 or self.n_tiles == 1:
            self.kernel()(self.buf.reshape(-1), self.sig, self.n_tiles, n_start, n_steps)
        else:
            run_pieces(self.pieces(n_steps, threads, n_start), threads)

    def rows(self, names) -> dict[str, np.ndarray]:
        """The rows ``names`` by name, one value per lane (copies)."""
        values = self.block(names)
        return {name: values[k] for k, name in enumerate(names)}

    def block(self, names) -> np.ndarray:
        """The rows ``names`` as one array ``[row, lane]`` (a copy)."""
        rows = [self.layout.index[name] for name in names]
        index: list[int] | slice = rows
        if len(rows) > 1 and rows == list(range(rows[0], rows[0] + len(rows))):
            index = slice(rows[0], rows[0] + len(rows))  # consecutive rows: a view, no gather
        picked = self.buf[:, index, :].transpose(1, 0, 2).reshape(len(names), -1)
        return picked[:, : self.n_lanes].copy()

    def set_rows(self, values: dict[str, np.ndarray]) -> None:
        index = self.layout.index
        for name, v in values.items():
            flat = self.buf[:, index[name], :].reshape(-1)
            flat[: self.n_lanes] = v
            self.buf[:, index[name], :] = flat.reshape(self.n_tiles, codegen.TILE)

    def state(self) -> dict[str, np.ndarray]:
        return self.rows(self.layout.state_rows)

    def params(self) -> dict[str, np.ndarray]:
        return self.rows(self.layout.params)

    def take(self, keep: np.ndarray, par: np.ndarray | None = None) -> Lanes:
        """The lanes ``keep`` (indices) in fresh tiles, with their state, and with parameters
        ``par`` (rows x kept lanes) if given, else their own."""
        keep = np.asarray(keep, dtype=np.int64)
        own = self.params()
        par = np.stack([own[name][keep] for name in self.layout.params]) if par is None else par
        kept = Lanes(self.integrator, self.forcing, self.p, self.fp, par, sig=self.sig)
        kept.set_rows({name: values[keep] for name, values in self.state().items()})
        return kept


def run_pieces(work, threads: int = 1) -> None:
    """Run kernel pieces (see :meth:`Lanes.pieces`) on ``threads`` threads, longest first."""
    work = sorted(work, key=lambda w: -w[0])

    def call(w):
        w[1](w[2], w[3], w[4], w[5], w[6])

    if threads <= 1 or len(work) == 1:
        for w in work:
            call(w)
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(call, work))
