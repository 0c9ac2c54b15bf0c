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
:class:`~hte_sweep.results.compute.CaseBlock` of the cases); one without is an
integrator's output.

>>> VARIABLES["work"].units, VARIABLES["work"].amplitude_power
('J', 2)
>>> VARIABLES["energy_point"].dims
('kind', 'point')
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from hte_sweep.engine.status import (
    STATUS_NO_STEADY_STATE,
    STATUS_NONFINITE,
    STATUS_NOT_COMPUTED,
    STATUS_OK,
    STATUS_RESIDUAL,
)
from hte_sweep.errors import InputError
from hte_sweep.results import measures
from hte_sweep.study.cases import grid_dims_of, on_grid_dims

KINDS = ("inertia", "dissipation", "elasticity")

# |balance_residual| above this is not a solution. The defaults keep it below 1e-6; the
# coarsest explicit dt allowed keeps stable runs of the built-in models at 8-1000 Hz below
# 2.5e-4 (rk4), 7e-5 (newmark) and 7e-6 (exact); a diverging run exceeds it by far.
BALANCE_RESIDUAL_BOUND = 0.1
STATUS_CODES = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "the state became non-finite (unstable model or step, or a force too large for "
    "float64); energies are NaN",
    STATUS_RESIDUAL: f"the energy balance residual exceeds {BALANCE_RESIDUAL_BOUND:g} in magnitude (the "
    "integration diverged or its step is far too coarse); the numbers are kept, not to be "
    "trusted",
    STATUS_NO_STEADY_STATE: "no steady state: the chain has a mode that never decays (undamped, or free to "
    "drift or to settle at an offset that a spring sees), so that its motion from rest "
    "never settles, or the dynamic stiffness K - w^2 M + i w C is singular to working "
    "precision; energies are NaN",
    STATUS_NOT_COMPUTED: "not computed yet",
}
# The codes as CF flags (flag_values / flag_meanings of ``status``): one word each.
STATUS_FLAGS = {
    STATUS_NOT_COMPUTED: "not_computed",
    STATUS_OK: "ok",
    STATUS_NONFINITE: "non_finite",
    STATUS_RESIDUAL: "diverged",
    STATUS_NO_STEADY_STATE: "no_steady_state",
}
# The same in a few words, for notes and summaries.
STATUS_BRIEF = {
    STATUS_NONFINITE: "non-finite: unstable model or step",
    STATUS_RESIDUAL: f"energy balance residual above {BALANCE_RESIDUAL_BOUND:g}: diverged",
    STATUS_NO_STEADY_STATE: "no steady state: a mode that never decays",
    STATUS_NOT_COMPUTED: "not computed yet",
}
BLANKED_STATUSES = (STATUS_NONFINITE, STATUS_NO_STEADY_STATE)  # whose energies are NaN


@dataclass(frozen=True)
class Variable:
    """One result variable of the dataset schema (README, "Dataset schema")."""

    name: str
    dims: tuple[str, ...]  # after the grid dims (the fixed ones, then any scale dims)
    dtype: type
    units: str
    long_name: str  # short, a name rather than a formula (CF)
    description: str  # the README's "meaning", with the formula if there is one; also the attribute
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

    def attrs(self) -> dict:
        """The variable's attributes: units, long_name and description, and for ``status`` its CF flags."""
        attrs: dict[str, Any] = {
            "units": self.units,
            "long_name": self.long_name,
            "description": self.description.replace("`", "").replace("\\|", "|"),
        }
        if self.name == "status":
            codes = sorted(STATUS_FLAGS)
            attrs["flag_values"] = codes  # a list, as a zarr store keeps it (JSON); netCDF export casts to int8
            attrs["flag_meanings"] = " ".join(STATUS_FLAGS[c] for c in codes)
        return attrs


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


@on_grid_dims
def validate(ds, names=None) -> None:
    """Check that ``ds`` holds the variables ``names`` (default: all) as the registry declares them.

    Raises ValueError naming the first variable that is missing or has other
    dims, dtype or units.

    >>> import xarray as xr
    >>> validate(xr.Dataset(), ["energy"])
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: energy: missing (energy of the direction per kind, J)
    """
    grid_dims = grid_dims_of(ds)
    for name in names if names is not None else VARIABLES:
        var = VARIABLES[name]
        if name not in ds.data_vars:
            raise InputError(f"{name}: missing ({var.long_name}, {var.units})")
        got = ds[name]
        if got.dims != grid_dims + var.dims:
            raise InputError(f"{name}: dims {got.dims}, expected {grid_dims + var.dims}")
        if got.dtype != var.dtype:
            raise InputError(f"{name}: dtype {got.dtype}, expected {np.dtype(var.dtype)}")
        if got.attrs.get("units") != var.units:
            raise InputError(f"{name}: units {got.attrs.get('units')!r}, expected {var.units!r}")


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


def scale_to_amplitude(
    variable: Variable, values: np.ndarray, factor: np.ndarray, zero_force: np.ndarray
) -> np.ndarray:
    """``values`` at a reference amplitude, at amplitudes ``factor`` times it (broadcasting).

    Where ``factor ** power`` over- or underflows but the scaled value itself
    does not, the factor is applied one power at a time. A scaled value can
    still be non-finite (a true value beyond float64); :func:`scaled_nonfinite`
    finds those cases, which a sweep computes directly instead.

    >>> energy = VARIABLES["work"]
    >>> scale_to_amplitude(energy, np.array([1e-300]), np.array([1e200]), np.array([False])).tolist()
    [1e+100]
    """
    if variable.amplitude_power == 0:
        scaled = np.broadcast_to(values, np.broadcast_shapes(values.shape, factor.shape)).copy()
    else:
        with np.errstate(over="ignore", under="ignore", invalid="ignore"):
            scaled = values * factor**variable.amplitude_power
            lost = ~np.isfinite(scaled) | ((scaled == 0) & (values != 0) & (factor != 0))
            if np.any(lost):
                stepwise = values
                for _ in range(variable.amplitude_power):
                    stepwise = stepwise * factor
                scaled = np.where(lost, stepwise, scaled)
    if variable.at_zero_force is not None:
        scaled[np.broadcast_to(zero_force, scaled.shape)] = variable.at_zero_force
    return scaled


def case_status(results: dict[str, np.ndarray]) -> np.ndarray:
    """The status of every case of flat ``results``, once the derived variables are in.

    A failure code that the integrator has set already (e.g. no steady state)
    stands; otherwise a case is non-finite if a variable checked for it
    (``nan_when_failed``, not per point) is not finite, else failed on its
    energy balance if abs(balance_residual) > :data:`BALANCE_RESIDUAL_BOUND`, else ok.
    """
    n_cases = len(results["status"])
    finite = np.ones(n_cases, dtype=bool)
    for var in VARIABLES.values():
        if var.nan_when_failed and "point" not in var.dims:
            finite &= np.all(np.isfinite(results[var.name].reshape(n_cases, -1)), axis=1)
    with np.errstate(invalid="ignore"):
        diverged = np.abs(results["balance_residual"]) > BALANCE_RESIDUAL_BOUND
    status = np.where(~finite, STATUS_NONFINITE, np.where(diverged, STATUS_RESIDUAL, STATUS_OK))
    preset = np.asarray(results["status"])
    return np.where(preset > STATUS_OK, preset, status).astype(np.int8)


# Force amplitudes [N] at which the kernels run a case as it is: their energy sums multiply several
# quantities of order F^2 (one division per step for all the sums), which over- or underflows
# well outside this range (the built-in models at 10-500 Hz lose digits or fail below 1e-24 N and
# above 1e34 N). A case whose force F0 a_max (a_max its waveform's largest component amplitude)
# is beyond it is run at a force of 1 N and its results scaled by the square, as amplitude
# scaling does: exact for these linear models, and bitwise unchanged within the range.
KERNEL_AMPLITUDES = (1e-15, 1e15)


def kernel_amplitude(amplitude: np.ndarray, peak=1.0) -> np.ndarray:
    """The amplitude F0 at which a kernel runs each case of waveform ``peak`` (:meth:`Forcing.peak`): its
    own, or the one of a force of 1 N where F0 ``peak`` is outside :data:`KERNEL_AMPLITUDES`.

    >>> kernel_amplitude(np.array([200.0, 1e20, 200.0]), np.array([1.0, 1.0, 1e300])).tolist()
    [200.0, 1.0, 1e-300]
    """
    amplitude = np.asarray(amplitude, dtype=float)
    peak = np.asarray(peak, dtype=float)
    peak = np.where(np.isfinite(peak) & (peak > 0), peak, 1.0)
    low, high = KERNEL_AMPLITUDES
    with np.errstate(over="ignore", under="ignore"):
        force = amplitude * peak
    return np.where((amplitude == 0) | ((force >= low) & (force <= high)), amplitude, 1.0 / peak)


def from_kernel_amplitude(out: dict[str, np.ndarray], amplitude: np.ndarray, peak=1.0) -> dict[str, np.ndarray]:
    """Integrator outputs ``out`` (case axis first) of cases run at :func:`kernel_amplitude`, at ``amplitude``."""
    amplitude = np.asarray(amplitude, dtype=float)
    kernel = kernel_amplitude(amplitude, peak)
    with np.errstate(over="ignore", under="ignore"):
        factor = np.divide(amplitude, kernel, out=np.ones_like(amplitude), where=kernel != amplitude)
    if np.all(factor == 1.0):
        return out
    scaled = {}
    for name, values in out.items():
        values = np.asarray(values)
        f = factor.reshape((-1,) + (1,) * (values.ndim - 1))
        scaled[name] = np.where(
            f == 1.0, values, scale_to_amplitude(VARIABLES[name], values, f, np.zeros_like(f, bool))
        )
    return scaled


def scaled_nonfinite(results: dict[str, np.ndarray]) -> np.ndarray:
    """Cases of scaled ``results`` (grid-shaped, the amplitude axis in place) that scaling left with a
    non-finite value although their status counts them computed: they must be computed directly."""
    status = results["status"]
    bad = np.zeros(status.shape, dtype=bool)
    for var in VARIABLES.values():  # as case_status checks them
        if var.nan_when_failed and var.amplitude_power and "point" not in var.dims:
            bad |= ~np.all(np.isfinite(results[var.name].reshape(status.shape + (-1,))), axis=-1)
    return bad & ~np.isin(status, BLANKED_STATUSES)


def _energy(results, block):
    return np.nansum(results["energy_point"], axis=-1)


def _balance_residual(results, block):
    # Relative to the absolute work: the signed work is about 0 over whole periods of an undamped
    # chain, whose balance then holds with nothing to divide by.
    work, scale = results["work"], results["input_energy"]
    with np.errstate(invalid="ignore", divide="ignore"):
        residual = (work - results["dissipated"] - results["stored_energy"]) / scale
    return np.where(scale == 0, 0.0, residual)


register(
    Variable(
        "energy",
        ("kind",),
        np.float64,
        "J",
        "energy of the direction per kind",
        "E_INE, E_DIS, E_ELA of the direction (sum over its points)",
        derive=_energy,
    )
)
register(
    Variable(
        "energy_point",
        ("kind", "point"),
        np.float64,
        "J",
        "energy per kind and point of reduction",
        "INE_i, DIS_i, ELA_i per point",
    )
)
register(
    Variable(
        "input_energy",
        (),
        np.float64,
        "J",
        "absolute work of the force on the tool",
        "integral of \\|F v_tool\\| dt (not the sum of the three kinds of energy)",
    )
)
register(
    Variable(
        "work",
        (),
        np.float64,
        "J",
        "signed work of the force on the tool",
        "signed work of F on the tool, integral of F v_tool dt",
    )
)
register(
    Variable("dissipated", (), np.float64, "J", "energy dissipated in all dampers", "energy dissipated in all dampers")
)
register(
    Variable(
        "stored_energy",
        (),
        np.float64,
        "J",
        "energy stored at the end",
        "kinetic plus elastic energy at the end of the run",
    )
)
register(
    Variable(
        "balance_residual",
        (),
        np.float64,
        "1",
        "relative residual of the energy balance",
        "(work - dissipated - stored_energy) / input_energy: the integration's own error check",
        amplitude_power=0,
        at_zero_force=0.0,
        derive=_balance_residual,
    )
)
# Vibration measures of the periodic steady state, from each case's phasors (hte_sweep.results.measures):
# independent of the integrator, so a failed integration leaves them as they are.
register(
    Variable(
        "tool_acceleration_rms",
        (),
        np.float64,
        "m/s^2",
        "rms acceleration of the tool point",
        "rms acceleration of the tool point in the steady state",
        amplitude_power=1,
        nan_when_failed=False,
        derive=measures.derive_tool_acceleration_rms,
    )
)
register(
    Variable(
        "weighted_acceleration",
        (),
        np.float64,
        "m/s^2",
        "weighted rms acceleration of the tool point",
        'a_hw: the same acceleration weighted with ISO 5349-1 W_h (see "Vibration measures")',
        amplitude_power=1,
        nan_when_failed=False,
        derive=measures.derive_weighted_acceleration,
    )
)
register(
    Variable(
        "absorbed_power",
        (),
        np.float64,
        "W",
        "mean absorbed power",
        "mean power dissipated in all the dampers in the steady state (= the mean power of the force)",
        nan_when_failed=False,
        derive=measures.derive_absorbed_power,
    )
)
register(
    Variable(
        "dt",
        (),
        np.float64,
        "s",
        "time step",
        "time step used (NaN for `harmonic`)",
        amplitude_power=0,
        nan_when_failed=False,
    )
)
register(
    Variable(
        "simulated_time",
        (),
        np.float64,
        "s",
        "time simulated",
        "time simulated from rest: the duration, or less where the periodic steady state was "
        "extrapolated (NaN for `harmonic`)",
        amplitude_power=0,
        nan_when_failed=False,
    )
)
register(
    Variable(
        "status",
        (),
        np.int8,
        "1",
        "case status",
        "0 ok; 1 the state became non-finite (energies NaN); 2 \\|balance_residual\\| above 0.1 "
        "(diverged); 3 no steady state (`harmonic`: a mode that never decays; energies NaN); -1 not "
        "computed yet (an interrupted sweep); CF flags in flag_values and flag_meanings",
        amplitude_power=0,
        nan_when_failed=False,
    )
)
