"""Run lanes whose force is periodic: whole periods, the periodic steady state, the rest of the duration.

Internal: not part of the public API (see :mod:`hte_sweep`).

Every lane steps through whole forcing periods of ``m`` steps each (its dt
is period / m), in chunks of :data:`CHECK_PERIODS` periods,
longer ones (a quarter of the periods run so far) once it has run many,
whose last three periods run one call each, so that the sums are read at
the last four period boundaries. After each chunk, a lane whose last three
per-period increments of every sum (the energies,
the input, the work, the Gram terms) agree to
:data:`STEADY_TOLERANCE` is in its periodic steady state:
every later whole period adds the same increments, so its remaining whole
periods are added at once and the lane leaves the tiles (the others are
packed into fresh tiles). The duration's last, partial period is then run
in ``m`` shorter steps, so the final state, the stored energy and the
energy balance are those of the whole duration. With the steady state off
every whole period is run.

A lane's schedule (chunks, checks, steps) depends on that lane alone, so
its numbers do not depend on the other lanes of a call.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from hte_sweep.engine.kernels import energy, lanes
from hte_sweep.engine.kernels.lanes import Lanes

# A lane is in its periodic steady state once three consecutive per-period increments of every
# sum agree to this (relative); the rest of its whole periods then add the last one's increments.
STEADY_TOLERANCE = 1e-10
CHECK_PERIODS = 8  # periods between checks of a lane; it runs at most this many past its steady state
OFF_CHUNK_PERIODS = 256  # periods per call with the steady state off: only the call overhead counts


def whole_periods(duration: float, period):
    """``(whole, rest)``: the whole periods in ``duration`` and the time left [s] (0 within rounding).

    >>> whole_periods(1.0, 0.3)
    (3, 0.10000000000000009)
    """
    period = np.asarray(period, dtype=float)
    count = duration / period
    whole = np.floor(count + 1e-9).astype(np.int64)
    rest = duration - whole * period
    rest = np.where(np.abs(rest) <= 1e-9 * period, 0.0, np.maximum(rest, 0.0))
    return (int(whole), float(rest)) if whole.ndim == 0 else (whole, rest)


@lru_cache(maxsize=64)
def _scale_rows(names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """For every sum, the rows whose per-period increments give the size its own is compared with:
    itself for the non-negative sums, G_ii and G_jj (their geometric mean) for a Gram cross term,
    the input for the signed work."""
    where = {name: k for k, name in enumerate(names)}
    first, second = [], []
    for name in names:
        if name.startswith("G"):
            i, j = name[1:].split("_")
            first.append(where[f"G{i}_{i}"])
            second.append(where[f"G{j}_{j}"])
        else:
            k = where["inp" if name == "work" else name]
            first.append(k)
            second.append(k)
    return np.array(first), np.array(second)


def run_chunk(current: Lanes, chunk: int, m: int, threads: int) -> tuple[np.ndarray, np.ndarray]:
    """Run ``chunk`` (>= 4) periods of ``m`` steps; which lanes are then periodic, and every sum's
    increment over the last period (``[sum, lane]``, in the order of the layout's sums)."""
    names = tuple(current.layout.sums)
    current.run((chunk - 3) * m, threads)
    at = [current.block(names)]
    for k in range(chunk - 3, chunk):
        current.run(m, threads, n_start=k * m)
        at.append(current.block(names))
    increments = np.diff(np.stack(at), axis=0)
    first, second = _scale_rows(names)
    scale = np.sqrt(np.abs(increments[-1, first] * increments[-1, second]))
    change = np.abs(np.diff(increments, axis=0)).max(axis=0)
    return np.all(change <= STEADY_TOLERANCE * scale, axis=0), increments[-1]


def next_chunk(done: int) -> int:
    """Periods of the next chunk of a lane that has run ``done``: checks every
    :data:`CHECK_PERIODS` periods at first, then after a quarter more.

    >>> [next_chunk(d) for d in (0, 56, 64, 200, 1000)]
    [8, 8, 16, 48, 248]
    """
    return max(CHECK_PERIODS, CHECK_PERIODS * (done // (4 * CHECK_PERIODS)))


def step_periodic(
    integrator,
    forcings,
    systems,
    frequency,
    amplitude,
    plan,
    duration: float,
    steady: bool,
    threads: int = 1,
    progress=None,
) -> dict[str, np.ndarray]:
    """Results of lanes of one kernel under a periodic force (``plan``: their :class:`StepPlan`,
    flat), plus ``dt`` and ``simulated_time``. ``progress(case_steps)`` is told of the steps run;
    a lane that settles is credited with the rest of its expected work (``plan.work``)."""
    progress = progress or (lambda case_steps: None)
    n = len(systems)
    p, fp = systems[0].n_points, systems[0].force_point
    m = int(plan.period_steps[0])
    period = np.asarray(plan.period, dtype=float)
    dt = period / m
    whole, rest = whole_periods(duration, period)
    whole, rest = np.atleast_1d(whole), np.atleast_1d(rest)
    par = lanes.pack(integrator, forcings, systems, frequency, amplitude, dt)
    first = Lanes(integrator, forcings[0], p, fp, par)
    params = first.params()
    done = np.zeros(n, dtype=np.int64)
    state = {name: np.zeros(n) for name in first.layout.state_rows}
    active, current = np.arange(n), first
    while active.size:
        # The lanes of a call have run the same periods so far: one chunk length serves them all.
        chunk = next_chunk(int(done[active[0]])) if steady else OFF_CHUNK_PERIODS
        left = whole[active] - done[active]
        ending = left < chunk
        if ending.any():
            # Lanes with fewer whole periods left than a chunk run them, in one call per count.
            for count in np.unique(left[ending]):
                pick = np.flatnonzero(ending & (left == count))
                tail = current.take(pick)
                if count:
                    tail.run(int(count) * m, threads)
                    progress(int(count) * m * pick.size)
                _keep(state, tail.state(), active[pick])
                done[active[pick]] += count
            keep = np.flatnonzero(~ending)
            if not keep.size:
                break
            current, active = current.take(keep), active[keep]
        if steady:
            periodic, increment = run_chunk(current, chunk, m, threads)
        else:
            current.run(chunk * m, threads)
        progress(chunk * m * active.size)
        done[active] += chunk
        finished = whole[active] == done[active]
        if steady:
            if periodic.any():
                names = current.layout.sums
                extra = np.where(periodic, (whole[active] - done[active]).astype(float), 0.0)
                sums = current.block(names)
                current.set_rows(dict(zip(names, np.where(periodic, sums + extra * increment, sums))))
                expected = np.asarray(plan.work, dtype=float)[active[periodic]]
                progress(int(np.maximum(0.0, expected - done[active[periodic]] * m - m).sum()))
            finished |= periodic
        if finished.any():
            _keep(state, {name: v[finished] for name, v in current.state().items()}, active[finished])
            keep = np.flatnonzero(~finished)
            if keep.size:
                current = current.take(keep)
            active = active[keep]
    simulated = done * period
    start_force = forcings[0].start_force(params)
    force, dforce = forcings[0].end_force(state, params)
    final_dt = dt.copy()
    partial = np.flatnonzero(rest > 0)
    if partial.size:
        # The rest of the duration: m steps of rest / m from the last period boundary.
        sub = {name: values[partial] for name, values in state.items()}
        group = [systems[k] for k in partial]
        short = rest[partial] / m
        energy.switch_step(sub, group, force[partial], dforce[partial], dt[partial], short)
        tail = Lanes(
            integrator,
            forcings[0],
            p,
            fp,
            lanes.pack(
                integrator, [forcings[k] for k in partial], group, frequency[partial], amplitude[partial], short
            ),
        )
        tail.set_rows(sub)
        tail.run(m, threads)
        progress(m * partial.size)
        _keep(state, tail.state(), partial)
        sub_params = tail.params()
        f_end, df_end = forcings[0].end_force(tail.state(), sub_params)
        force[partial], dforce[partial] = f_end, df_end
        final_dt[partial] = short
        simulated[partial] += rest[partial]
    out = energy.finish(state, systems, force, dforce, final_dt, start_force, dt_start=dt)
    out["dt"] = dt
    out["simulated_time"] = simulated
    return out


def _keep(state: dict[str, np.ndarray], rows: dict[str, np.ndarray], where: np.ndarray) -> None:
    for name, values in rows.items():
        state[name][where] = values
