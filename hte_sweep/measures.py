"""Standard vibration measures beside Dobry's energies (docs/physics.md, section 8).

Internal: the module is not part of the public API, but :func:`wh`,
:func:`exposure`, :func:`daily_exposure` and :func:`impedance` are, as
``hte_sweep.wh``, ``hte_sweep.exposure``, ``hte_sweep.daily_exposure`` and
``hte_sweep.impedance`` (see :mod:`hte_sweep`).

* :func:`wh`: the hand-arm frequency weighting W_h of ISO 5349-1 (the
  ISO 8041-1 cascade of band limiting and weighting filters), complex;
* :func:`case_measures`: rms and W_h-weighted rms acceleration of the tool
  point and the mean absorbed power of many cases from their steady-state
  phasors, the derive functions of the result variables
  ``tool_acceleration_rms``, ``weighted_acceleration`` and ``absorbed_power``
  (:mod:`hte_sweep.variables`);
* :func:`exposure`: vibration total value a_hv, daily exposure A(8) and the
  hours to the action and limit values of Directive 2002/44/EC, from a
  results dataset;
* :func:`daily_exposure`: A(8) of a day of several operations;
* :func:`impedance`: the driving-point mechanical impedance (DPMI) and
  apparent mass of the hand-arm chains alone, at the tool point.

Phasors follow the physics reference: a force component is
Im(F_k e^{i w_k t}), every steady response x(t) = Im(X e^{i w t}).

>>> from hte_sweep.forcing import SINE
>>> from hte_sweep.models import builtin_library
>>> system = builtin_library().system("iso10068_2012_model2", "z", tool_mass=5.0)
>>> m = case_measures([system], [SINE], [30.0], [200.0])
>>> {name: round(float(value[0]), 3) for name, value in m.items()}
{'tool_acceleration_rms': 24.734, 'weighted_acceleration': 13.527, 'absorbed_power': 5.03}
>>> round(daily_exposure([(m["weighted_acceleration"][0], 0.5)]).a8, 2)
3.38
"""

from __future__ import annotations

import math
import numbers
import os
import weakref
from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .models import DIRECTIONS, assemble, library

# ISO 8041-1 W_h: corner frequencies [Hz] and quality factors.
WH_F1 = 10.0 ** 0.8              # band limiting, high pass
WH_F2 = 10.0 ** 3.1              # band limiting, low pass
WH_F3 = 100.0 / (2.0 * math.pi)  # weighting, acceleration-velocity transition
WH_F4 = 100.0 / (2.0 * math.pi)
WH_Q1 = WH_Q2 = 1.0 / math.sqrt(2.0)
WH_Q4 = 0.64

#: Directive 2002/44/EC, hand-arm vibration: exposure action and limit values, A(8) [m/s^2].
ACTION_VALUE = 2.5
LIMIT_VALUE = 5.0
#: The reference duration of A(8) [h].
REFERENCE_HOURS = 8.0

#: The per-case measures, in the order of the registry (:mod:`hte_sweep.variables`).
MEASURES = ("tool_acceleration_rms", "weighted_acceleration", "absorbed_power")
#: What :func:`exposure` gives.
EXPOSURE_VARIABLES = ("vibration_total_value", "daily_exposure", "hours_to_action_value", "hours_to_limit_value")


# --------------------------------------------------------------------------- input checks

def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _non_negative(value, where: str) -> float:
    if not _is_number(value) or not math.isfinite(float(value)):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    if value < 0:
        raise InputError(f"{where}: must be non-negative, got {value!r}")
    return float(value)


def _frequencies(frequency, where: str = "frequency") -> np.ndarray:
    """``frequency`` as a float array (any shape), every value positive and finite."""
    try:
        f = np.asarray(frequency, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where}: expected a number or an array of numbers [Hz], got {frequency!r}") from None
    if f.size == 0:
        raise InputError(f"{where}: no values given")
    bad = ~(np.isfinite(f) & (f > 0))
    if bad.any():
        value = float(f[bad].flat[0])
        raise InputError(f"{where}: must be positive and finite [Hz], got {value!r}")
    return f


def _hours(value, where: str = "hours") -> float:
    if not _is_number(value) or not math.isfinite(float(value)) or float(value) <= 0:
        raise InputError(f"{where}: must be a positive, finite number of hours, got {value!r}")
    return float(value)


# --------------------------------------------------------------------------- W_h

def wh(frequency):
    """The complex hand-arm weighting W_h(s) = H_h(s) H_l(s) H_t(s) at s = i 2 pi f.

    H_h = 1 / (1 + w1/(Q1 s) + (w1/s)^2) and H_l = 1 / (1 + s/(Q2 w2) + (s/w2)^2)
    limit the band (f1 = 10^0.8 Hz, f2 = 10^3.1 Hz, Q1 = Q2 = 1/sqrt(2));
    H_t = (1 + s/w3) / (1 + s/(Q4 w4) + (s/w4)^2) is the weighting proper
    (f3 = f4 = 100/(2 pi) Hz, Q4 = 0.64); wi = 2 pi fi (ISO 8041-1, ISO 5349-1).
    ``frequency`` [Hz] is a number (gives a complex number) or an array
    (gives a complex array of its shape); every value must be positive and finite.

    >>> round(abs(wh(500 / (2 * math.pi))), 4)   # ISO 8041-1 reference point, 500 rad/s
    0.202
    >>> w = wh([10.0, 100.0, 1000.0])
    >>> np.round(np.abs(w), 4), np.round(np.degrees(np.angle(w)), 1)
    (array([0.9514, 0.1602, 0.0135]), array([ 29.1, -86.1, -160.8]))
    >>> wh(0.0)
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: frequency: must be positive and finite [Hz], got 0.0
    """
    f = _frequencies(frequency)
    s = 2j * np.pi * f
    w1, w2, w3, w4 = (2.0 * np.pi * fi for fi in (WH_F1, WH_F2, WH_F3, WH_F4))
    h_h = 1.0 / (1.0 + w1 / (WH_Q1 * s) + (w1 / s) ** 2)
    h_l = 1.0 / (1.0 + s / (WH_Q2 * w2) + (s / w2) ** 2)
    h_t = (1.0 + s / w3) / (1.0 + s / (WH_Q4 * w4) + (s / w4) ** 2)
    w = h_h * h_l * h_t
    return complex(w) if w.ndim == 0 else w


def wh_squared(frequency: np.ndarray) -> np.ndarray:
    """|W_h(f)|^2 in real arithmetic: each section's |numerator|^2 / |denominator|^2.

    With x = f/f1, y = f/f2, z = f/f4 (f3 = f4): |H_h|^2 = x^4 / ((1 - x^2)^2 + x^2/Q1^2),
    |H_l|^2 = 1 / ((1 - y^2)^2 + y^2/Q2^2), |H_t|^2 = (1 + z^2) / ((1 - z^2)^2 + z^2/Q4^2).
    Only +, -, *, / on real arrays: every element is rounded the same way
    whatever the array it sits in, so the results of a case never depend on
    the other cases of its batch.

    >>> f = np.array([10.0, 79.577, 500.0])
    >>> bool(np.allclose(wh_squared(f), np.abs(wh(f)) ** 2, rtol=1e-14))
    True
    """
    x2 = (frequency / WH_F1) ** 2
    y2 = (frequency / WH_F2) ** 2
    z2 = (frequency / WH_F4) ** 2
    high = x2 * x2 / ((1.0 - x2) ** 2 + x2 / (WH_Q1 * WH_Q1))
    low = 1.0 / ((1.0 - y2) ** 2 + y2 / (WH_Q2 * WH_Q2))
    transition = (1.0 + z2) / ((1.0 - z2) ** 2 + z2 / (WH_Q4 * WH_Q4))
    return high * low * transition


# --------------------------------------------------------------------------- steady state

def _merged_components(forcing, frequency: float) -> list[tuple[float, float]]:
    """``[(omega, |F|^2)]`` of the forcing at unit amplitude, components of one frequency merged.

    Components at one frequency are one sinusoid: their phasors add before
    any rms or power is taken. Where the forcing is periodic, "one frequency"
    is one harmonic of its fundamental (as for the ``harmonic`` integrator);
    otherwise equal angular frequencies.
    """
    components = forcing.steady_components(frequency, 1.0)
    if len(components) == 1:
        ((omega, phasor),) = components
        return [(float(omega), phasor.real * phasor.real + phasor.imag * phasor.imag)]
    found = forcing.harmonics(frequency)
    keys = found[1] if found is not None else [omega for omega, _ in components]
    merged: dict = {}
    for key, (omega, phasor) in zip(keys, components):
        if key in merged:
            merged[key] = (merged[key][0], merged[key][1] + phasor)
        else:
            merged[key] = (float(omega), complex(phasor))
    return [(omega, phasor.real * phasor.real + phasor.imag * phasor.imag) for omega, phasor in merged.values()]


def _solve(dynamic: np.ndarray, load: np.ndarray) -> np.ndarray:
    """Solutions of a stack of systems; NaN for a singular one (an undamped chain at resonance)."""
    try:
        return np.linalg.solve(dynamic, load)
    except np.linalg.LinAlgError:
        out = np.full(load.shape, np.nan, dtype=complex)
        for k in range(len(dynamic)):
            try:
                out[k] = np.linalg.solve(dynamic[k], load[k])
            except np.linalg.LinAlgError:
                pass
        return out


def response_terms(system, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per angular frequency (1-D, > 0) for a unit force phasor at the force point of ``system``:
    the mean square tool-point acceleration, the same weighted with |W_h|^2, and the mean power
    absorbed in all the dampers.

    With the receptance column G = D^-1 e_force, D = K - w^2 M + i w C,
    these are w^4 |G_t|^2 / 2, |W_h(w / 2 pi)|^2 w^4 |G_t|^2 / 2 and
    w^2 sum_e c_e |G_i - G_j|^2 / 2 (G_j = 0 for an element to ground).
    Each matrix is solved on its own and everything after the solve is real
    arithmetic, so a value never depends on the other frequencies given.
    """
    n, m = system.n_points, len(omega)
    w2 = omega * omega
    dynamic = np.empty((m, n, n), dtype=complex)
    dynamic.real = system.stiffness[None] - w2[:, None, None] * np.diag(system.mass)[None]
    dynamic.imag = omega[:, None, None] * system.damping[None]
    load = np.zeros((m, n, 1), dtype=complex)
    load[:, system.force_point, 0] = 1.0
    g = _solve(dynamic, load)[..., 0]
    gr, gi = np.ascontiguousarray(g.real), np.ascontiguousarray(g.imag)
    t = system.tool_point
    acceleration = w2 * w2 * (gr[:, t] * gr[:, t] + gi[:, t] * gi[:, t]) / 2.0
    damper = np.zeros(m)
    for e in system.elements:
        if e.c == 0:
            continue
        dr = gr[:, e.i] - gr[:, e.j] if e.j >= 0 else gr[:, e.i]
        di = gi[:, e.i] - gi[:, e.j] if e.j >= 0 else gi[:, e.i]
        damper = damper + e.c * (dr * dr + di * di)
    damper[np.isnan(acceleration)] = np.nan   # no steady state, even without a damper to show it
    return acceleration, wh_squared(omega / (2.0 * np.pi)) * acceleration, w2 * damper / 2.0


def case_measures(systems, forcings, frequency, amplitude) -> dict[str, np.ndarray]:
    """The steady-state measures of many cases: ``{name: array}`` for the names of :data:`MEASURES`.

    Case n is ``systems[n]`` (an assembled :class:`~hte_sweep.models.System`;
    the force acts at its force point, the tool sits at its tool point)
    driven by ``forcings[n]`` (a :class:`~hte_sweep.forcing.Forcing`) at
    ``frequency[n]`` [Hz] with ``amplitude[n]`` (F0 [N]). Over the merged
    components k of the force (phasors F_k, velocity phasors V_k):

    * ``tool_acceleration_rms`` [m/s^2]: sqrt(sum_k |A_k,t|^2 / 2);
    * ``weighted_acceleration`` [m/s^2]: a_hw = sqrt(sum_k |W_h(f_k)|^2 |A_k,t|^2 / 2);
    * ``absorbed_power`` [W]: P = 1/2 sum_k Re(V_k^H C V_k), the mean power
      dissipated in all the dampers, equal to the mean power of the force.

    The phasors are those of ``forcing.steady_components(frequency, 1.0)``
    scaled by F0 (a force is F0 times its waveform, :mod:`hte_sweep.forcing.base`),
    so cases that differ in F0 alone share their solve. The sums over
    distinct frequencies are exact period means for harmonics of one
    fundamental and long-time means otherwise. Cost: one
    small complex solve per distinct (system, component frequency), shared
    by every forcing, amplitude and frequency that needs it (cases of one
    system are grouped by object identity, as the engine builds them), then
    a few array operations per case. A case's values depend only on the
    case, never on the others given with it.
    """
    frequency = np.asarray(frequency, dtype=float)
    amplitude = np.asarray(amplitude, dtype=float)
    n_cases = len(frequency)
    out = {name: np.full(n_cases, np.nan) for name in MEASURES}
    if n_cases == 0:
        return out
    # Distinct (system, forcing, frequency) keys, sorted by system: amplitudes share a key.
    rows = np.stack([np.fromiter(map(id, systems), np.int64, n_cases),
                     np.fromiter(map(id, forcings), np.int64, n_cases),
                     np.ascontiguousarray(frequency).view(np.int64)], axis=1)
    keys, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    per_key = {name: np.empty(len(keys)) for name in MEASURES}
    components: dict[tuple, list] = {}   # (forcing, frequency) -> its merged unit components
    starts = np.flatnonzero(np.r_[True, keys[1:, 0] != keys[:-1, 0]]).tolist()
    key_forcing, key_case, case_frequency = keys[:, 1].tolist(), first.tolist(), frequency.tolist()
    for lo, hi in zip(starts, starts[1:] + [len(keys)]):
        system = systems[key_case[lo]]
        owner, omegas, weights = [], [], []   # per merged component: key, w_k, |F_k|^2
        for k in range(lo, hi):
            n = key_case[k]
            key = (key_forcing[k], case_frequency[n])
            found = components.get(key)
            if found is None:
                found = components[key] = _merged_components(forcings[n], key[1])
            for omega, weight in found:
                owner.append(k - lo)
                omegas.append(omega)
                weights.append(weight)
        distinct, where = np.unique(np.asarray(omegas), return_inverse=True)
        weights = np.asarray(weights)
        for name, term in zip(MEASURES, response_terms(system, distinct)):
            # Sums over each key's components in their order, whatever the other keys.
            per_key[name][lo:hi] = np.bincount(owner, weights=weights * term[where], minlength=hi - lo)
    for name in MEASURES:
        values = per_key[name][inverse.ravel()]
        # A power beyond float64 (a force far beyond any tool's) is inf, without a warning:
        # the energies of such a case overflow too and its status says so.
        with np.errstate(over="ignore"):
            out[name] = amplitude * (amplitude * values) if name == "absorbed_power" else amplitude * np.sqrt(values)
    return out


_last_block: tuple = (None, None)   # (weak reference to a CaseBlock, its measures)


def block_measures(block) -> dict[str, np.ndarray]:
    """:func:`case_measures` of the cases of an engine's ``CaseBlock``, computed once per block.

    The three derive functions of the registry ask for the same block in
    turn; the last block's measures are kept (by a weak reference, so a
    block is never kept alive, and another block is never mistaken for it).
    """
    global _last_block
    ref, values = _last_block
    if ref is not None and ref() is block:
        return values
    cases = block.cases
    values = case_measures(block.systems, cases.forcing, cases.frequency, cases.amplitude)
    _last_block = (weakref.ref(block), values)
    return values


def derive_tool_acceleration_rms(results, block) -> np.ndarray:
    return block_measures(block)["tool_acceleration_rms"]


def derive_weighted_acceleration(results, block) -> np.ndarray:
    return block_measures(block)["weighted_acceleration"]


def derive_absorbed_power(results, block) -> np.ndarray:
    return block_measures(block)["absorbed_power"]


# --------------------------------------------------------------------------- exposure

def _is_lazy(array) -> bool:
    return type(array.data).__module__.split(".")[0] == "dask"


def exposure(ds, hours: float = REFERENCE_HOURS):
    """Vibration total value, daily exposure A(8) and hours to the action and limit values.

    ``ds`` is a results dataset (from ``simulate`` or a store, in memory or
    lazy), or any xarray Dataset with a variable ``weighted_acceleration``
    [m/s^2] (a_hw) whose ``direction`` dimension holds x, y and z (other
    directions are ignored). ``hours`` is the daily exposure time T [h].
    Returns a Dataset over the other dims (model, forcing, frequency,
    amplitude, tool_mass) with

    * ``vibration_total_value`` a_hv = sqrt(a_hwx^2 + a_hwy^2 + a_hwz^2) [m/s^2],
      which assumes that the tool drives all three directions at once, each
      with the force of its case (NaN where any of the three is NaN);
    * ``daily_exposure`` A(8) = a_hv sqrt(T / 8 h) [m/s^2];
    * ``hours_to_action_value``, ``hours_to_limit_value``: the exposure
      time at which A(8) reaches 2.5 and 5 m/s^2 (Directive 2002/44/EC),
      8 h (2.5 / a_hv)^2 and 8 h (5 / a_hv)^2 (infinite where a_hv = 0).

    A lazy dataset gives a lazy result.

    >>> import xarray as xr
    >>> ds = xr.Dataset({"weighted_acceleration": ("direction", [3.0, 4.0, 12.0])},
    ...                 coords={"direction": ["x", "y", "z"]})
    >>> out = exposure(ds, hours=2.0)
    >>> [round(out[name].item(), 4) for name in out.data_vars]
    [13.0, 6.5, 0.2959, 1.1834]
    >>> exposure(ds.sel(direction=["x", "z"]))
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: ds: weighted_acceleration has no direction 'y' (it has x, z); a_hv needs x, y and z
    """
    import xarray as xr

    if not isinstance(ds, xr.Dataset):
        raise InputError(f"ds: expected an xarray Dataset, got {type(ds).__name__}")
    hours = _hours(hours)
    name = "weighted_acceleration"
    if name not in ds.data_vars:
        have = ", ".join(map(str, ds.data_vars)) or "none"
        raise InputError(f"ds: no variable {name!r} (the W_h-weighted rms acceleration a_hw [m/s^2]); "
                         f"it has: {have}")
    a_hw = ds[name]
    if "direction" not in a_hw.dims:
        raise InputError(f"ds: {name} has no 'direction' dimension; its dims are {', '.join(map(str, a_hw.dims))}")
    present = [str(d) for d in a_hw["direction"].values]
    for d in DIRECTIONS:
        if present.count(d) != 1:
            have = "it has " + ", ".join(present) if present else "it has none"
            what = f"no direction {d!r}" if d not in present else f"direction {d!r} {present.count(d)} times"
            raise InputError(f"ds: {name} has {what} ({have}); a_hv needs x, y and z")
    xyz = a_hw.sel(direction=list(DIRECTIONS))
    if not _is_lazy(xyz) and bool((xyz < 0).any()):
        raise InputError(f"ds: {name} has negative values; an rms acceleration is >= 0")
    a_hv = np.sqrt((xyz ** 2).sum("direction", skipna=False))
    with np.errstate(divide="ignore"):
        to_action = REFERENCE_HOURS * (ACTION_VALUE / a_hv) ** 2
        to_limit = REFERENCE_HOURS * (LIMIT_VALUE / a_hv) ** 2
    out = xr.Dataset({
        "vibration_total_value": a_hv.assign_attrs(
            units="m/s^2", long_name="vibration total value a_hv = sqrt(a_hwx^2 + a_hwy^2 + a_hwz^2)"),
        "daily_exposure": (a_hv * math.sqrt(hours / REFERENCE_HOURS)).assign_attrs(
            units="m/s^2", long_name=f"daily vibration exposure A(8) for {hours:g} h a day"),
        "hours_to_action_value": to_action.assign_attrs(
            units="h", long_name=f"daily exposure time at which A(8) reaches the action value "
                                 f"{ACTION_VALUE:g} m/s^2"),
        "hours_to_limit_value": to_limit.assign_attrs(
            units="h", long_name=f"daily exposure time at which A(8) reaches the limit value "
                                 f"{LIMIT_VALUE:g} m/s^2"),
    })
    out.attrs.update(exposure_hours=hours, action_value=ACTION_VALUE, limit_value=LIMIT_VALUE,
                     values_source="Directive 2002/44/EC, hand-arm vibration",
                     assumption="a_hv: the tool drives x, y and z at once, each direction with the force of its case")
    return out


@dataclass(frozen=True)
class DailyExposure:
    """A(8) of a day of operations: the total and each operation's partial exposure [m/s^2]."""

    a8: float
    partial: tuple[float, ...]
    hours: float

    @property
    def exceeds_action_value(self) -> bool:
        return self.a8 > ACTION_VALUE

    @property
    def exceeds_limit_value(self) -> bool:
        return self.a8 > LIMIT_VALUE


def daily_exposure(operations) -> DailyExposure:
    """Daily exposure A(8) of several operations, each (a_hv [m/s^2], hours).

    A_i(8) = a_i sqrt(T_i / 8 h) per operation and
    A(8) = sqrt(sum_i a_i^2 T_i / 8 h) = sqrt(sum_i A_i(8)^2) for the day
    (ISO 5349-1). ``hours`` of the result is sum_i T_i, at most 24.
    Errors name the operation by its 0-based index and the field.

    >>> day = daily_exposure([(4.0, 2.0), (8.0, 0.5), (2.0, 4.0)])
    >>> round(day.a8, 4), day.partial[:2], day.hours
    (3.1623, (2.0, 2.0), 6.5)
    >>> day.exceeds_action_value, day.exceeds_limit_value
    (True, False)
    >>> daily_exposure([(4.0, 2.0), (8.0, -0.5)])
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: operations[1].hours: must be a positive, finite number of hours, got -0.5
    """
    if isinstance(operations, (str, bytes)) or not hasattr(operations, "__len__"):
        raise InputError(f"operations: expected a list of (a_hv [m/s^2], hours), got {operations!r}")
    if len(operations) == 0:
        raise InputError("operations: empty; give at least one (a_hv [m/s^2], hours)")
    partial, total_hours = [], 0.0
    for i, op in enumerate(operations):
        try:
            a_hv, hours = op
        except (TypeError, ValueError):
            raise InputError(f"operations[{i}]: expected (a_hv [m/s^2], hours), got {op!r}") from None
        a_hv = _non_negative(a_hv, f"operations[{i}].a_hv")
        hours = _hours(hours, f"operations[{i}].hours")
        partial.append(a_hv * math.sqrt(hours / REFERENCE_HOURS))
        total_hours += hours
    if total_hours > 24.0:
        raise InputError(f"operations: the hours add up to {total_hours:g}, more than a day (24 h)")
    return DailyExposure(math.sqrt(math.fsum(p * p for p in partial)), tuple(partial), total_hours)


# --------------------------------------------------------------------------- DPMI

def _names(value, where: str) -> list[str]:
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

    >>> from hte_sweep.models import builtin_library
    >>> system = builtin_library().system("iso10068_2012_model1", "x", tool_mass=0.0)
    >>> np.round(driving_point_impedance(system, 1, [1e-3, 30.0]), 2)   # a damper as f -> 0
    array([202.6  -0.64j,  50.89+75.55j])
    """
    n = system.n_points
    if isinstance(point, bool) or not isinstance(point, numbers.Integral) or not 0 <= point < n:
        raise InputError(f"point: expected a point index 0..{n - 1}, got {point!r}")
    f = np.atleast_1d(_frequencies(frequency))
    if f.ndim != 1:
        raise InputError(f"frequency: expected a number or a 1-D array, got shape {f.shape}")
    w = 2.0 * np.pi * f
    dynamic = (system.stiffness[None] - w[:, None, None] ** 2 * np.diag(system.mass)[None]
               + 1j * w[:, None, None] * system.damping[None])
    unit = np.zeros((len(w), n, 1), dtype=complex)
    unit[:, point, 0] = 1.0
    receptance = _solve(dynamic, unit)[:, point, 0]
    return 1.0 / (1j * w * receptance)


def impedance(models=("iso10068_2012_model1", "iso10068_2012_model2"), directions=DIRECTIONS,
              frequency=None, model_files=()):
    """DPMI and apparent mass of the hand-arm chains alone, over (model, direction, frequency).

    For each chain with no tool (tool mass 0), at its tool point t (whose
    mass may be several masses summed, e.g. m3 + m4 of ISO 10068 model 2),
    with D = K - w^2 M + i w C:

    * ``impedance`` Z = F / v = 1 / (i w [D^-1]_tt) [N s/m], complex;
    * ``impedance_magnitude`` |Z| [N s/m] and ``impedance_phase`` arg Z [degrees];
    * ``apparent_mass`` F / a = Z / (i w) [kg], complex, and ``apparent_mass_magnitude`` [kg].

    ``models`` and ``directions`` are names or lists of names (built-in
    models, or models of ``model_files``); ``frequency`` [Hz] a number or a
    1-D array of positive values (default: 200 values from 10 to 500 Hz,
    log-spaced, the range ISO 10068:2012 states its models for).

    >>> ds = impedance(["iso10068_2012_model1", "iso10068_2012_model2"], "z", [10.0, 100.0])
    >>> ds.impedance_magnitude.round(2).values
    array([[[131.94, 164.84]],
    <BLANKLINE>
           [[131.05, 161.63]]])
    >>> ds.impedance_phase.round(1).values.ravel().tolist()
    [23.2, -1.8, 21.0, -2.2]
    """
    import xarray as xr

    models = _names(models, "models")
    directions = _names(directions, "directions")
    f = np.geomspace(10.0, 500.0, 200) if frequency is None else np.atleast_1d(_frequencies(frequency))
    if f.ndim != 1:
        raise InputError(f"frequency: expected a number or a 1-D array, got shape {f.shape}")
    if isinstance(model_files, (str, os.PathLike)):
        model_files = [model_files]
    lib = library(model_files)
    z = np.empty((len(models), len(directions), len(f)), dtype=complex)
    for i, model in enumerate(models):
        for j, direction in enumerate(directions):
            chain = lib.chain(model, direction)   # ValueError naming an unknown model or direction
            z[i, j] = driving_point_impedance(assemble(chain, 0.0), chain.tool_point, f)
    iw = 1j * 2.0 * np.pi * f
    m_app = z / iw
    dims = ("model", "direction", "frequency")
    return xr.Dataset(
        {
            "impedance": (dims, z, {"units": "N s/m", "long_name": "driving-point mechanical impedance F/v"}),
            "impedance_magnitude": (dims, np.abs(z), {"units": "N s/m", "long_name": "|DPMI|"}),
            "impedance_phase": (dims, np.degrees(np.angle(z)),
                                {"units": "degree", "long_name": "phase of the DPMI (of F relative to v)"}),
            "apparent_mass": (dims, m_app, {"units": "kg", "long_name": "apparent mass F/a = Z/(i w)"}),
            "apparent_mass_magnitude": (dims, np.abs(m_app), {"units": "kg", "long_name": "|apparent mass|"}),
        },
        coords={
            "model": ("model", np.array(models, dtype=object), {"long_name": "hand-arm model"}),
            "direction": ("direction", np.array(directions, dtype=object), {"long_name": "direction of vibration"}),
            "frequency": ("frequency", f, {"units": "Hz", "long_name": "frequency"}),
        },
        attrs={"description": "hand-arm chain alone (no tool mass), force and velocity at the tool point"},
    )
