"""Per-case vibration measures beside Dobry's energies (docs/physics.md, section 8).

Internal: the module is not part of the public API, but :func:`wh` is, as
``hte_sweep.wh`` (see :mod:`hte_sweep`).

* :func:`wh`: the hand-arm frequency weighting W_h of ISO 5349-1 (the
  ISO 8041-1 cascade of band limiting and weighting filters), complex;
* :func:`case_measures`: rms and W_h-weighted rms acceleration of the tool
  point and the mean absorbed power of many cases from their steady-state
  phasors, the derive functions of the result variables
  ``tool_acceleration_rms``, ``weighted_acceleration`` and ``absorbed_power``
  (:mod:`hte_sweep.results.variables`).

The exposure measures built on these are in :mod:`hte_sweep.analysis.exposure`,
the impedance of the bare chains in :mod:`hte_sweep.analysis.impedance`.

Phasors follow the physics reference: a force component is
Im(F_k e^{i w_k t}), every steady response x(t) = Im(X e^{i w t}).

>>> from hte_sweep.engine.forcing import SINE
>>> from hte_sweep.study.models import builtin_library
>>> system = builtin_library().system("iso10068_2012_model2", "z", tool_mass=5.0)
>>> m = case_measures([system], [SINE], [30.0], [200.0])
>>> {name: round(float(value[0]), 3) for name, value in m.items()}
{'tool_acceleration_rms': 24.734, 'weighted_acceleration': 13.527, 'absorbed_power': 5.03}
"""

from __future__ import annotations

import math
import weakref

import numpy as np

from hte_sweep.study.checks import check_frequencies

# ISO 8041-1 W_h: corner frequencies [Hz] and quality factors.
WH_F1 = 10.0**0.8  # band limiting, high pass
WH_F2 = 10.0**3.1  # band limiting, low pass
WH_F3 = 100.0 / (2.0 * math.pi)  # weighting, acceleration-velocity transition
WH_F4 = 100.0 / (2.0 * math.pi)
WH_Q1 = WH_Q2 = 1.0 / math.sqrt(2.0)
WH_Q4 = 0.64

#: The per-case measures, in the order of the registry (:mod:`hte_sweep.results.variables`).
MEASURES = ("tool_acceleration_rms", "weighted_acceleration", "absorbed_power")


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
    f = check_frequencies(frequency)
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


def solve_stack(dynamic: np.ndarray, load: np.ndarray) -> np.ndarray:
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
    g = solve_stack(dynamic, load)[..., 0]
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
    damper[np.isnan(acceleration)] = np.nan  # no steady state, even without a damper to show it
    return acceleration, wh_squared(omega / (2.0 * np.pi)) * acceleration, w2 * damper / 2.0


def case_measures(systems, forcings, frequency, amplitude) -> dict[str, np.ndarray]:
    """The steady-state measures of many cases: ``{name: array}`` for the names of :data:`MEASURES`.

    Case n is ``systems[n]`` (an assembled :class:`~hte_sweep.study.models.System`;
    the force acts at its force point, the tool sits at its tool point)
    driven by ``forcings[n]`` (a :class:`~hte_sweep.engine.forcing.Forcing`) at
    ``frequency[n]`` [Hz] with ``amplitude[n]`` (F0 [N]). Over the merged
    components k of the force (phasors F_k, velocity phasors V_k):

    * ``tool_acceleration_rms`` [m/s^2]: sqrt(sum_k |A_k,t|^2 / 2);
    * ``weighted_acceleration`` [m/s^2]: a_hw = sqrt(sum_k |W_h(f_k)|^2 |A_k,t|^2 / 2);
    * ``absorbed_power`` [W]: P = 1/2 sum_k Re(V_k^H C V_k), the mean power
      dissipated in all the dampers, equal to the mean power of the force.

    The lines are those of ``forcing.lines(frequency)``
    scaled by F0 (a force is F0 times its waveform, :mod:`hte_sweep.engine.forcing.base`),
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
    rows = np.stack(
        [
            np.fromiter(map(id, systems), np.int64, n_cases),
            np.fromiter(map(id, forcings), np.int64, n_cases),
            np.ascontiguousarray(frequency).view(np.int64),
        ],
        axis=1,
    )
    keys, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    per_key = {name: np.empty(len(keys)) for name in MEASURES}
    components: dict[tuple, list] = {}  # (forcing, frequency) -> its merged unit components
    starts = np.flatnonzero(np.r_[True, keys[1:, 0] != keys[:-1, 0]]).tolist()
    key_forcing, key_case, case_frequency = keys[:, 1].tolist(), first.tolist(), frequency.tolist()
    for lo, hi in zip(starts, starts[1:] + [len(keys)]):
        system = systems[key_case[lo]]
        owner, omegas, weights = [], [], []  # per merged component: key, w_k, |F_k|^2
        for k in range(lo, hi):
            n = key_case[k]
            key = (key_forcing[k], case_frequency[n])
            found = components.get(key)
            if found is None:
                found = components[key] = forcings[n].lines(key[1])
            owner.append(np.full(len(found[0]), k - lo))
            omegas.append(found[0])
            weights.append(found[1])
        distinct, where = np.unique(np.concatenate(omegas), return_inverse=True)
        squared = np.concatenate(weights)
        owners = np.concatenate(owner)
        for name, term in zip(MEASURES, response_terms(system, distinct)):
            # Sums over each key's components in their order, whatever the other keys.
            per_key[name][lo:hi] = np.bincount(owners, weights=squared * term[where], minlength=hi - lo)
    for name in MEASURES:
        values = per_key[name][inverse.ravel()]
        # A power beyond float64 (a force far beyond any tool's) is inf, without a warning:
        # the energies of such a case overflow too and its status says so.
        with np.errstate(over="ignore"):
            out[name] = amplitude * (amplitude * values) if name == "absorbed_power" else amplitude * np.sqrt(values)
    return out


_last_block: tuple = (None, None)  # (weak reference to a CaseBlock, its measures)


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
