"""Stationary random response: expected energy rates from the frequency response, times the duration.

Internal: not part of the public API (see :mod:`hte_sweep`).

The counterpart of ``harmonic`` for a stationary Gaussian force of one-sided
PSD S_F (the ``random`` forcing kind). With G(f) = D^-1 e_force the
receptance, D = K - w^2 M + i w C, every coordinate is zero-mean Gaussian:
sigma_u^2 = int S_F |G|^2 df, sigma_v^2 = int S_F w^2 |G|^2 df,
sigma_a^2 = int S_F w^4 |G|^2 df. For zero-mean jointly Gaussian x, y of
correlation rho, E|x y| = (2 sigma_x sigma_y / pi)(sqrt(1 - rho^2) + rho asin rho),
and in a stationary response E[a_i v_i] = E[u_i v_i] = 0, so per point

- INE rate = 2 M_ii sigma_a sigma_v / pi,
- DIS rate = C_ii sigma_v^2,
- ELA rate = 2 K_ii sigma_u sigma_v / pi;

the absorbed power is P = int S_F Re(V_f / F) df (f the force point, where
the force does its work), and the input rate E|F v_f| takes rho = P /
(sigma_F sigma_vf). Energies are the rates times the duration: the
expected values of a long record, without the start-up transient. The
integrals are Gauss-Legendre quadratures on pieces of the spectrum
(:meth:`~hte_sweep.engine.forcing.random.Spectrum.quadrature`).
"""

from __future__ import annotations

import math

import numpy as np

from hte_sweep.engine.integrators.base import SteadyState
from hte_sweep.engine.integrators.harmonic import Harmonic, never_settles


def receptance(system, f: np.ndarray) -> np.ndarray:
    """G (frequencies, points): the response of every point per unit force at the force point."""
    omega = 2 * np.pi * np.asarray(f, dtype=float)
    dynamic = (
        system.stiffness[None]
        - omega[:, None, None] ** 2 * np.diag(system.mass)[None]
        + 1j * omega[:, None, None] * system.damping[None]
    )
    load = np.zeros((len(omega), system.n_points, 1), dtype=complex)
    load[:, system.force_point, 0] = 1.0
    return np.linalg.solve(dynamic, load)[..., 0]


def mean_abs_product(sx, sy, rho):
    """E|x y| of zero-mean jointly Gaussian x, y with standard deviations ``sx``, ``sy`` and correlation ``rho``.

    >>> round(float(mean_abs_product(1.0, 1.0, 1.0)), 12)  # E x^2
    1.0
    >>> round(float(mean_abs_product(1.0, 1.0, 0.0)), 6)  # 2 / pi
    0.63662
    """
    rho = np.clip(rho, -1.0, 1.0)
    return 2.0 * sx * sy / math.pi * (np.sqrt(1.0 - rho * rho) + rho * np.arcsin(rho))


class Spectral(SteadyState):
    name = "spectral"
    summary = (
        "expected values under a stationary Gaussian force (`random` forcing) in closed form from the "
        "frequency response: rates times the duration, no start-up transient"
    )
    forces = "random"
    seconds_per_case = 2e-3

    def energies(self, system, forcing, frequency, amplitude, duration):
        if never_settles(system):
            return Harmonic.no_steady_state(system)
        f, weight = forcing.spectrum().quadrature()
        weight = weight * (amplitude * amplitude)
        g = receptance(system, f)
        if not np.all(np.isfinite(g)):
            return Harmonic.no_steady_state(system)
        omega = 2 * np.pi * f
        g2 = (g * g.conj()).real
        var_u = weight @ g2
        var_v = weight @ (omega[:, None] ** 2 * g2)
        var_a = weight @ (omega[:, None] ** 4 * g2)
        su, sv, sa = np.sqrt(var_u), np.sqrt(var_v), np.sqrt(var_a)
        m, c, k = system.mass, np.diag(system.damping), np.diag(system.stiffness)
        rate_point = np.stack([2 * m * sa * sv / math.pi, c * var_v, 2 * k * su * sv / math.pi])
        fp = system.force_point
        velocity = 1j * omega[:, None] * g
        power = float(weight @ velocity[:, fp].real)
        sigma_f = math.sqrt(float(weight.sum()))
        rho = power / (sigma_f * sv[fp]) if sigma_f * sv[fp] > 0 else 0.0
        dissipated = float(weight @ np.einsum("qi,ij,qj->q", velocity.conj(), system.damping, velocity).real)
        return {
            "energy_point": rate_point * duration,
            "input_energy": float(mean_abs_product(sigma_f, sv[fp], rho)) * duration,
            "work": power * duration,
            "dissipated": dissipated * duration,
            "stored_energy": 0.0,
        }
