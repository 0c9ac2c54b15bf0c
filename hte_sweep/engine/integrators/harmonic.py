"""Steady state: period-mean powers times the duration, no transient.

Internal: not part of the public API (see :mod:`hte_sweep`).

With Z = K - w^2 M + i w C the steady response is u(t) = Im(U e^{iwt}),
U = Z^-1 F0 e_force. A chain with a mode that the force excites and that
never decays reaches no steady state from rest, and the energies of this
one would be far from those of the motion: an undamped mode (its free
oscillation goes on beside the forced one), a chain free to drift (no
spring nor damper to ground along a rigid motion), or one that settles at
an offset that a spring's elastic energy sees (no spring to ground, a
damper only). Such a case, and one where Z is singular to working
precision (an undamped model at one of its natural frequencies), gets
status 3 (:data:`~hte_sweep.engine.status.STATUS_NO_STEADY_STATE`) and NaN
energies; the other cases are computed as usual. For two sinusoids of phasors X, Y the period mean of
|x y| is |X||Y| (sin a + cos a (pi/2 - a)) / pi with a the angle between them.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from hte_sweep.engine.integrators.base import SteadyState
from hte_sweep.engine.status import STATUS_NO_STEADY_STATE
from hte_sweep.errors import InputError

# Z = K - w^2 M + i w C with a larger condition number does not determine the phasors to six
# significant digits (their relative error is about cond(Z) times the float64 epsilon, 2.2e-16):
# an undamped model at, or within rounding of, one of its natural frequencies.
MAX_CONDITION = 1e9
MAX_OMEGA_SQUARED = 1e300  # leaves w^2 M room below the float64 limit of 1.8e308 for any mass
# A mode decays when -Re(lambda) exceeds this share of |lambda|: far above the rounding of eig
# (about 1e-16 of the largest |lambda| over the gap), far below any physical damping ratio.
UNDAMPED_RATIO = 1e-9
# An eigenvalue below this share of the largest is zero: a double zero eigenvalue (a chain free to
# drift) comes out of eig split by about the square root of the float64 epsilon.
ZERO_EIGENVALUE = 1e-5
# A null vector's entry, or a mode's amplitude at the force point, below this share is zero.
NEGLIGIBLE = 1e-8


def mean_abs_product(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Period mean of |Im(X e^{it}) Im(Y e^{it})|.

    >>> float(mean_abs_product(np.array(1.0 + 0j), np.array(1.0 + 0j)))  # mean sin^2
    0.5
    >>> round(float(mean_abs_product(np.array(1.0 + 0j), np.array(1j))), 6)  # mean |sin cos| = 1/pi
    0.31831
    """
    cos_a = np.clip(np.cos(np.angle(x) - np.angle(y)), -1.0, 1.0)
    a = np.arccos(cos_a)
    return np.abs(x) * np.abs(y) * (np.sin(a) + cos_a * (np.pi / 2 - a)) / np.pi


def mean_product(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Period mean of Im(X e^{it}) Im(Y e^{it}) = Re(X conj(Y)) / 2."""
    return 0.5 * np.real(x * np.conj(y))


def _null_space(matrix: np.ndarray) -> np.ndarray:
    """Orthonormal columns spanning the null space of ``matrix`` (to :data:`NEGLIGIBLE` of its largest
    singular value)."""
    _, sv, vh = np.linalg.svd(matrix)
    rank = int(np.sum(sv > NEGLIGIBLE * sv[0])) if sv.size and sv[0] > 0 else 0
    return vh[rank:].conj().T


@lru_cache(maxsize=1024)
def _never_settles(mass: bytes, damping: bytes, stiffness: bytes, p: int, force_point: int) -> bool:
    m = np.frombuffer(mass)
    c = np.frombuffer(damping).reshape(p, p)
    k = np.frombuffer(stiffness).reshape(p, p)
    # Zero eigenvalues: the rigid motions u0 (K u0 = 0). Free to drift if no damper resists one
    # that the force pushes; else it settles at an offset, which shifts the elastic energy
    # K_ii u_i^2 / 2 of every point where K_ii u0_i != 0.
    rigid = _null_space(k)
    if rigid.shape[1]:
        drifting = _null_space(np.vstack([k, c]))
        if np.any(np.abs(drifting[force_point]) > NEGLIGIBLE):
            return True
        seen = np.diag(k)[:, None] * rigid
        if np.any(np.abs(seen) > NEGLIGIBLE * max(np.abs(np.diag(k)).max(), 1e-300)):
            return True
    a = np.block([[np.zeros((p, p)), np.eye(p)], [-k / m[:, None], -c / m[:, None]]])
    lam, modes = np.linalg.eig(a)
    size = np.abs(lam)
    undamped = (size > ZERO_EIGENVALUE * size.max()) & (-lam.real <= UNDAMPED_RATIO * size)
    shapes = np.abs(modes[:p, undamped])
    return bool(np.any(shapes[force_point] > NEGLIGIBLE * shapes.max(axis=0)))


def never_settles(system) -> bool:
    """Whether ``system`` has a mode that the force excites and that never decays, or a rigid motion
    whose offset the elastic energies see: no steady state is reached from rest."""
    p = system.n_points
    return _never_settles(
        np.ascontiguousarray(system.mass, dtype=float).tobytes(),
        np.ascontiguousarray(system.damping, dtype=float).tobytes(),
        np.ascontiguousarray(system.stiffness, dtype=float).tobytes(),
        p,
        int(system.force_point),
    )


class NoSteadyState(ArithmeticError):
    """The dynamic stiffness is singular to working precision: the phasors are not determined."""


def steady_phasors(mass, damping, stiffness, force_point, omega, amplitude):
    """Displacement, velocity and acceleration phasors of the steady state (``amplitude`` may be complex).

    Raises :class:`NoSteadyState` if Z = K - w^2 M + i w C is singular or its
    condition number exceeds :data:`MAX_CONDITION` (a non-finite Z gives NaN phasors).
    """
    n = len(mass)
    with np.errstate(over="ignore", invalid="ignore"):
        z = stiffness - omega**2 * np.diag(mass) + 1j * omega * damping
    rhs = np.zeros(n, dtype=complex)
    rhs[force_point] = amplitude
    if not np.all(np.isfinite(z)):
        u = np.full(n, np.nan, dtype=complex)
    else:
        if np.linalg.cond(z) > MAX_CONDITION:
            raise NoSteadyState(f"condition number of Z above {MAX_CONDITION:g}")
        try:
            u = np.linalg.solve(z, rhs)
        except np.linalg.LinAlgError:
            raise NoSteadyState("Z is singular") from None
    v = 1j * omega * u
    return u, v, 1j * omega * v


class TrigPolynomial:
    """A real periodic signal sum_n Im(X_n e^{i n theta}) over one period theta in [0, 2 pi), as
    the coefficients c_m of sum_{m=-N..N} c_m e^{i m theta}."""

    def __init__(self, coefficients: np.ndarray):
        self.c = coefficients
        self.degree = (len(coefficients) - 1) // 2

    @classmethod
    def from_phasors(cls, phasors: dict[int, complex], degree: int) -> TrigPolynomial:
        c = np.zeros(2 * degree + 1, dtype=complex)
        for n, x in phasors.items():  # Im(X e^{in theta}) = (X e^{in theta} - conj(X) e^{-in theta}) / 2i
            c[degree + n] += x / 2j
            c[degree - n] -= np.conj(x) / 2j
        return cls(c)

    def zeros(self) -> np.ndarray:
        """Angles in [0, 2 pi) where the signal may change sign: the roots of sum c_m z^m on the
        unit circle (a generous band: a spurious split costs nothing, a missed one would)."""
        if not np.any(self.c):
            return np.empty(0)
        roots = np.roots(self.c[::-1])
        on_circle = roots[np.abs(np.abs(roots) - 1) < 1e-4]
        return np.mod(np.angle(on_circle), 2 * np.pi)

    def times(self, other: TrigPolynomial) -> TrigPolynomial:
        return TrigPolynomial(np.convolve(self.c, other.c))

    def integral(self, theta: np.ndarray) -> np.ndarray:
        """The antiderivative c_0 theta + sum_{m != 0} c_m e^{i m theta} / (i m), at ``theta``."""
        m = np.arange(-self.degree, self.degree + 1)
        nonzero = m != 0
        terms = self.c[nonzero] / (1j * m[nonzero]) * np.exp(1j * np.outer(theta, m[nonzero]))
        return (self.c[self.degree] * theta + terms.sum(axis=1)).real


def period_mean_abs_product(x: TrigPolynomial, y: TrigPolynomial) -> float:
    """Mean over one period of |x y|: the product integrated exactly between the zeros of x and y,
    where it keeps its sign.

    >>> one = TrigPolynomial.from_phasors({1: 1.0 + 0j}, 1)
    >>> round(period_mean_abs_product(one, one), 12)  # mean sin^2
    0.5
    """
    product = x.times(y)
    cuts = np.unique(np.concatenate([[0.0, 2 * np.pi], x.zeros(), y.zeros()]))
    return float(np.sum(np.abs(np.diff(product.integral(cuts))))) / (2 * np.pi)


def periodic_phasors(system, forcing, frequency: float, amplitude: float):
    """Phasors per harmonic of the common fundamental: ``(omega0, {n: (U_n, V_n, A_n)}, {n: F_n})``."""
    f0, harmonics = forcing.harmonics(frequency)
    response: dict = {}
    force: dict = {}
    for (omega, f_k), n in zip(forcing.steady_components(frequency, amplitude), harmonics):
        u, v, a = steady_phasors(system.mass, system.damping, system.stiffness, system.force_point, omega, f_k)
        if n in response:  # components at one frequency add up
            response[n] = tuple(p + q for p, q in zip(response[n], (u, v, a)))
            force[n] += f_k
        else:
            response[n], force[n] = (u, v, a), f_k
    return 2 * np.pi * f0, response, force


class Harmonic(SteadyState):
    name = "harmonic"
    summary = "closed-form steady state: period-mean powers times the duration, no start-up transient; instant"
    seconds_per_case = 2e-4

    def steps(self, eigenvalues, highest_frequency, duration, dt):
        """One "step" per case; refuses a frequency whose w^2 (in K - w^2 M) float64 cannot hold."""
        highest = np.asarray(highest_frequency, dtype=float)
        with np.errstate(over="ignore"):
            omega_squared = (2 * np.pi * highest) ** 2
        if not np.all(omega_squared < MAX_OMEGA_SQUARED):
            worst = float(np.max(highest))
            raise InputError(
                f"frequency: {worst:g} Hz makes w^2 = (2 pi f)^2 in the dynamic stiffness "
                f"K - w^2 M + i w C too large for float64 (at most {np.sqrt(MAX_OMEGA_SQUARED) / (2 * np.pi):.3g} Hz)"
            )
        return super().steps(eigenvalues, highest_frequency, duration, dt)

    def energies(self, system, forcing, frequency, amplitude, duration):
        """Energies of ``system`` (:class:`hte_sweep.study.models.System`) over ``duration`` in steady state.

        One sinusoid has the closed form of docs/physics.md, section 5.2;
        several need the period mean of |x y| computed on their common
        period (section 5.3), by :func:`period_mean_abs_product`.
        """
        if never_settles(system):
            return self.no_steady_state(system)
        components = forcing.steady_components(frequency, amplitude)
        if len(components) > 1:
            try:
                return self.periodic_energies(system, forcing, frequency, amplitude, duration)
            except NoSteadyState:
                return self.no_steady_state(system)
        ((omega, force),) = components
        m, c, k = system.mass, system.damping, system.stiffness
        try:
            u, v, a = steady_phasors(m, c, k, system.force_point, omega, force)
        except NoSteadyState:
            return self.no_steady_state(system)
        energy_point = (
            np.stack(
                [
                    m * mean_abs_product(a, v),
                    np.diag(c) * np.abs(v) ** 2 / 2,
                    np.diag(k) * mean_abs_product(u, v),
                ]
            )
            * duration
        )
        f = system.force_point
        return {
            "energy_point": energy_point,
            "input_energy": float(mean_abs_product(force, v[f])) * duration,
            "work": float(mean_product(force, v[f])) * duration,
            "dissipated": float(np.real(np.conj(v) @ c @ v)) / 2 * duration,
            "stored_energy": 0.0,
        }

    @staticmethod
    def no_steady_state(system) -> dict:
        nan = np.full(system.n_points, np.nan)
        return {
            "energy_point": np.stack([nan, nan, nan]),
            "input_energy": np.nan,
            "work": np.nan,
            "dissipated": np.nan,
            "stored_energy": np.nan,
            "status": STATUS_NO_STEADY_STATE,
        }

    def periodic_energies(self, system, forcing, frequency, amplitude, duration):
        """:meth:`energies` of a force of several components on one common period."""
        _, response, force = periodic_phasors(system, forcing, frequency, amplitude)
        degree = max(response)
        p, fp = system.n_points, system.force_point

        def signal(part, i):
            return TrigPolynomial.from_phasors({n: r[part][i] for n, r in response.items()}, degree)

        u, v, a = ([signal(part, i) for i in range(p)] for part in range(3))
        f = TrigPolynomial.from_phasors(force, degree)
        m, c, k = system.mass, system.damping, system.stiffness
        energy_point = (
            np.stack(
                [
                    m * [period_mean_abs_product(a[i], v[i]) for i in range(p)],
                    np.diag(c) * [sum(abs(r[1][i]) ** 2 for r in response.values()) / 2 for i in range(p)],
                    np.diag(k) * [period_mean_abs_product(u[i], v[i]) for i in range(p)],
                ]
            )
            * duration
        )
        # Signed means: distinct harmonics are orthogonal over the period (docs/physics.md, section 5.3).
        work = sum(float(mean_product(force[n], r[1][fp])) for n, r in response.items())
        dissipated = sum(float(np.real(np.conj(r[1]) @ c @ r[1])) / 2 for r in response.values())
        return {
            "energy_point": energy_point,
            "input_energy": period_mean_abs_product(f, v[fp]) * duration,
            "work": work * duration,
            "dissipated": dissipated * duration,
            "stored_energy": 0.0,
        }
