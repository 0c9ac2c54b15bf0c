"""The motion of one case over time: u, v, a, the force, each point's powers and cumulative energies.

Internal: not part of the public API (see :mod:`hte_sweep`); :func:`trace` is exported there.

The trace comes from the kernels the sweeps use, stepped exactly as
``simulate(..., steady_state="off")`` steps the case (the same calls, the
same restarts), and stopped every ``every`` steps to read the state and the
sums; its last cumulative energies are therefore those of the case.

>>> import hte_sweep
>>> tr = hte_sweep.trace("iso10068_2012_model1", "z", frequency=30.0, duration=0.5, every=64)
>>> tr.cumulative_energy.dims, tr.sizes["time"]
(('time', 'kind', 'point'), 31)
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from hte_sweep.engine.integrators import SteadyState
from hte_sweep.engine.kernels import energy, lanes
from hte_sweep.engine.names import labels
from hte_sweep.engine.periodic import OFF_CHUNK_PERIODS, whole_periods
from hte_sweep.errors import InputError, argument
from hte_sweep.results.dataset import provenance
from hte_sweep.results.variables import KINDS
from hte_sweep.study import build as studies
from hte_sweep.study import schema
from hte_sweep.study.gloves import BARE_HAND

# Most bytes of a trace's arrays, checked before anything is computed: 1 GiB holds 4.6 million samples of
# a 3-point model (232 bytes each), every step of rk4 at 30 Hz for some 1,200 s.
MAX_TRACE_BYTES = 1 << 30


REPORT_SAMPLES = 256  # samples between progress reports


def values_per_sample(p: int) -> int:
    """The numbers of one sample on ``p`` points: time, u, v, a, the force, 3 powers and 3 energies per point."""
    return 2 + 9 * p


def sample_count(stages, every: int) -> int:
    """The samples of a trace of ``stages`` ``(dt, steps, steps per call)``: one at t = 0 and one at
    the end of every ``every`` steps of each call (as :func:`_segments` cuts them)."""
    count = 1
    for _, total, call in stages:
        calls, rest = divmod(total, call)
        count += calls * -(-call // every) + -(-rest // every)
    return count


def _size(n: float) -> str:
    return f"{n / 2**30:.3g} GiB" if n >= 2**30 else f"{n / 2**20:.3g} MiB"


def _check_size(stages, every: int, p: int, duration: float) -> int:
    """The sample count, or an InputError if the trace's arrays would exceed :data:`MAX_TRACE_BYTES`."""
    count = sample_count(stages, every)
    per_sample = 8 * values_per_sample(p)
    if count * per_sample <= MAX_TRACE_BYTES:
        return count
    most = MAX_TRACE_BYTES // per_sample
    shorter = duration * (most - 1) / (count - 1)
    unit = 10.0 ** (math.floor(math.log10(shorter)) - 1)
    fix = f"a duration of at most {math.floor(shorter / unit) * unit:g} s"  # two digits, rounded down
    longest = max(call for _, _, call in stages)
    if sample_count(stages, longest) <= most:
        low, high = every, longest  # the fewest steps between samples that fit: the count falls as every grows
        while low + 1 < high:
            mid = (low + high) // 2
            low, high = (mid, high) if sample_count(stages, mid) > most else (low, mid)
        fix = f"a larger {argument('every')} (at least {high}) or {fix}"
    raise InputError(
        "every",
        f"{duration:g} s sampled every {every} step{'s' if every != 1 else ''} of {stages[0][0]:.3g} s gives "
        f"{count:,} samples of {values_per_sample(p)} numbers, {_size(count * per_sample)}; a trace holds at "
        f"most {_size(MAX_TRACE_BYTES)}: use {fix}",
    )


def _segments(total: int, call: int, every: int):
    """``(n_start, n_steps)`` of the kernel calls: calls of ``call`` steps (each from step 0), cut
    into samples every ``every`` steps."""
    done = 0
    while done < total:
        length = min(call, total - done)
        k = 0
        while k < length:
            step = min(every, length - k)
            yield k, step
            k += step
        done += length


def trace(
    model: str,
    direction: str,
    frequency: float = 30.0,
    amplitude: float = 200.0,
    tool_mass: float = 5.0,
    duration: float = 1.0,
    integrator: str = "rk4",
    dt="auto",
    forcing=None,
    model_files=(),
    every: int = 16,
    parameters=None,
    check_stability: bool = True,
    glove=None,
    realisation: int = 0,
    window: tuple[float | None, float | None] | None = None,
    progress=None,
) -> xr.Dataset:
    """One case's trajectory, sampled every ``every`` steps (and at the end), as a dataset over
    ``time``: ``u``, ``v``, ``a`` (point), ``force``, ``power`` (kind, point: M_ii a_i v_i,
    C_ii v_i^2, K_ii u_i v_i) and ``cumulative_energy`` (kind, point: INE_i, DIS_i, ELA_i so far).

    The arguments are those of ``simulate`` for a single case; ``forcing`` is one waveform and
    ``parameters`` maps each scale key to one scale factor; ``glove`` is one glove (a mapping of
    ``stiffness``, ``damping`` and optionally ``mass`` and ``contact``, or one name mapped to it),
    traced instead of the bare hand: then the handle is the last point. A random force is traced in
    its record ``realisation`` (0, 1, ...; the same record as a study's realisation of that number).
    ``window`` = (start, end) [s] keeps the samples within it (either None: open), the case
    still run from rest; ``progress(steps done, steps in all)``, if given, is told as it runs. The
    arguments but ``every``, ``realisation``, ``window`` and ``progress`` are the study keys of
    :mod:`hte_sweep.study.schema`.

    A sample holds 2 + 9 p numbers of 8 bytes (p points); a trace whose samples would take more than
    :data:`MAX_TRACE_BYTES` (1 GiB) is refused before anything is computed, with the smallest ``every``
    and the longest duration that fit.
    """
    keys = schema.arguments("trace", locals())
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise InputError(f"every: expected a whole number of steps >= 1, got {every!r}")
    spec = studies.build(**keys, single_forcing=True, steady_state="off")
    gloves = spec.grid.gloves[1:]  # the bare hand first
    if len(gloves) > 1:
        raise InputError(f"glove: a trace takes one glove, got {len(gloves)}: {', '.join(n for n, _ in gloves)}")
    records = max(1, spec.grid.realisations.size)
    if spec.grid.size != (1 + len(gloves)) * records:
        raise InputError(f"parameters: a trace takes one scale factor per key, got {parameters!r}")
    if (
        isinstance(realisation, bool)
        or not isinstance(realisation, (int, np.integer))
        or not 0 <= realisation < records
    ):
        raise InputError(f"realisation: expected a record number from 0 to {records - 1}, got {realisation!r}")
    case = len(gloves) * records  # the glove's case, or the one case (its first record)
    if isinstance(spec.integrator, SteadyState):
        raise InputError(f"integrator: {spec.integrator.name} has no time steps to trace; use a time-stepping one")
    spec.warn()
    (case_forcing,) = spec.grid.forcings
    case_forcing = case_forcing.realisation(int(realisation))
    scales = dict(spec.grid.case_scales(model, direction, spec.cases([case]).scales[0]))
    glove_name = gloves[0][0] if gloves else BARE_HAND
    system = spec.system(model, direction, glove_name, float(tool_mass), scales)
    plan = spec.case_plan([case])
    method, p, fp = spec.integrator, system.n_points, system.force_point
    m = int(plan.period_steps[0])
    if m:
        period = float(plan.period[0])
        whole, rest = whole_periods(spec.duration, period)
        stages = [(period / m, whole * m, OFF_CHUNK_PERIODS * m)]
        if rest > 0:
            stages.append((rest / m, m, m))
    else:
        n_steps = int(plan.steps[0])
        stages = [(spec.duration / n_steps, n_steps, n_steps)]
    count = _check_size(stages, every, p, spec.duration)
    run = lanes.Lanes(
        method,
        case_forcing,
        p,
        fp,
        lanes.pack(method, case_forcing, [system], frequency, amplitude, stages[0][0]),
        forcings=[case_forcing],
    )
    start_force = case_forcing.start_force(run.params())
    # Filled in place: a list of per-sample arrays took some 7 times the bytes of its numbers.
    samples = {
        "u": np.empty((count, p)),
        "v": np.empty((count, p)),
        "a": np.empty((count, p)),
        "force": np.empty(count),
        "power": np.empty((count, len(KINDS), p)),
        "cumulative_energy": np.empty((count, len(KINDS), p)),
    }
    times, t, i = np.empty(count), 0.0, 0
    done, steps_in_all = 0, sum(total for _, total, _ in stages)
    _sample(run, system, stages[0][0], stages[0][0], start_force, samples, 0)
    times[0] = 0.0
    for k, (h, total, call) in enumerate(stages):
        if k:
            # The duration's partial last period, in shorter steps from the period boundary.
            state = run.state()
            force, dforce = case_forcing.end_force(state, run.params())
            energy.switch_step(state, [system], force, dforce, stages[k - 1][0], h)
            run = lanes.Lanes(
                method,
                case_forcing,
                p,
                fp,
                lanes.pack(method, case_forcing, [system], frequency, amplitude, h),
                forcings=[case_forcing],
            )
            run.set_rows(state)
        for n_start, n in _segments(total, call, every):
            run.run(n, 1, n_start)
            t += n * h
            i += 1
            _sample(run, system, h, stages[0][0], start_force, samples, i)
            times[i] = t
            done += n
            if progress is not None and (i % REPORT_SAMPLES == 0 or done == steps_in_all):
                progress(done, steps_in_all)
    assert i + 1 == count, (i + 1, count)  # sample_count() counts as _segments() cuts
    ds = _dataset(spec, system, times, samples, model, direction)
    if spec.grid.realisations.size:
        ds.attrs["realisation"] = int(realisation)
    if window is not None:
        start, end = window
        if start is not None and end is not None and not start < end:
            raise InputError(f"window: the start must be before the end, got {start:g}:{end:g}")
        ds = ds.sel(time=slice(start, end))
        if ds.sizes["time"] == 0:
            raise InputError(f"window: no sample between {start}:{end} s of a trace of {spec.duration:g} s")
    g = gloves[0][1] if gloves else None
    if g is not None:
        ds.attrs.update(
            glove=glove_name,
            glove_stiffness=g.stiffness,
            glove_damping=g.damping,
            glove_mass=g.mass,
            glove_contact=g.contact,
        )
    return ds


def _sample(run: lanes.Lanes, system, h: float, h_start: float, start_force, samples: dict, i: int) -> None:
    """Write the sample of the lanes' state into row ``i`` of ``samples``."""
    state = run.state()
    force, dforce = run.forcing.end_force(state, run.params())
    sums = energy.finish(state, [system], force, dforce, h, start_force, dt_start=h_start)
    p = system.n_points
    u, v, a = (np.array([state[f"{q}{k}"][0] for k in range(p)]) for q in "uva")
    samples["u"][i], samples["v"][i], samples["a"][i] = u, v, a
    samples["force"][i] = force[0]
    samples["power"][i] = [system.mass * a * v, np.diag(system.damping) * v**2, np.diag(system.stiffness) * u * v]
    samples["cumulative_energy"][i] = sums["energy_point"][0]


def _dataset(spec, system, times, samples, model, direction) -> xr.Dataset:
    point = np.arange(1, system.n_points + 1)
    ds = xr.Dataset(
        {
            "u": (("time", "point"), samples["u"], {"units": "m", "long_name": "displacement"}),
            "v": (("time", "point"), samples["v"], {"units": "m/s", "long_name": "velocity"}),
            "a": (("time", "point"), samples["a"], {"units": "m/s^2", "long_name": "acceleration"}),
            "force": (("time",), samples["force"], {"units": "N", "long_name": "force on the force point"}),
            "power": (
                ("time", "kind", "point"),
                samples["power"],
                {
                    "units": "W",
                    "long_name": "power per point",
                    "description": "M_ii a_i v_i, C_ii v_i^2, K_ii u_i v_i (signed)",
                },
            ),
            "cumulative_energy": (
                ("time", "kind", "point"),
                samples["cumulative_energy"],
                {"units": "J", "long_name": "energy per point so far", "description": "INE_i, DIS_i, ELA_i from t = 0"},
            ),
        },
        coords={
            "time": ("time", times, {"units": "s", "long_name": "time"}),
            "kind": ("kind", labels(KINDS)),
            "point": ("point", point, {"long_name": "point of reduction"}),
        },
        attrs={
            **provenance("hte-sweep trace of one case"),
            "model": model,
            "direction": direction,
            "frequency": float(spec.grid.frequency[0]),
            "amplitude": float(spec.grid.amplitude[0]),
            "tool_mass": float(spec.grid.tool_mass[0]),
            "forcing": spec.grid.forcings[0].name,
            "forcing_kind": next(iter(spec.grid.forcings[0].definition())),
            "integrator": spec.integrator.name,
            "duration": spec.duration,
            **{
                f"scale {key}": float(axis.factors[0, q])
                for axis in spec.grid.scales
                for q, key in enumerate(axis.keys)
            },
        },
    )
    return ds
