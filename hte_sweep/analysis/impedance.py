"""The driving-point mechanical impedance (DPMI) and apparent mass of the bare hand-arm chains.

Internal: the module is not part of the public API, but :func:`impedance` is,
as ``hte_sweep.impedance`` (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import numbers
import os

import numpy as np

from hte_sweep.engine.names import labels
from hte_sweep.errors import InputError
from hte_sweep.results.dataset import provenance
from hte_sweep.results.measures import solve_stack
from hte_sweep.study.cases import one_value, one_value_dims, squeezed
from hte_sweep.study.checks import check_frequencies
from hte_sweep.study.models import DIRECTIONS, assemble, library

# The frequencies [Hz] that impedance and fit take, far beyond ISO 10068's 10-500 Hz either way: within
# them w^2 M and K / w^2 of the apparent mass stay within float64 for the coefficients of a hand.
FREQUENCY_RANGE = (1e-3, 1e6)


def check_frequency_range(f: np.ndarray, where: str = "frequency") -> np.ndarray:
    """``f`` [Hz] (checked positive and finite) if every value lies within :data:`FREQUENCY_RANGE`."""
    low, high = FREQUENCY_RANGE
    outside = (f < low) | (f > high)
    if np.any(outside):
        raise InputError(f"{where}: must be within {low:g} to {high:g} Hz, got {float(f[outside].flat[0]):g}")
    return f


def check_names(value, where: str) -> list[str]:
    names = [value] if isinstance(value, str) else value
    if not hasattr(names, "__iter__"):
        raise InputError(f"{where}: expected a name or a list of names, got {value!r}")
    names = list(names)
    if not names:
        raise InputError(f"{where}: empty")
    for name in names:
        if not isinstance(name, str):
            raise InputError(f"{where}: expected names, got {name!r}")
    duplicate = next((n for n in names if names.count(n) > 1), None)
    if duplicate is not None:
        raise InputError(f"{where}: {duplicate!r} given twice")
    return names


def driving_point_impedance(system, point: int, frequency) -> np.ndarray:
    """Complex Z(f) = F / v [N s/m] at ``point`` (0-based) of an assembled system: 1 / (i w [D^-1]_pp).

    D = K - w^2 M + i w C; ``frequency`` [Hz] is a number or a 1-D array.

    >>> from hte_sweep.study.models import builtin_library
    >>> system = builtin_library().system("iso10068_2012_model1", "x", tool_mass=0.0)
    >>> np.round(driving_point_impedance(system, 1, [1e-3, 30.0]), 2)   # a damper as f -> 0
    array([202.6  -0.64j,  50.89+75.55j])
    """
    n = system.n_points
    if isinstance(point, bool) or not isinstance(point, numbers.Integral) or not 0 <= point < n:
        raise InputError(f"point: expected a point index 0..{n - 1}, got {point!r}")
    f = np.atleast_1d(check_frequencies(frequency))
    if f.ndim != 1:
        raise InputError(f"frequency: expected a number or a 1-D array, got shape {f.shape}")
    w = 2.0 * np.pi * f
    dynamic = (
        system.stiffness[None]
        - w[:, None, None] ** 2 * np.diag(system.mass)[None]
        + 1j * w[:, None, None] * system.damping[None]
    )
    unit = np.zeros((len(w), n, 1), dtype=complex)
    unit[:, point, 0] = 1.0
    receptance = solve_stack(dynamic, unit)[:, point, 0]
    return 1.0 / (1j * w * receptance)


def impedance(
    models=("iso10068_2012_model1", "iso10068_2012_model2"), directions=DIRECTIONS, frequency=None, model_files=()
):
    """DPMI and apparent mass of the hand-arm chains alone, over (model, direction, frequency).

    For each chain with no tool (tool mass 0), at its tool point t (whose
    mass may be several masses summed, e.g. m3 + m4 of ISO 10068 model 2),
    with D = K - w^2 M + i w C:

    * ``impedance`` Z = F / v = 1 / (i w [D^-1]_tt) [N s/m], complex;
    * ``impedance_magnitude`` |Z| [N s/m] and ``impedance_phase`` arg Z [degrees];
    * ``apparent_mass`` F / a = Z / (i w) [kg], complex, and ``apparent_mass_magnitude`` [kg].

    ``models`` and ``directions`` are names or lists of names (built-in
    models, or models of ``model_files``; one name is a scalar coordinate,
    a list a dim); ``frequency`` [Hz] a number (a scalar coordinate) or a
    1-D array of values within :data:`FREQUENCY_RANGE`, 0.001 to 1e6 Hz (default: 200 values from 10 to 500 Hz,
    log-spaced, the range ISO 10068:2012 states its models for).

    >>> ds = impedance(["iso10068_2012_model1", "iso10068_2012_model2"], "z", [10.0, 100.0])
    >>> ds.impedance_magnitude.dims  # "z", one direction: a scalar coordinate
    ('model', 'frequency')
    >>> ds.impedance_magnitude.round(2).values
    array([[131.94, 164.84],
           [131.05, 161.63]])
    >>> ds.impedance_phase.round(1).values.ravel().tolist()
    [23.2, -1.8, 21.0, -2.2]
    """
    import xarray as xr

    scalar = one_value_dims({"model": models, "direction": directions, "frequency": frequency})
    models, directions, frequency = one_value(models), one_value(directions), one_value(frequency)
    models = check_names(models, "models")
    directions = check_names(directions, "directions")
    f = np.geomspace(10.0, 500.0, 200) if frequency is None else np.atleast_1d(check_frequencies(frequency))
    if f.ndim != 1:
        raise InputError(f"frequency: expected a number or a 1-D array, got shape {f.shape}")
    check_frequency_range(f)
    if isinstance(model_files, (str, os.PathLike)):
        model_files = [model_files]
    lib = library(model_files)
    z = np.empty((len(models), len(directions), len(f)), dtype=complex)
    iw = 1j * 2.0 * np.pi * f
    for i, model in enumerate(models):
        for j, direction in enumerate(directions):
            chain = lib.chain(model, direction)  # ValueError naming an unknown model or direction
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                z[i, j] = driving_point_impedance(assemble(chain, 0.0), chain.tool_point, f)
                finite = np.isfinite(z[i, j]) & np.isfinite(z[i, j] / iw) & (z[i, j] != 0)
            if not np.all(finite):  # a model file's coefficients far from a hand's
                raise InputError(
                    f"frequency: at {float(f[~finite][0]):g} Hz the impedance or apparent mass of model {model}, "
                    f"direction {direction} is beyond float64; choose frequencies nearer the model's resonances"
                )
    m_app = z / iw
    dims = ("model", "direction", "frequency")
    ds = xr.Dataset(
        {
            "impedance": (dims, z, {"units": "N s/m", "long_name": "driving-point mechanical impedance F/v"}),
            "impedance_magnitude": (dims, np.abs(z), {"units": "N s/m", "long_name": "|DPMI|"}),
            "impedance_phase": (
                dims,
                np.degrees(np.angle(z)),
                {"units": "degree", "long_name": "phase of the DPMI (of F relative to v)"},
            ),
            "apparent_mass": (dims, m_app, {"units": "kg", "long_name": "apparent mass F/a = Z/(i w)"}),
            "apparent_mass_magnitude": (dims, np.abs(m_app), {"units": "kg", "long_name": "|apparent mass|"}),
        },
        coords={
            "model": ("model", labels(models), {"long_name": "hand-arm model"}),
            "direction": ("direction", labels(directions), {"long_name": "direction of vibration"}),
            "frequency": ("frequency", f, {"units": "Hz", "long_name": "frequency"}),
        },
        attrs=provenance(
            "hte-sweep driving-point mechanical impedance",
            description="hand-arm chain alone (no tool mass), force and velocity at the tool point",
        ),
    )
    return squeezed(ds, scalar)
