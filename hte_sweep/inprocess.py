"""``simulate``: the in-process Python entry point for notebooks and tests.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import shutil

import numpy as np
import xarray as xr

from hte_sweep.engine import integrators
from hte_sweep.engine.forcing import is_one_definition
from hte_sweep.results.compute import compute
from hte_sweep.results.dataset import dataset_attrs, to_dataset
from hte_sweep.study import build as study
from hte_sweep.study import schema
from hte_sweep.study.cases import one_value, one_value_dims, scale_dim, squeezed
from hte_sweep.study.models import DIRECTIONS
from hte_sweep.study.schema import BUILTIN_MODELS


def simulate(
    models=BUILTIN_MODELS,
    directions=DIRECTIONS,
    frequency=30.0,
    amplitude=200.0,
    tool_mass=5.0,
    duration: float = 300.0,
    settle: float = 0.0,
    integrator: str = integrators.DEFAULT,
    dt="auto",
    model_files=(),
    forcing=None,
    steady_state: str = "auto",
    parameters=None,
    check_stability: bool = True,
    glove=None,
    threads: int | None = None,
    progress: bool = False,
) -> xr.Dataset:
    """Energies of every combination of the grid arguments, as a labelled dataset.

    Each grid argument takes a scalar or a list; the result is their full
    Cartesian product with the dims model, direction, forcing, frequency,
    amplitude, tool_mass (docs/schema.md), but that an argument given as one
    value (a name, a number; a ``forcing`` of one definition or None) is a
    scalar coordinate instead of a dim, as ``sel`` of one value makes it. ``forcing`` maps
    waveform names to definitions, as the config key does (README,
    "Waveforms"), or is one definition, named "custom"; by default every
    case is driven by F0 sin(2 pi f t), the waveform "sine". With
    ``steady_state="auto"`` a case stops stepping once it is periodic and
    its remaining whole periods are added (README, "Periodic steady state");
    "off" steps through the whole duration. ``parameters`` maps keys
    ``COEF``, ``MODEL:COEF`` or ``MODEL:DIRECTION:COEF`` (coefficient names as
    ``hte-sweep models`` lists them) to scale factors, a number or a list;
    each key becomes a dim ``scale_<key>`` (``:`` written ``__``) after
    ``tool_mass``, 1.0 being the model's own value (README, "Coefficient
    scales and sensitivity"). ``check_stability=False`` lets an explicit
    ``dt`` outside the integrator's stability region run (its diverging
    cases get a status), as the config key does. ``glove`` maps glove names to
    ``{"stiffness": N/m, "damping": N s/m, "mass": kg, "contact": "single" or "split"}``
    (mass 0 and a single contact unless given), or is one such glove, named
    "glove": each is a value of a dim ``glove`` after ``tool_mass``, the bare
    hand ``none`` first; a glove joins the tool's handle, a point of its own
    of ``tool_mass`` on which the force acts, to the hand (docs/gloves.md). The arguments but
    ``threads`` and ``progress`` are the study keys of
    :mod:`hte_sweep.study.schema`. Runs in this process on ``threads`` threads
    (default: all cores); ``progress=True`` shows a bar of the case-steps
    done (in a notebook or on a terminal).

    >>> ds = simulate(models="iso10068_2012_model1", directions="z", duration=1.0,
    ...               integrator="harmonic")
    >>> ds.energy.dims, ds.frequency.item()
    (('kind',), 30.0)
    >>> ds.energy.sel(kind="dissipation").item() > 0
    True
    >>> ds = simulate(models="iso10068_2012_model1", directions="z", duration=1.0, integrator="harmonic",
    ...               parameters={"k2": [1.0, 1.3]})
    >>> ds.energy.dims, ds.scale_k2.attrs["unscaled_value"]
    (('scale_k2', 'kind'), 50000.0)
    >>> simulate(models=["iso10068_2012_model1"], directions="z", frequency=[30.0, 60.0],
    ...          integrator="harmonic").energy.dims
    ('model', 'frequency', 'kind')
    """
    models, directions = one_value(models), one_value(directions)  # a 0-d array as its value
    frequency, amplitude, tool_mass = one_value(frequency), one_value(amplitude), one_value(tool_mass)
    spec = study.build(**schema.arguments("simulate", locals()), single_forcing=True)
    spec.warn()
    if progress:
        from tqdm.auto import tqdm

        with tqdm(
            total=int(np.ceil(spec.work).sum()),
            unit="case-steps",
            unit_scale=True,
            desc="simulate",
            ncols=None if shutil.get_terminal_size().columns else 80,
        ) as bar:
            results = compute(spec, threads=threads, progress=bar.update)
            bar.n = bar.total  # the expected work is an estimate: end the bar full
            bar.refresh()
    else:
        results = compute(spec, threads=threads)
    attrs = dataset_attrs(
        spec.integrator.name, spec.duration, spec.grid, dt_setting=str(spec.dt), steady_state=spec.steady_state
    )
    note = spec.dt_note()
    if note:
        attrs["dt_note"] = note
    return squeezed(to_dataset(spec.grid, results, attrs), scalar_arguments(locals()))


def scalar_arguments(arguments: dict) -> list[str]:
    """The grid dims of ``simulate``'s scalar arguments: a model, a direction, a frequency, an
    amplitude or a tool mass given as one value, a ``forcing`` that is one waveform (or None), and
    the scale dim of each ``parameters`` key given one number."""
    names = {"model": "models", "direction": "directions", "frequency": "frequency"}
    names |= {"amplitude": "amplitude", "tool_mass": "tool_mass"}
    dims = one_value_dims({dim: arguments[name] for dim, name in names.items()})
    if is_one_definition(arguments["forcing"]):
        dims.append("forcing")
    parameters = arguments["parameters"] or {}
    return dims + one_value_dims({scale_dim(key): value for key, value in parameters.items()})
