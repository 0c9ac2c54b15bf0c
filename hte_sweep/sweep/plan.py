"""Split a sweep's grid into batches of equal work, each a region of the store.

Internal: not part of the public API (see :mod:`hte_sweep`).

A batch is a hyper-rectangle of the grid (a slice per grid dimension), so
it maps to one region of the store, and a union of whole chunks of the
plan. A stored chunk is a block of those (about 1 MB,
:func:`hte_sweep.store.layout.chunk_shape`), so batches may share one; only
the runner's process writes the store. Its work is the sum of the time
steps of the cases it runs ("case-steps"); a step costs about the same in
every case of an integrator, so equal work means equal run time.

Chunks hold one model, one direction, one forcing, one frequency, every
amplitude and a block of tool masses, and one value of each scale dim (in
a sensitivity study: one tool mass and a block of samples). :func:`plan`
bisects the grid of chunks, always at the
cut that halves the work best, until each piece has at most the work of
``batch_size`` average cases; cheap low-frequency cases therefore travel in
larger batches than expensive high-frequency ones.

With amplitude scaling a batch runs only the reference amplitude (the
grid's nonzero one nearest 1 N) and the worker scales the results to the others
(:func:`hte_sweep.sweep.worker.scale_to_amplitudes`): the models are linear
and start at rest, so every energy is exactly quadratic in F0.

>>> import numpy as np
>>> from hte_sweep.study.cases import Grid
>>> grid = Grid(["m"], ["x", "z"], [10.0, 20.0, 40.0], [100.0, 200.0], [5.0])
>>> steps = np.broadcast_to(np.array([1, 2, 4])[None, None, None, :, None, None] * 1000, grid.shape)
>>> for batch in plan(grid, steps, batch_size=4, amplitude_scaling=True).batches:
...     print(batch.start, batch.stop, batch.work)
(0, 0, 0, 0, 0, 0) (1, 1, 1, 2, 2, 1) 3000
(0, 0, 0, 2, 0, 0) (1, 1, 1, 3, 2, 1) 4000
(0, 1, 0, 0, 0, 0) (1, 2, 1, 2, 2, 1) 3000
(0, 1, 0, 2, 0, 0) (1, 2, 1, 3, 2, 1) 4000
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from hte_sweep.study.cases import GRID_DIMS, SAMPLE_DIM, Grid

AMPLITUDE_AXIS = GRID_DIMS.index("amplitude")
TOOL_MASS_AXIS = GRID_DIMS.index("tool_mass")
# Cell grids larger than this are cut by compiled code (compiled once per machine, in some seconds).
COMPILED_CELLS = 4096


@dataclass(frozen=True, slots=True)  # slots: a plan may hold 10^6 of them
class Batch:
    """Cases ``start[d] <= index[d] < stop[d]`` of every grid dimension d."""

    index: int
    start: tuple[int, ...]
    stop: tuple[int, ...]
    n_cases: int
    work: int  # case-steps the batch runs
    dims: tuple[str, ...] = GRID_DIMS  # the grid's dims

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(b - a for a, b in zip(self.start, self.stop))

    def region(self) -> dict[str, slice]:
        return {d: slice(a, b) for d, a, b in zip(self.dims, self.start, self.stop)}


@dataclass(frozen=True)
class Plan:
    """The batches of a grid, the chunks they are made of (the blocks of the store's chunks), and the
    scaling reference."""

    grid: Grid
    chunks: dict[str, int]
    batches: tuple[Batch, ...]
    reference: int | None  # amplitude index run when scaling; None runs every amplitude

    @property
    def work(self) -> int:
        return sum(b.work for b in self.batches)


def reference_amplitude(grid: Grid) -> int | None:
    """Index of the nonzero amplitude nearest 1 N on a log scale, the first of equals (factor 1 is
    exact there; far from 1 N the run itself over- or underflows), None if all are zero."""
    nonzero = np.flatnonzero(grid.amplitude)
    if not nonzero.size:
        return None
    return int(nonzero[np.argmin(np.abs(np.log10(grid.amplitude[nonzero])))])


def plan(grid: Grid, steps: np.ndarray, batch_size: int, amplitude_scaling: bool, separate=None) -> Plan:
    """Batches of about ``batch_size`` cases' work each (``steps``: steps per case, grid shape).

    The batches and chunks depend on the grid, the steps and ``batch_size``
    only; scaling changes the work of a batch, not its region. ``separate``,
    grid-shaped booleans (the cases of a store being extended), cuts the
    batches further so that none holds both kinds of case, but where a chunk
    does.
    """
    steps = np.asarray(steps, dtype=np.int64)
    target = steps.sum() * batch_size / grid.size
    chunks = _chunks(steps, target, grid.dims)
    if separate is not None:
        chunks = _separating_chunks(chunks, np.asarray(separate, dtype=bool), grid.dims)
    starts = [np.arange(0, n, chunks[d]) for d, n in zip(grid.dims, grid.shape)]
    cell_work = steps
    # The axes that shrink most first: ``steps`` is a broadcast view (the amplitude axis shares
    # one value), and summing it in grid order would first copy it whole, one value per case.
    for axis in sorted(range(len(starts)), key=lambda a: len(starts[a]) / steps.shape[a]):
        cell_work = np.add.reduceat(cell_work, starts[axis], axis=axis)
    kinds = None
    if separate is not None:  # per cell: 1 all separate, 0 none, 2 mixed
        cells = np.asarray(separate, dtype=np.int64)
        count = cells
        size = np.ones_like(cells)
        for axis in range(len(starts)):
            count = np.add.reduceat(count, starts[axis], axis=axis)
            size = np.add.reduceat(size, starts[axis], axis=axis)
        kinds = np.where(count == size, 1, np.where(count == 0, 0, 2))
    lo, hi, totals = _bisect(cell_work, target, kinds)
    reference = reference_amplitude(grid) if amplitude_scaling else None
    # Whole arrays, then one Batch each: a grid of 10^8 cases has some 10^5 batches.
    start = np.stack([at[i] for at, i in zip(starts, lo.T)], axis=1)
    stop = np.minimum(hi * np.array([chunks[d] for d in grid.dims]), np.array(grid.shape))
    shape = stop - start
    if reference is not None:  # one amplitude of each; steps do not depend on the amplitude
        totals //= shape[:, AMPLITUDE_AXIS]
    dims, sizes = grid.dims, shape.prod(axis=1)
    batches = []
    for at in range(0, len(start), 1 << 14):  # as Python ints, a block at a time
        block = slice(at, at + (1 << 14))
        rows = zip(start[block].tolist(), stop[block].tolist(), sizes[block].tolist(), totals[block].tolist())
        batches += [Batch(at + n, tuple(a), tuple(b), c, w, dims) for n, (a, b, c, w) in enumerate(rows)]
    return Plan(grid, chunks, tuple(batches), reference)


def _chunks(steps: np.ndarray, target: float, dims=GRID_DIMS) -> dict[str, int]:
    """One chunk per model, direction, frequency (and value of a scale dim) with every amplitude; tool
    masses, or the samples of a sensitivity study, in blocks small enough that the most expensive chunk
    stays within a batch's work."""
    blocked = dims.index(SAMPLE_DIM) if SAMPLE_DIM in dims else TOOL_MASS_AXIS
    n_block = steps.shape[blocked]
    column = steps.sum(axis=(AMPLITUDE_AXIS, blocked))
    pieces = min(n_block, max(1, math.ceil(column.max() / target)))
    chunks = dict.fromkeys(dims, 1)
    chunks["amplitude"] = steps.shape[AMPLITUDE_AXIS]
    chunks[dims[blocked]] = math.ceil(n_block / pieces)
    return chunks


def _separating_chunks(chunks: dict[str, int], separate: np.ndarray, dims) -> dict[str, int]:
    """``chunks`` with every chunk of several values (amplitudes, a block of tool masses) cut so that
    it ends where the cases of ``separate`` end along its dim (the largest size that divides those
    places).

    >>> mask = np.zeros((1, 1, 1, 1, 3, 4), dtype=bool); mask[..., :2, :2] = True
    >>> _separating_chunks({"model": 1, "direction": 1, "forcing": 1, "frequency": 1, "amplitude": 3,
    ...                     "tool_mass": 4}, mask, GRID_DIMS)["tool_mass"]
    2
    """
    out = dict(chunks)
    for axis, dim in enumerate(dims):
        size = chunks[dim]
        if size == 1:
            continue
        along = np.asarray(separate.any(axis=tuple(a for a in range(separate.ndim) if a != axis)))
        changes = [k for k in range(1, len(along)) if along[k] != along[k - 1]]
        out[dim] = next(c for c in range(size, 0, -1) if all(k % c == 0 for k in changes))
    return out


def _bisect(work: np.ndarray, target: float, kinds=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Boxes [lo, hi) of the cell grid ``work``, each with work <= target unless it is one cell: a box
    is cut where it halves its work best (the first axis of equals, the first cut of equals), then
    each half in turn, the first before the second. With ``kinds`` (per cell 0, 1, or 2 for mixed), a
    box of several kinds is cut too, where the fewest halves are mixed. Returns lo, hi (boxes x
    dims) and each box's work."""
    work = np.ascontiguousarray(work, dtype=np.int64)
    if kinds is not None:
        boxes = _bisect_box(work, (0,) * work.ndim, work.shape, target, np.asarray(kinds))
        los, his, totals = zip(*boxes)
        return np.array(los, dtype=np.int64), np.array(his, dtype=np.int64), np.array(totals, dtype=np.int64)
    if work.size > COMPILED_CELLS:
        boxes, totals = _bisect_compiled(work.ravel(), np.array(work.shape, dtype=np.int64), float(target))
        return boxes[:, : work.ndim], boxes[:, work.ndim :], totals
    boxes = _bisect_box(work, (0,) * work.ndim, work.shape, target)
    los, his, totals = zip(*boxes)
    return np.array(los, dtype=np.int64), np.array(his, dtype=np.int64), np.array(totals, dtype=np.int64)


def _uniform(kinds) -> bool:
    """One kind of cell in the box (all mixed cells count as one: cutting them separates nothing)."""
    return kinds is None or kinds.min() == kinds.max()


def _bisect_box(work: np.ndarray, lo: tuple, hi: tuple, target: float, kinds=None) -> list[tuple[tuple, tuple, int]]:
    region = tuple(slice(a, b) for a, b in zip(lo, hi))
    box = work[region]
    here = None if kinds is None else kinds[region]
    total = box.sum()
    if box.size == 1 or (total <= target and _uniform(here)):
        return [(lo, hi, int(total))]
    best = None
    for axis in range(box.ndim):
        if box.shape[axis] == 1:
            continue
        others = tuple(a for a in range(box.ndim) if a != axis)
        below = np.cumsum(box.sum(axis=others))[:-1]
        imbalances = np.abs(2 * below - total)
        if here is None or _uniform(here):
            cut = int(np.argmin(imbalances))
            score: tuple = (imbalances[cut],)
        else:  # the cut that leaves the fewest mixed halves, then the best balanced of those
            mixed = np.array(
                [
                    (not _uniform(np.take(here, range(0, k), axis)))
                    + (not _uniform(np.take(here, range(k, here.shape[axis]), axis)))
                    for k in range(1, box.shape[axis])
                ]
            )
            order = np.lexsort((imbalances, mixed))
            cut = int(order[0])
            score = (mixed[cut], imbalances[cut])
        if best is None or score < best[0]:
            best = (score, axis, lo[axis] + cut + 1)
    assert best is not None  # a box of more than one cell has an axis longer than 1
    _, axis, at = best
    first_hi = hi[:axis] + (at,) + hi[axis + 1 :]
    second_lo = lo[:axis] + (at,) + lo[axis + 1 :]
    return _bisect_box(work, lo, first_hi, target, kinds) + _bisect_box(work, second_lo, hi, target, kinds)


@njit(cache=True, nogil=True)
def _bisect_compiled(flat, shape, target):  # pragma: no cover - compiled
    """:func:`_bisect_box` of the whole C-order cell grid ``flat``, compiled: a plan of 10^5 batches
    cuts some 10^5 boxes, in Python each a dozen reductions. Returns (lo | hi | work) per box."""
    ndim = len(shape)
    n_cells = len(flat)
    marginal = np.zeros(shape.max(), dtype=np.int64)
    # Some 2 work / target boxes come out; the rows grow should more.
    out = np.empty((min(n_cells, int(2 * flat.sum() / max(target, 1.0)) + 16), 2 * ndim + 1), dtype=np.int64)
    # Depth first, the second half pushed first so the first comes out first. Each cut shortens
    # one axis of the box by at least one cell, so the cuts nest at most sum(shape) deep, and the
    # boxes waiting are one per level and the last level's two.
    stack = np.empty((shape.sum() + 2, 2 * ndim), dtype=np.int64)
    stack[0, :ndim] = 0
    stack[0, ndim:] = shape
    n_stack, n_out = 1, 0
    while n_stack:
        n_stack -= 1
        lo, hi = stack[n_stack, :ndim].copy(), stack[n_stack, ndim:].copy()
        total = _marginal(flat, shape, lo, hi, ndim - 1, marginal).sum()
        if total <= target or np.prod(hi - lo) == 1:
            if n_out == len(out):
                out = np.concatenate((out, np.empty_like(out)))
            out[n_out, :ndim], out[n_out, ndim : 2 * ndim], out[n_out, 2 * ndim] = lo, hi, total
            n_out += 1
            continue
        best_imbalance, best_axis, best_at = -1, -1, -1
        for axis in range(ndim):
            n = hi[axis] - lo[axis]
            if n == 1:
                continue
            along = _marginal(flat, shape, lo, hi, axis, marginal)
            below = 0
            for i in range(n - 1):
                below += along[i]
                imbalance = abs(2 * below - total)
                if best_imbalance < 0 or imbalance < best_imbalance:
                    best_imbalance, best_axis, best_at = imbalance, axis, lo[axis] + i + 1
        stack[n_stack, :ndim], stack[n_stack, ndim:] = lo, hi
        stack[n_stack, best_axis] = best_at
        stack[n_stack + 1, :ndim], stack[n_stack + 1, ndim:] = lo, hi
        stack[n_stack + 1, ndim + best_axis] = best_at
        n_stack += 2
    return out[:n_out, : 2 * ndim].copy(), out[:n_out, 2 * ndim].copy()


@njit(cache=True, nogil=True)
def _marginal(flat, shape, lo, hi, axis, out):  # pragma: no cover - compiled
    """The work of box [lo, hi) of the C-order cell grid ``flat`` summed over every axis but ``axis``,
    into the start of ``out``."""
    ndim = len(shape)
    n = hi[axis] - lo[axis]
    out[:n] = 0
    index = lo.copy()
    for _ in range(np.prod(hi - lo)):
        at = 0
        for d in range(ndim):
            at = at * shape[d] + index[d]
        out[index[axis] - lo[axis]] += flat[at]
        d = ndim - 1
        index[d] += 1
        while d > 0 and index[d] == hi[d]:
            index[d] = lo[d]
            d -= 1
            index[d] += 1
    return out[:n]
