"""Step size: automatic choice per case and the stability limit of explicit RK4.

``dt="auto"`` takes the largest step that resolves the forcing period with a
fixed number of steps for the method's order and keeps |lambda| dt below a
bound on every eigenvalue, then rounds the step count up to a preferred
number (R20 series) so that cases of nearby frequencies share a step and can
run in one batch.
"""

from __future__ import annotations

import math

import numpy as np

# Steps per forcing period. Measured on the seed study (300 s): RK4 at 64
# steps is within 3e-5 of the converged energies but its energy-balance
# residual is 4e-6, falling as dt^4; 128 steps and |lambda| dt <= 0.5 bring
# it to 3e-7. Newmark (second order) is within 3e-6 at 2048 steps; for
# "exact" only the fourth-order quadrature depends on dt (2e-6 at 64 steps).
STEPS_PER_PERIOD = {"rk4": 128, "exact": 64, "newmark": 2048}
# Largest |lambda| dt for explicit RK4 at "auto" (its real-axis limit is 2.785).
RK4_AUTO_LAMBDA_DT = 0.5
# Fewest steps per forcing period that an explicit dt may give: the energy
# integrals resolve one sign change of a point's power per step, and the
# powers change sign four times per period; 8 leaves a step to spare for each.
MIN_STEPS_PER_PERIOD = 8
R20 = (1.0, 1.12, 1.25, 1.4, 1.6, 1.8, 2.0, 2.24, 2.5, 2.8, 3.15, 3.55, 4.0, 4.5, 5.0, 5.6, 6.3, 7.1, 8.0, 9.0)


def rk4_amplification(z: np.ndarray) -> np.ndarray:
    return 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24


def rk4_max_stable_dt(eigenvalues: np.ndarray) -> float:
    """Largest dt with |R(lambda dt)| <= 1 for every eigenvalue (R: RK4's polynomial)."""
    lam = eigenvalues[np.abs(eigenvalues) > 1e-12 * max(np.abs(eigenvalues).max(), 1.0)]
    if lam.size == 0:
        return math.inf
    if np.any(lam.real > 0):
        return 0.0
    lo, hi = 0.0, 3.0 / np.abs(lam).max()
    # |R| <= 1 on an interval starting at 0 along each ray in the left half plane.
    while np.all(np.abs(rk4_amplification(hi * lam)) <= 1 + 1e-12):
        hi *= 2
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.all(np.abs(rk4_amplification(mid * lam)) <= 1 + 1e-12):
            lo = mid
        else:
            hi = mid
    return lo


def preferred_steps(n: float) -> int:
    """Round a step count up to the R20 preferred-number ladder.

    >>> preferred_steps(573_000), preferred_steps(1000), preferred_steps(1001)
    (630000, 1000, 1120)
    """
    if n <= 1:
        return 1
    decade = 10 ** math.floor(math.log10(n))
    for r in R20 + (10.0,):
        steps = round(r * decade)
        if steps >= n - 1e-9:
            return int(steps)
    raise AssertionError("unreachable")


def auto_steps(integrator: str, eigenvalues: np.ndarray, frequency: float, duration: float) -> int:
    dt = 1.0 / (frequency * STEPS_PER_PERIOD[integrator])
    if integrator == "rk4":
        dt = min(dt, RK4_AUTO_LAMBDA_DT / np.abs(eigenvalues).max())
    return preferred_steps(duration / dt)


def explicit_steps(dt: float, duration: float) -> int:
    """Step count for an explicit ``dt`` (the step used is duration / count)."""
    return max(1, math.ceil(duration / dt - 1e-9))
