"""A plain numpy/scipy reference for the energies of hte-sweep.

Independent of the package ``hte_sweep`` (nothing of it is imported here):
the models are written out from docs/physics.md, section 1 (ISO 10068:2012
models 1 and 2 as used in the energy-flow study), the equations of motion are solved
exactly (steady-state phasors plus a matrix-exponential homogeneous part) and
the energy integrals use the plainest rules that can be made accurate:
the trapezoid rule, split at sign changes for integrands with an absolute
value, and one Richardson extrapolation step.

Conventions
-----------
* Points are 0-based here (point 1 of the article is index 0).
* Forcing is a list of components ``(F_k [N], f_k [Hz], phi_k [rad])``:
  F(t) = sum_k F_k sin(2 pi f_k t + phi_k). The single sine F0 sin(2 pi f t)
  is ``[(F0, f, 0.0)]``. Every f_k must be positive.
* A state is ``(u, v)`` (displacements, velocities), arrays of shape (P,).

API
---
MODEL1, MODEL2, MODELS         the parameter tables of docs/physics.md, sections 1.1 and 1.2
assemble(masses, elements, tool_point, force_point, tool_mass) -> (M, C, K, force_index)
chain(model, direction) -> (masses, elements, tool_point, force_point)
system(model, direction, tool_mass) -> (M, C, K, force_index)
equations_of_motion(model, direction, tool_mass) -> (M, C, K, force_index)   (typed from the printed equations)
driving_point_impedance(M, C, K, point, frequency) -> Z(f), complex   (F / v at one point)
single_sine(F0, f) -> [(F0, f, 0.0)]
forcing(components, t) -> F(t)
steady_phasors(M, C, K, force_index, components) -> [(w, U, V, A), ...]
time_grid(components, duration, samples_per_period) -> (n_steps, h)
trajectory_chunks(M, C, K, force_index, components, duration, samples_per_period, t0_state, chunk_steps)
trajectory(M, C, K, force_index, components, duration, samples_per_period, t0_state) -> (t, u, v, a, F)
energies(M, C, K, force_index, components, duration, samples_per_period, t0_state) -> dict
steady_state_energies(M, C, K, force_index, components, duration, samples_per_period) -> dict
common_period(components) -> (T0, harmonics)
trapezoid(p, h), trapezoid_abs(p, h), richardson(fine, coarse)   the quadrature rules
case_energies(model, direction, frequency, amplitude, tool_mass, duration, ...) -> dict
seed_study(duration, ...) -> {(model, direction): dict}
glove_system(model, direction, stiffness, damping, mass, contact, handle_mass) -> (M, C, K, handle, palm)
receptance(M, C, K, point, frequency), dpmi(model, direction, frequency), glove_transmissibility(...)
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import scipy.linalg

MODEL1_NAME = "iso10068_2012_model1"
MODEL2_NAME = "iso10068_2012_model2"
DIRECTIONS = ("x", "y", "z")

# ---------------------------------------------------------------------------
# 1. Parameter tables, copied from docs/physics.md, sections 1.1 and 1.2.
#    Units: m [kg], k [N/m], c [N s/m].
# ---------------------------------------------------------------------------

MODEL1 = {  # two points of reduction
    "x": dict(m1=0.5479, m2=0.0391, k1=400.0, k2=0.0, c1=22.5, c2=202.6),
    "y": dict(m1=0.5374, m2=0.0100, k1=400.0, k2=17648.0, c1=38.3, c2=75.5),
    "z": dict(m1=1.2458, m2=0.0742, k1=1000.0, k2=50000.0, c1=108.1, c2=142.4),
}

MODEL2 = {  # three points of reduction; m3 and m4 move together at the tool point
    "x": dict(
        m1=0.4129,
        m2=0.0736,
        m3=0.0163,
        m4=0.0100,
        k1=400.0,
        k2=200.0,
        k3=4000.0,
        k4=8000.0,
        c1=20.0,
        c2=100.0,
        c3=144.6,
        c4=79.9,
    ),
    "y": dict(
        m1=0.7600,
        m2=0.0521,
        m3=0.0060,
        m4=0.0028,
        k1=500.0,
        k2=100.0,
        k3=4907.0,
        k4=17943.0,
        c1=28.1,
        c2=39.7,
        c3=50.7,
        c4=14.3,
    ),
    "z": dict(
        m1=1.1252,
        m2=0.0769,
        m3=0.0200,
        m4=0.0100,
        k1=1000.0,
        k2=12000.0,
        k3=43635.0,
        k4=174542.0,
        c1=111.5,
        c2=39.3,
        c3=86.8,
        c4=121.0,
    ),
}

MODELS = {MODEL1_NAME: MODEL1, MODEL2_NAME: MODEL2}


# ---------------------------------------------------------------------------
# 2. Systems
# ---------------------------------------------------------------------------


def assemble(masses, elements, tool_point, force_point, tool_mass):
    """M, C, K of a chain of point masses joined by spring-damper elements.

    ``masses``: one mass [kg] per point (0-based). ``elements``: tuples
    ``(i, j, k, c)``, a spring k and a damper c between points i and j, or
    between point i and ground when j is None. The tool mass is added to the
    point ``tool_point``; the force acts on ``force_point``.

    Obviously correct: this is the textbook rule stated in docs/physics.md, section 1.3 - an
    element between i and j adds +k to K_ii and K_jj and -k to K_ij and K_ji,
    one to ground adds +k to K_ii only; the same for c and C. M is diagonal.

    Returns ``(M, C, K, force_index)`` with M a full (diagonal) matrix.
    """
    m = np.array(masses, dtype=float)
    n = len(m)
    m[tool_point] += tool_mass
    M = np.diag(m)
    C = np.zeros((n, n))
    K = np.zeros((n, n))
    for i, j, k, c in elements:
        K[i, i] += k
        C[i, i] += c
        if j is not None:
            K[j, j] += k
            C[j, j] += c
            K[i, j] -= k
            K[j, i] -= k
            C[i, j] -= c
            C[j, i] -= c
    return M, C, K, int(force_point)


def chain(model, direction, scales=None):
    """``(masses, elements, tool_point, force_point)`` of a built-in model (0-based points), its
    coefficients named in ``scales`` (e.g. ``{"k2": 1.3}``) multiplied by their factors."""
    scales = scales or {}
    p = {name: value * scales.get(name, 1.0) for name, value in MODELS[model][direction].items()}
    if model == MODEL1_NAME:
        masses = [p["m1"], p["m2"]]
        elements = [
            (0, None, p["k1"], p["c1"]),  # ground - 1
            (0, 1, p["k2"], p["c2"]),
        ]  # 1 - 2
        return masses, elements, 1, 1
    if model == MODEL2_NAME:
        masses = [p["m1"], p["m2"], p["m3"] + p["m4"]]
        elements = [
            (0, None, p["k1"], p["c1"]),  # ground - 1
            (0, 1, p["k2"], p["c2"]),  # 1 - 2
            (0, 2, p["k3"], p["c3"]),  # 1 - 3
            (1, 2, p["k4"], p["c4"]),
        ]  # 2 - 3
        return masses, elements, 2, 2
    raise ValueError(f"unknown model {model!r}")


def system(model, direction, tool_mass):
    """``(M, C, K, force_index)`` of a built-in model in one direction with a tool of ``tool_mass`` kg.

    Built with :func:`assemble` from the element list of docs/physics.md, section 1; the
    tests check it equals :func:`equations_of_motion`, the matrices typed
    row by row from the printed equations.
    """
    masses, elements, tool_point, force_point = chain(model, direction)
    return assemble(masses, elements, tool_point, force_point, tool_mass)


def equations_of_motion(model, direction, tool_mass):
    """The same matrices as :func:`system`, typed directly from the equations of motion of docs/physics.md, sections 1.1 and 1.2.

    Each row is one printed equation: its coefficients of u'' (M), u' (C)
    and u (K).
    """
    p = MODELS[model][direction]
    mN = tool_mass
    if model == MODEL1_NAME:
        m1, m2, k1, k2, c1, c2 = (p[s] for s in ("m1", "m2", "k1", "k2", "c1", "c2"))
        # m1 u1'' + (c1+c2) u1' + (k1+k2) u1 - c2 u2' - k2 u2 = 0
        # (m2+mN) u2'' + c2 u2' + k2 u2 - c2 u1' - k2 u1 = F
        M = np.array([[m1, 0.0], [0.0, m2 + mN]])
        C = np.array([[c1 + c2, -c2], [-c2, c2]])
        K = np.array([[k1 + k2, -k2], [-k2, k2]])
        return M, C, K, 1
    if model == MODEL2_NAME:
        m1, m2, m3, m4 = (p[s] for s in ("m1", "m2", "m3", "m4"))
        k1, k2, k3, k4 = (p[s] for s in ("k1", "k2", "k3", "k4"))
        c1, c2, c3, c4 = (p[s] for s in ("c1", "c2", "c3", "c4"))
        M = np.diag([m1, m2, m3 + m4 + mN])
        C = np.array([[c1 + c2 + c3, -c2, -c3], [-c2, c2 + c4, -c4], [-c3, -c4, c3 + c4]])
        K = np.array([[k1 + k2 + k3, -k2, -k3], [-k2, k2 + k4, -k4], [-k3, -k4, k3 + k4]])
        return M, C, K, 2
    raise ValueError(f"unknown model {model!r}")


def driving_point_impedance(M, C, K, point, frequency):
    """Z = F / v [N s/m] at ``point`` (0-based) for each of ``frequency`` [Hz]: a unit force phasor at
    the point, solved for the velocity phasor there, one frequency at a time.

    Obviously correct: with F e^{iwt} at the point, (K - w^2 M + i w C) U = F e_point and V = i w U,
    so Z = F / V_point.
    """
    out = []
    for f in np.atleast_1d(np.asarray(frequency, dtype=float)):
        w = 2 * np.pi * f
        rhs = np.zeros(M.shape[0], dtype=complex)
        rhs[point] = 1.0
        U = np.linalg.solve(K - w**2 * M + 1j * w * C, rhs)
        out.append(1.0 / (1j * w * U[point]))
    return np.array(out)


# ---------------------------------------------------------------------------
# 3. Forcing and the steady state
# ---------------------------------------------------------------------------


def single_sine(amplitude, frequency):
    """The forcing F0 sin(2 pi f t) as a component list."""
    return [(float(amplitude), float(frequency), 0.0)]


def _check_components(components):
    comps = [(float(a), float(f), float(ph)) for a, f, ph in components]
    if not comps:
        raise ValueError("forcing needs at least one component")
    for _, f, _ in comps:
        if not f > 0:
            raise ValueError(f"every component frequency must be positive, got {f}")
    return comps


def forcing(components, t):
    """F(t) = sum_k F_k sin(2 pi f_k t + phi_k) at times ``t`` (plain double precision)."""
    t = np.asarray(t, dtype=float)
    return sum(a * np.sin(2 * np.pi * f * t + ph) for a, f, ph in _check_components(components))


def steady_phasors(M, C, K, force_index, components):
    """Steady-state phasors per component: a list of ``(w, U, V, A)``.

    For the component F_k sin(w t + phi) = Im(F_k e^{i phi} e^{i w t}) the
    steady response is u(t) = Im(U e^{i w t}) with Z U = F_k e^{i phi} e_force,
    Z = K - w^2 M + i w C; V = i w U and A = -w^2 U. Obviously correct:
    substituting u = Im(U e^{iwt}) into M u'' + C u' + K u gives
    Im(Z U e^{iwt}). Z is invertible for w > 0 whenever every point is damped
    to ground through the chain (true for the built-in models).
    """
    n = M.shape[0]
    out = []
    for a, f, ph in _check_components(components):
        w = 2 * np.pi * f
        Z = K - w**2 * M + 1j * w * C
        rhs = np.zeros(n, dtype=complex)
        rhs[force_index] = a * np.exp(1j * ph)
        U = np.linalg.solve(Z, rhs)
        out.append((w, U, 1j * w * U, -(w**2) * U))
    return out


def _first_order(M, C, K):
    """A of y' = A y + b(t) with y = (u, v): u' = v, v' = M^-1 (F e - C v - K u)."""
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -Minv @ K
    A[n:, n:] = -Minv @ C
    return A


# ---------------------------------------------------------------------------
# 4. The exact trajectory from a given state at t = 0
# ---------------------------------------------------------------------------

DEFAULT_SAMPLES_PER_PERIOD = 2048
DEFAULT_CHUNK_STEPS = 4096  # = 64 * 64, see _propagators


def time_grid(components, duration, samples_per_period=DEFAULT_SAMPLES_PER_PERIOD):
    """``(n_steps, h)``: the uniform grid t_n = n h, n = 0..n_steps, with h = duration / n_steps.

    n_steps is the smallest even number giving at least ``samples_per_period``
    steps per period of the highest component frequency (even, so that every
    other node forms the grid of step 2h used by the Richardson step).
    """
    comps = _check_components(components)
    if not duration > 0:
        raise ValueError(f"duration must be positive, got {duration}")
    f_max = max(f for _, f, _ in comps)
    n = math.ceil(duration * f_max * samples_per_period - 1e-9)
    n += n % 2
    n = max(n, 2)
    return n, duration / n


def _propagators(A, h, n):
    """expm(A j h) for j = 0..n-1 (n = 64 * q), each to a few rounding errors.

    A batched expm of thousands of matrices is slow and repeated multiplication
    by expm(A h) accumulates rounding over thousands of products, so use two
    levels: expm(A (64 m + r) h) = expm(A 64 m h) @ expm(A r h), m < q, r < 64,
    each factor from scipy.linalg.expm directly: one product, one rounding.
    """
    assert n % 64 == 0
    r = np.arange(64) * h
    small = scipy.linalg.expm(A[None] * r[:, None, None])  # (64, s, s)
    big = scipy.linalg.expm(A[None] * (64 * h * np.arange(n // 64))[:, None, None])  # (q, s, s)
    return np.einsum("mab,rbc->mrac", big, small).reshape(n, *A.shape)


def _phase_factor(f, n0, count, h):
    """e^{i 2 pi f t_n} for t_n = n h, n = n0..n0+count-1, with the phase reduced modulo one cycle
    in long double precision, so that long runs (f t ~ 1e4 cycles) keep ~1e-15 phase accuracy."""
    n = np.arange(n0, n0 + count, dtype=np.longdouble)
    cycles = (np.longdouble(f) * np.longdouble(h)) * n
    cycles = np.asarray(cycles - np.floor(cycles), dtype=float)
    return np.exp(2j * np.pi * cycles)


def trajectory_chunks(
    M,
    C,
    K,
    force_index,
    components,
    duration,
    samples_per_period=DEFAULT_SAMPLES_PER_PERIOD,
    t0_state=None,
    chunk_steps=DEFAULT_CHUNK_STEPS,
):
    """The exact solution of M u'' + C u' + K u = F(t) e_force on the grid of :func:`time_grid`, in chunks.

    Yields ``(n0, h, t, u, v, a, F)`` per chunk: nodes n0..n0+L (L <= chunk_steps,
    L even, n0 even; consecutive chunks share their end node), t of shape
    (L+1,), u, v, a of shape (P, L+1), F of shape (L+1,).

    The solution is y = y_p + y_h with y = (u, v):
    * y_p, the steady state, the sum over components of Im(U e^{i w t}),
      Im(V e^{i w t}) (:func:`steady_phasors`); it solves the forced equation.
    * y_h(t) = expm(A t) (y(0) - y_p(0)) solves the homogeneous equation and
      makes y(0) the given initial state (rest by default). It is evaluated
      exactly: y_h at a chunk start times expm(A j h) for j = 0..L
      (:func:`_propagators`); the next chunk starts from expm(A L h) y_h.
      No inversion of A is needed, so the zero eigenvalue of model 1 x
      (k2 = 0) is no problem: that mode simply stays constant.
    * a comes from the equation of motion, a = M^-1 (F e_force - C v - K u).
    Memory is O(chunk_steps * P), whatever the duration.
    """
    comps = _check_components(components)
    n_total, h = time_grid(comps, duration, samples_per_period)
    chunk_steps = max(64, 64 * (int(chunk_steps) // 64))
    P = M.shape[0]
    A = _first_order(M, C, K)
    Minv = np.linalg.inv(M)
    phasors = steady_phasors(M, C, K, force_index, comps)
    props = _propagators(A, h, chunk_steps)  # expm(A j h), j < chunk_steps
    step_l = props[-1] @ scipy.linalg.expm(A * h)  # expm(A chunk_steps h)
    props = np.concatenate([props, step_l[None]])  # j = 0..chunk_steps

    if t0_state is None:
        y0 = np.zeros(2 * P)
    else:
        y0 = np.concatenate([np.asarray(t0_state[0], float), np.asarray(t0_state[1], float)])
    yp0 = np.concatenate([sum(np.imag(U) for _, U, _, _ in phasors), sum(np.imag(V) for _, _, V, _ in phasors)])
    yh = y0 - yp0  # homogeneous state at the chunk start

    n0 = 0
    while n0 < n_total:
        L = min(chunk_steps, n_total - n0)
        count = L + 1
        u = np.zeros((P, count))
        v = np.zeros((P, count))
        F = np.zeros(count)
        for (a_k, f_k, ph_k), (_, U, V, _) in zip(comps, phasors):
            e = _phase_factor(f_k, n0, count, h)
            u += np.imag(U[:, None] * e[None, :])
            v += np.imag(V[:, None] * e[None, :])
            F += a_k * np.imag(np.exp(1j * ph_k) * e)  # F_k sin(w t + phi)
        Yh = props[:count] @ yh  # (count, 2P)
        u += Yh[:, :P].T
        v += Yh[:, P:].T
        Fe = np.zeros((P, count))
        Fe[force_index] = F
        a = Minv @ (Fe - C @ v - K @ u)
        t = np.arange(n0, n0 + count) * h
        yield n0, h, t, u, v, a, F
        yh = props[L] @ yh
        n0 += L


def trajectory(
    M, C, K, force_index, components, duration, samples_per_period=DEFAULT_SAMPLES_PER_PERIOD, t0_state=None
):
    """``(t, u, v, a, F)`` on the whole grid of :func:`time_grid` (see :func:`trajectory_chunks`).

    The chunks are computed one after the other (bounded working memory), then
    joined; the returned arrays themselves are O(n_steps * P), so for long runs
    use :func:`trajectory_chunks` or :func:`energies` directly.
    """
    ts, us, vs, as_, Fs = [], [], [], [], []
    for i, (_, _, t, u, v, a, F) in enumerate(
        trajectory_chunks(M, C, K, force_index, components, duration, samples_per_period, t0_state)
    ):
        s = slice(None) if i == 0 else slice(1, None)  # drop the shared first node
        ts.append(t[s])
        us.append(u[:, s])
        vs.append(v[:, s])
        as_.append(a[:, s])
        Fs.append(F[s])
    return (
        np.concatenate(ts),
        np.concatenate(us, axis=1),
        np.concatenate(vs, axis=1),
        np.concatenate(as_, axis=1),
        np.concatenate(Fs),
    )


# ---------------------------------------------------------------------------
# 5. Quadrature
# ---------------------------------------------------------------------------


def trapezoid(p, h):
    """Composite trapezoid rule of samples p[..., n] at spacing h (integral over the last axis)."""
    return h * (0.5 * p[..., 0] + p[..., 1:-1].sum(axis=-1) + 0.5 * p[..., -1])


def trapezoid_abs(p, h):
    """Integral of |p| from samples at spacing h: the straight line between samples, split at sign changes.

    For a cell with p0, p1 of one sign (or a zero) this is the trapezoid
    h (|p0| + |p1|) / 2; for a cell where the line crosses zero, the two
    triangles give h (p0^2 + p1^2) / (2 (|p0| + |p1|)) (docs/physics.md, section 7.2).
    It is the exact integral of |piecewise-linear interpolant of p|.
    """
    p0, p1 = p[..., :-1], p[..., 1:]
    s = np.abs(p0) + np.abs(p1)
    cross = p0 * p1 < 0
    cell = np.where(cross, (p0 * p0 + p1 * p1) / np.where(cross, s, 1.0), s)
    return 0.5 * h * cell.sum(axis=-1)


def richardson(fine, coarse):
    """One Richardson step for a rule with an error c h^2 + O(h^3): (4 I(h) - I(2h)) / 3.

    Why it is justified: on each smooth stretch the trapezoid rule's error is
    c2 h^2 + c4 h^4 + ... (Euler-Maclaurin), and c2 does not depend on where
    the sign changes of p fall between nodes (the straight-line split is
    second order too). What a sign change inside a cell adds beyond that is
    h^3 p'' g(theta) with theta the zero's position in its cell and
    g(theta) = +-(1/3) theta (theta - 1/2) (theta - 1) (|g| < 0.017, zero mean),
    so after the step the error is O(h^3) per sign change with small,
    sign-alternating coefficients, plus O(h^4). The tests measure it by
    halving h again.
    """
    return (4.0 * fine - coarse) / 3.0


# ---------------------------------------------------------------------------
# 6. Energies from the trajectory
# ---------------------------------------------------------------------------

_ABS_KEYS = ("ine", "dis", "ela", "input")
_SIGNED_KEYS = ("work", "dissipated")


def _powers(M, C, K, force_index, u, v, a, F):
    """The integrands on a chunk: the per-point powers and the tool-point powers."""
    m, c, k = np.diag(M), np.diag(C), np.diag(K)
    vf = v[force_index]
    return {
        "ine": m[:, None] * a * v,  # M_ii a_i v_i   (under |.|)
        "dis": c[:, None] * v * v,  # C_ii v_i^2     (>= 0)
        "ela": k[:, None] * u * v,  # K_ii u_i v_i   (under |.|)
        "input": F * vf,  # F v_tool       (under |.|)
        "work": F * vf,  # F v_tool       (signed)
        "dissipated": np.einsum("in,ij,jn->n", v, C, v),  # v^T C v = sum_e c_e (v_i - v_j)^2
    }


def energies(
    M,
    C,
    K,
    force_index,
    components,
    duration,
    samples_per_period=DEFAULT_SAMPLES_PER_PERIOD,
    t0_state=None,
    chunk_steps=DEFAULT_CHUNK_STEPS,
    extrapolate=True,
):
    """The energies of the README's dataset schema for one case, from the exact trajectory.

    Returns a dict:
    * ``energy_point`` (3, P): rows INE_i = int |M_ii a_i v_i| dt,
      DIS_i = int C_ii v_i^2 dt, ELA_i = int |K_ii u_i v_i| dt (diagonal
      coefficients; the tool mass is in M_ii at the tool point);
    * ``input_energy`` = int |F v_tool| dt, ``work`` = int F v_tool dt;
    * ``dissipated`` = int v^T C v dt, which equals sum over elements of
      int c_e (v_i - v_j)^2 dt (v_j = 0 for ground) by the assembly rule;
    * ``stored_energy`` = v^T M v / 2 + u^T K u / 2 at t = duration;
    * ``h`` the grid step and ``n_steps``.

    Each integral is the trapezoid rule on the grid of step h (split at sign
    changes for the |.| integrands, :func:`trapezoid_abs`) and on every other
    node (step 2h), combined by :func:`richardson`; with ``extrapolate=False``
    the plain step-h value. Chunk sums are accumulated with math.fsum, so the
    memory is bounded by the chunk size.

    Cost: about 0.7-1.5 us per node on one core. The 300 s seed study
    (:func:`seed_study`, 6 cases, 18.4 million nodes each at the default 2048
    samples per period) took 89 s on one core of a loaded 2-core machine
    (153 s at 4096 samples per period; the two agree to 8e-10 relative, and
    the energy balance closes to 1e-15).
    """
    P = M.shape[0]
    parts = {key: ([], []) for key in _ABS_KEYS + _SIGNED_KEYS}  # fine, coarse sums per chunk
    last = None
    n_steps = h = None
    for n0, h, t, u, v, a, F in trajectory_chunks(
        M, C, K, force_index, components, duration, samples_per_period, t0_state, chunk_steps
    ):
        p = _powers(M, C, K, force_index, u, v, a, F)
        for key in _ABS_KEYS:
            parts[key][0].append(trapezoid_abs(p[key], h))
            parts[key][1].append(trapezoid_abs(p[key][..., ::2], 2 * h))
        for key in _SIGNED_KEYS:
            parts[key][0].append(trapezoid(p[key], h))
            parts[key][1].append(trapezoid(p[key][..., ::2], 2 * h))
        last = (u[:, -1], v[:, -1])
        n_steps = n0 + len(t) - 1

    def total(key):
        fine = np.array([math.fsum(col) for col in np.atleast_2d(np.array(parts[key][0]).T)])
        coarse = np.array([math.fsum(col) for col in np.atleast_2d(np.array(parts[key][1]).T)])
        out = richardson(fine, coarse) if extrapolate else fine
        return out

    u_end, v_end = last
    stored = 0.5 * v_end @ M @ v_end + 0.5 * u_end @ K @ u_end
    return {
        "energy_point": np.stack([total("ine"), total("dis"), total("ela")]).reshape(3, P),
        "input_energy": float(total("input")[0]),
        "work": float(total("work")[0]),
        "dissipated": float(total("dissipated")[0]),
        "stored_energy": float(stored),
        "h": h,
        "n_steps": n_steps,
    }


# ---------------------------------------------------------------------------
# 7. The periodic steady state by numerical averaging
# ---------------------------------------------------------------------------


def common_period(components, max_denominator=10**6, max_cycles=10**5):
    """``(T0, harmonics)``: the common period of the component frequencies and f_k T0 (integers).

    The frequencies are read as fractions (limited to ``max_denominator``);
    the fundamental is their greatest common divisor. Refused if a frequency
    is not such a fraction to 1e-12 or the period holds more than
    ``max_cycles`` cycles of the highest frequency.
    """
    fr = []
    for _, f, _ in _check_components(components):
        q = Fraction(f).limit_denominator(max_denominator)
        if abs(float(q) - f) > 1e-12 * f:
            raise ValueError(f"frequency {f} is not a fraction with denominator <= {max_denominator}")
        fr.append(q)
    den = math.lcm(*[q.denominator for q in fr])
    num = math.gcd(*[int(q * den) for q in fr])
    f0 = Fraction(num, den)
    harmonics = [int(q / f0) for q in fr]
    if max(harmonics) > max_cycles:
        raise ValueError(f"the common period holds {max(harmonics)} cycles; at most {max_cycles}")
    return float(1 / f0), harmonics


def steady_state_energies(M, C, K, force_index, components, duration, samples_per_period=8192):
    """The energies of the periodic steady state (no start-up transient) over ``duration``.

    Every quantity is the mean of its power over one common period T0 of the
    components, times ``duration``. The steady state is the sum of the
    components' phasor solutions (:func:`steady_phasors`), sampled at
    t_j = j T0 / N, N = samples_per_period * (cycles of the highest
    frequency in T0); the phase of component k at t_j is 2 pi (m_k j mod N) / N
    in exact integer arithmetic (m_k = f_k T0). The mean is the same rule as
    :func:`energies` (trapezoid, split at sign changes, one Richardson step)
    over [0, T0] - a numerical average, not the closed form of a period mean.
    ``stored_energy`` is 0: over whole periods the stored energy returns to
    its value, so none accumulates (and work equals dissipated).
    Returns the same keys as :func:`energies` (``h`` = T0 / N).
    """
    comps = _check_components(components)
    T0, harmonics = common_period(comps)
    N = int(samples_per_period) * max(harmonics)
    N += N % 2
    P = M.shape[0]
    j = np.arange(N + 1, dtype=np.int64)
    u = np.zeros((P, N + 1))
    v = np.zeros((P, N + 1))
    a = np.zeros((P, N + 1))
    F = np.zeros(N + 1)
    for (amp, _, ph), (_, U, V, Acc), m in zip(comps, steady_phasors(M, C, K, force_index, comps), harmonics):
        e = np.exp(2j * np.pi * ((m * j) % N) / N)
        u += np.imag(U[:, None] * e)
        v += np.imag(V[:, None] * e)
        a += np.imag(Acc[:, None] * e)
        F += amp * np.imag(np.exp(1j * ph) * e)
    h = T0 / N
    p = _powers(M, C, K, force_index, u, v, a, F)
    scale = duration / T0

    def mean_total(key, rule):
        return richardson(rule(p[key], h), rule(p[key][..., ::2], 2 * h)) * scale

    return {
        "energy_point": np.stack(
            [mean_total("ine", trapezoid_abs), mean_total("dis", trapezoid_abs), mean_total("ela", trapezoid_abs)]
        ).reshape(3, P),
        "input_energy": float(mean_total("input", trapezoid_abs)),
        "work": float(mean_total("work", trapezoid)),
        "dissipated": float(mean_total("dissipated", trapezoid)),
        "stored_energy": 0.0,
        "h": h,
        "n_steps": N,
    }


# ---------------------------------------------------------------------------
# 8. Conveniences for the built-in models
# ---------------------------------------------------------------------------


def case_energies(
    model,
    direction,
    frequency,
    amplitude,
    tool_mass,
    duration,
    samples_per_period=DEFAULT_SAMPLES_PER_PERIOD,
    steady=False,
):
    """Energies of one built-in case with F0 sin(2 pi f t), from rest (or its steady state if ``steady``)."""
    M, C, K, fi = system(model, direction, tool_mass)
    comps = single_sine(amplitude, frequency)
    if steady:
        return steady_state_energies(M, C, K, fi, comps, duration)
    return energies(M, C, K, fi, comps, duration, samples_per_period)


def seed_study(duration=300.0, samples_per_period=DEFAULT_SAMPLES_PER_PERIOD, steady=False):
    """The article's study (both models, x/y/z, 30 Hz, 200 N, 5 kg): {(model, direction): energies}.

    At the default 300 s and 2048 samples per period this takes about 90 s
    on one core (see :func:`energies`).
    """
    return {
        (mdl, d): case_energies(mdl, d, 30.0, 200.0, 5.0, duration, samples_per_period, steady)
        for mdl in (MODEL1_NAME, MODEL2_NAME)
        for d in DIRECTIONS
    }


# ---------------------------------------------------------------------------
# 9. Gloves: a spring k_g and a damper c_g between the handle and the hand
# ---------------------------------------------------------------------------


def glove_system(model, direction, stiffness, damping, mass=0.0, contact="single", handle_mass=0.0):
    """``(M, C, K, handle, palm)`` of a built-in hand, a glove and a handle (0-based points).

    The handle is a new last point of ``handle_mass`` kg. ``single``: one
    glove element (k_g, c_g) from the handle to the hand's tool point, the
    glove's ``mass`` added to that point. ``split`` (model 2 only): the tool
    point is two points, the palm (m3, joined to m1 by k3, c3, plus the
    glove's mass) and the fingers (m4, joined to m2 by k4, c4), each joined
    to the handle by its own element (k_g, c_g).
    """
    masses, elements, tool_point, _ = chain(model, direction)
    masses = list(masses)
    if contact == "single":
        masses[tool_point] += mass
        handle = len(masses)
        elements = list(elements) + [(tool_point, handle, stiffness, damping)]
        M, C, K, _ = assemble(masses + [handle_mass], elements, handle, handle, 0.0)
        return M, C, K, handle, tool_point
    if contact != "split" or model != MODEL2_NAME:
        raise ValueError(f"no split contact for {model!r}")
    p = MODELS[model][direction]
    masses = [p["m1"], p["m2"], p["m3"] + mass, p["m4"], handle_mass]
    palm, fingers, handle = 2, 3, 4
    elements = [
        (0, None, p["k1"], p["c1"]),  # ground - 1
        (0, 1, p["k2"], p["c2"]),  # 1 - 2
        (0, palm, p["k3"], p["c3"]),  # 1 - palm
        (1, fingers, p["k4"], p["c4"]),  # 2 - fingers
        (palm, handle, stiffness, damping),  # the glove before the palm
        (fingers, handle, stiffness, damping),  # the glove before the fingers
    ]
    M, C, K, _ = assemble(masses, elements, handle, handle, 0.0)
    return M, C, K, handle, palm


def receptance(M, C, K, point, frequency):
    """Column ``point`` of D^-1, D = K - w^2 M + i w C, per frequency: shape (F, P)."""
    out = []
    for f in np.atleast_1d(frequency):
        w = 2 * np.pi * f
        e = np.zeros(M.shape[0], dtype=complex)
        e[point] = 1.0
        out.append(np.linalg.solve(K - w**2 * M + 1j * w * C, e))
    return np.array(out)


def dpmi(model, direction, frequency):
    """The bare hand's driving-point impedance at its tool point, 1 / (i w [D^-1]_tt), no tool mass."""
    M, C, K, t = system(model, direction, 0.0)
    w = 2 * np.pi * np.atleast_1d(frequency)
    return 1.0 / (1j * w * receptance(M, C, K, t, frequency)[:, t])


def glove_transmissibility(M, C, K, handle, palm, frequency):
    """a_palm / a_handle of a system driven at its handle: [D^-1]_palm,handle / [D^-1]_handle,handle."""
    g = receptance(M, C, K, handle, frequency)
    return g[:, palm] / g[:, handle]


# ---------------------------------------------------------------------------
# 9. Stationary Gaussian forcing
# ---------------------------------------------------------------------------


def wh_gain(frequency):
    """|W_h(f)| of the ISO 8041-1 cascade H_h H_l H_t, typed as complex transfer functions of s = i 2 pi f."""
    s = 2j * np.pi * np.asarray(frequency, dtype=float)
    w1, w2, w3, w4 = (2 * np.pi * f for f in (10**0.8, 10**3.1, 100 / (2 * np.pi), 100 / (2 * np.pi)))
    q1 = q2 = 1 / np.sqrt(2)
    q4 = 0.64
    high = 1 / (1 + w1 / (q1 * s) + (w1 / s) ** 2)
    low = 1 / (1 + s / (q2 * w2) + (s / w2) ** 2)
    transition = (1 + s / w3) / (1 + s / (q4 * w4) + (s / w4) ** 2)
    return np.abs(high * low * transition)


def gaussian_abs_mean(sx, sy, rho):
    """E|x y| of zero-mean jointly Gaussian x, y: (2 sx sy / pi)(sqrt(1 - rho^2) + rho asin rho)."""
    return 2 * sx * sy / np.pi * (np.sqrt(1 - rho**2) + rho * np.arcsin(rho))


def random_rates(M, C, K, force_index, psd, f_lo, f_hi):
    """Expected energy rates [W] of the response to a stationary Gaussian force of one-sided PSD
    ``psd(f)`` [N^2/Hz] on [f_lo, f_hi], each integral by adaptive quadrature (scipy's quad), one
    frequency's response solved at a time.

    Returns ``ine``, ``dis``, ``ela`` (per point), ``input`` (E|F v|), ``power`` (E[F v]) and
    ``a_hw`` (the W_h-weighted rms acceleration of the force point) in a dict.
    """
    from scipy.integrate import quad

    n = M.shape[0]

    def response(f):
        w = 2 * np.pi * f
        e = np.zeros(n, dtype=complex)
        e[force_index] = 1.0
        return w, np.linalg.solve(K - w**2 * M + 1j * w * C, e)

    def integral(g):
        return quad(lambda f: psd(f) * g(*response(f)), f_lo, f_hi, limit=400, epsabs=0, epsrel=1e-11)[0]

    su = np.array([np.sqrt(integral(lambda w, G, i=i: abs(G[i]) ** 2)) for i in range(n)])
    sv = np.array([np.sqrt(integral(lambda w, G, i=i: abs(w * G[i]) ** 2)) for i in range(n)])
    sa = np.array([np.sqrt(integral(lambda w, G, i=i: abs(w * w * G[i]) ** 2)) for i in range(n)])
    power = integral(lambda w, G: (1j * w * G[force_index]).real)
    sigma_f = np.sqrt(quad(psd, f_lo, f_hi, epsabs=0, epsrel=1e-12)[0])
    rho = power / (sigma_f * sv[force_index])
    a_hw = np.sqrt(integral(lambda w, G: (wh_gain(w / (2 * np.pi)) * abs(w * w * G[force_index])) ** 2))
    return {
        "ine": 2 * np.diag(M) * sa * sv / np.pi,
        "dis": np.diag(C) * sv**2,
        "ela": 2 * np.diag(K) * su * sv / np.pi,
        "input": gaussian_abs_mean(sigma_f, sv[force_index], rho),
        "power": power,
        "a_hw": a_hw,
    }
