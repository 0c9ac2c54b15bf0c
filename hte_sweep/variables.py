"""The registry of result variables: every variable of a results dataset, declared once.

Each :class:`Variable` gives its name, the dims it has after the grid dims,
dtype, units, a long name, the README's one-line meaning, its fill value
(what a case not computed yet holds), how it scales with the force
amplitude F0 and whether a failed case holds NaN. The empty results of the
engine, the dataset and store layout, the amplitude scaling of a sweep, the
analysis' check of a dataset and the README's schema table all read
:data:`VARIABLES`; :func:`validate` checks any dataset against it.

A variable with ``derive`` is computed from the others once the integrator
has run (``derive(results, block)``, ``block`` the
:class:`~hte_sweep.engine.CaseBlock` of the cases); one without is an
integrator's output.

>>> VARIABLES["work"].units, VARIABLES["work"].amplitude_power
('J', 2)
>>> VARIABLES["energy_point"].dims
('kind', 'point')
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import measures
from .cases import grid_dims_of

KINDS = ("inertia", "dissipation", "elasticity")

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_NOT_COMPUTED = -1
STATUS_CODES = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "the state became non-finite (unstable model or step); energies are NaN",
    STATUS_NOT_COMPUTED: "not computed yet",
}


@dataclass(frozen=True)
class Variable:
    """One result variable of the dataset schema (README, "Dataset schema")."""

    name: str
    dims: tuple[str, ...]  # after the grid dims (the fixed ones, then any scale dims)
    dtype: type
    units: str
    long_name: str
    description: str  # the README's "meaning"
    amplitude_power: int = 2  # the value scales as F0 ** amplitude_power (0: independent of F0)
    at_zero_force: float | None = None  # the value at F0 = 0 where scaling cannot give it
    nan_when_failed: bool = True
    derive: Callable | None = None  # derive(results, block) -> values, after the integrator

    @property
    def fill_value(self):
        return STATUS_NOT_COMPUTED if np.issubdtype(self.dtype, np.integer) else np.nan

    def shape(self, n_cases: int, sizes: dict[str, int]) -> tuple[int, ...]:
        """Shape of the flat results of ``n_cases`` cases, ``sizes`` the lengths of the extra dims."""
        return (n_cases,) + tuple(sizes[d] for d in self.dims)

    def attrs(self) -> dict[str, str]:
        return {"units": self.units, "long_name": self.long_name}


VARIABLES: dict[str, Variable] = {}


def register(variable: Variable) -> Variable:
    """Add ``variable`` to the registry (a name may be registered once)."""
    if variable.name in VARIABLES:
        raise ValueError(f"result variable {variable.name!r} is registered already")
    VARIABLES[variable.name] = variable
    return variable


def extra_sizes(n_point: int) -> dict[str, int]:
    """Lengths of the dims a variable may have beyond the grid dims."""
    return {"kind": len(KINDS), "point": n_point}


def empty_results(n_cases: int, n_point: int) -> dict[str, np.ndarray]:
    """Flat results of ``n_cases`` cases, every value "not computed"."""
    sizes = extra_sizes(n_point)
    return {v.name: np.full(v.shape(n_cases, sizes), v.fill_value, dtype=v.dtype) for v in VARIABLES.values()}


def validate(ds, names=None) -> None:
    """Check that ``ds`` holds the variables ``names`` (default: all) as the registry declares them.

    Raises ValueError naming the first variable that is missing or has other
    dims, dtype or units.

    >>> import xarray as xr
    >>> validate(xr.Dataset(), ["energy"])
    Traceback (most recent call last):
    ...
    ValueError: energy: missing (energy of the direction, J)
    """
    grid_dims = grid_dims_of(ds)
    for name in names if names is not None else VARIABLES:
        var = VARIABLES[name]
        if name not in ds.data_vars:
            raise ValueError(f"{name}: missing ({var.long_name}, {var.units})")
        got = ds[name]
        if got.dims != grid_dims + var.dims:
            raise ValueError(f"{name}: dims {got.dims}, expected {grid_dims + var.dims}")
        if got.dtype != var.dtype:
            raise ValueError(f"{name}: dtype {got.dtype}, expected {np.dtype(var.dtype)}")
        if got.attrs.get("units") != var.units:
            raise ValueError(f"{name}: units {got.attrs.get('units')!r}, expected {var.units!r}")


def schema_table() -> str:
    """The README's table of variables, from the registry.

    >>> print(schema_table().splitlines()[2])
    | `energy` | grid dims, `kind` | J | E_INE, E_DIS, E_ELA of the direction (sum over its points) |
    """
    lines = ["| variable | dims | units | meaning |", "|---|---|---|---|"]
    for v in VARIABLES.values():
        dims = ", ".join(["grid dims"] + [f"`{d}`" for d in v.dims])
        lines.append(f"| `{v.name}` | {dims} | {v.units} | {v.description} |")
    return "\n".join(lines)


def scale_to_amplitude(variable: Variable, values: np.ndarray, factor: np.ndarray,
                       zero_force: np.ndarray) -> np.ndarray:
    """``values`` at a reference amplitude, at amplitudes ``factor`` times it (broadcasting)."""
    if variable.amplitude_power == 0:
        scaled = np.broadcast_to(values, np.broadcast_shapes(values.shape, factor.shape)).copy()
    else:
        scaled = values * factor ** variable.amplitude_power
    if variable.at_zero_force is not None:
        scaled[np.broadcast_to(zero_force, scaled.shape)] = variable.at_zero_force
    return scaled


def _energy(results, block):
    return np.nansum(results["energy_point"], axis=-1)


def _balance_residual(results, block):
    work = results["work"]
    with np.errstate(invalid="ignore", divide="ignore"):
        residual = (work - results["dissipated"] - results["stored_energy"]) / np.abs(work)
    return np.where(work == 0, 0.0, residual)


register(Variable("energy", ("kind",), np.float64, "J", "energy of the direction",
                  "E_INE, E_DIS, E_ELA of the direction (sum over its points)", derive=_energy))
register(Variable("energy_point", ("kind", "point"), np.float64, "J", "energy per point of reduction",
                  "INE_i, DIS_i, ELA_i per point"))
register(Variable("input_energy", (), np.float64, "J", "energy input |F v_tool| integrated over time",
                  "integral of \\|F v_tool\\|"))
register(Variable("work", (), np.float64, "J", "signed work of the force on the tool",
                  "signed work of F on the tool, integral of F v_tool"))
register(Variable("dissipated", (), np.float64, "J", "energy dissipated in all dampers",
                  "energy dissipated in all dampers"))
register(Variable("stored_energy", (), np.float64, "J", "kinetic plus elastic energy stored at the end",
                  "kinetic plus elastic energy at the end of the run"))
register(Variable("balance_residual", (), np.float64, "1", "(work - dissipated - stored) / work",
                  "(work - dissipated - stored_energy) / work: the integration's own error check",
                  amplitude_power=0, at_zero_force=0.0, derive=_balance_residual))
# Vibration measures of the periodic steady state, from each case's phasors (hte_sweep.measures):
# independent of the integrator, so a failed integration leaves them as they are.
register(Variable("tool_acceleration_rms", (), np.float64, "m/s^2", "rms acceleration of the tool point",
                  "rms acceleration of the tool point in the steady state", amplitude_power=1,
                  nan_when_failed=False, derive=measures.derive_tool_acceleration_rms))
register(Variable("weighted_acceleration", (), np.float64, "m/s^2",
                  "ISO 5349-1 W_h-weighted rms acceleration a_hw of the tool point",
                  "a_hw: the same acceleration weighted with ISO 5349-1 W_h (see \"Vibration measures\")",
                  amplitude_power=1, nan_when_failed=False, derive=measures.derive_weighted_acceleration))
register(Variable("absorbed_power", (), np.float64, "W", "mean power absorbed in all dampers in the steady state",
                  "mean power dissipated in all the dampers in the steady state (= the mean power of the force)",
                  nan_when_failed=False, derive=measures.derive_absorbed_power))
register(Variable("dt", (), np.float64, "s", "time step used", "time step used (NaN for `harmonic`)",
                  amplitude_power=0, nan_when_failed=False))
register(Variable("simulated_time", (), np.float64, "s", "time simulated",
                  "time simulated from rest: the duration, or less where the periodic steady state was "
                  "extrapolated (NaN for `harmonic`)", amplitude_power=0, nan_when_failed=False))
register(Variable("status", (), np.int8, "1", "case status code",
                  "0 ok; 1 the state became non-finite (energies NaN); -1 not computed yet "
                  "(an interrupted sweep)", amplitude_power=0, nan_when_failed=False))
