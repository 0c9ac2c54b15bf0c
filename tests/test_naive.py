"""The plain reference of tests/naive.py: checked against itself and closed forms, then used to check
the package through its public API (``hte_sweep.simulate``)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hte_sweep.engine import integrators
from hte_sweep.engine.integrators import TimeStepping

from . import naive as nv

MODELS = (nv.MODEL1_NAME, nv.MODEL2_NAME)
CASES = [(m, d) for m in MODELS for d in nv.DIRECTIONS]
CASE_IDS = [f"{m[-6:]}-{d}" for m, d in CASES]
SCALARS = ("input_energy", "work", "dissipated", "stored_energy")
KINDS = ("inertia", "dissipation", "elasticity")


def flat(e):
    """Every energy of a result dict of naive.py as one vector."""
    return np.concatenate([np.ravel(e["energy_point"]), [e[q] for q in SCALARS]])


def rel_err(a, b):
    """Largest |a - b| / |b| over the entries where b != 0 (where b == 0, a must be 0 as well)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.all(a[b == 0] == 0), (a, b)
    m = b != 0
    return float(np.max(np.abs(a[m] - b[m]) / np.abs(b[m]))) if m.any() else 0.0


def steady_initial_state(M, C, K, fi, comps):
    ph = nv.steady_phasors(M, C, K, fi, comps)
    return sum(np.imag(U) for _, U, _, _ in ph), sum(np.imag(V) for _, _, V, _ in ph)


MULTI = [(200.0, 30.0, 0.0), (80.0, 90.0, 0.7), (30.0, 150.0, -1.2)]


# ---------------------------------------------------------------------------
# (a) the reference against itself and closed forms
# ---------------------------------------------------------------------------


def test_reference_does_not_import_the_package():
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); import naive; "
        "assert not [m for m in sys.modules if m.split('.')[0] == 'hte_sweep']"
    )
    subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent)], check=True)


@pytest.mark.parametrize("model, direction", CASES, ids=CASE_IDS)
def test_assembly_equals_the_printed_equations(model, direction):
    M, C, K, fi = nv.system(model, direction, 5.0)
    M2, C2, K2, fi2 = nv.equations_of_motion(model, direction, 5.0)
    np.testing.assert_array_equal(M, M2)
    np.testing.assert_array_equal(C, C2)
    np.testing.assert_array_equal(K, K2)
    assert fi == fi2 == M.shape[0] - 1
    p = nv.MODELS[model][direction]
    tool = p["m2"] if model == nv.MODEL1_NAME else p["m3"] + p["m4"]
    assert M[fi, fi] == tool + 5.0


@pytest.mark.parametrize(
    "model, direction, comps",
    [
        (nv.MODEL1_NAME, "x", [(200.0, 30.0, 0.0)]),
        (nv.MODEL2_NAME, "x", [(200.0, 30.0, 0.0)]),
        (nv.MODEL2_NAME, "z", MULTI),
    ],
    ids=["model1-x", "model2-x", "model2-z-multi"],
)
def test_trajectory_solves_the_equations(model, direction, comps):
    """The exact solution against scipy's DOP853 at tight tolerances, and chunking changes nothing."""
    M, C, K, fi = nv.system(model, direction, 5.0)
    t, u, v, a, F = nv.trajectory(M, C, K, fi, comps, 0.1, samples_per_period=256)
    n = M.shape[0]
    Minv = np.linalg.inv(M)

    def rhs(tt, y):
        force = np.zeros(n)
        force[fi] = nv.forcing(comps, tt)
        return np.concatenate([y[n:], Minv @ (force - C @ y[n:] - K @ y[:n])])

    pick = slice(None, None, 37)
    sol = solve_ivp(rhs, (0.0, t[-1]), np.zeros(2 * n), method="DOP853", rtol=1e-13, atol=1e-20, t_eval=t[pick])
    ours = np.vstack([u, v])[:, pick]
    scale = np.abs(ours).max(axis=1, keepdims=True)
    assert np.max(np.abs(sol.y - ours) / scale) < 1e-10
    np.testing.assert_allclose(F, nv.forcing(comps, t), rtol=0, atol=1e-12 * sum(c[0] for c in comps))
    np.testing.assert_allclose(M @ a + C @ v + K @ u, np.outer(np.eye(n)[fi], F), atol=1e-9)
    # chunk boundaries are invisible
    chunks = list(nv.trajectory_chunks(M, C, K, fi, comps, 0.1, 256, chunk_steps=64))
    assert len(chunks) > 3
    u_small = np.concatenate([c[3][:, (0 if i == 0 else 1) :] for i, c in enumerate(chunks)], axis=1)
    np.testing.assert_allclose(u_small, u, rtol=0, atol=1e-13 * np.abs(u).max())


def test_started_on_the_steady_state_the_trajectory_stays_on_it():
    M, C, K, fi = nv.system(nv.MODEL1_NAME, "x", 5.0)  # zero eigenvalue: k2 = 0
    t, u, _v, _a, _F = nv.trajectory(M, C, K, fi, MULTI, 2.0, 256, t0_state=steady_initial_state(M, C, K, fi, MULTI))
    ph = nv.steady_phasors(M, C, K, fi, MULTI)
    u_ss = sum(np.imag(U[:, None] * np.exp(1j * w * t)) for w, U, _, _ in ph)
    np.testing.assert_allclose(u, u_ss, rtol=0, atol=1e-12 * np.abs(u_ss).max())


def test_zero_eigenvalue_model1_x():
    """Model 1 x: ELA of point 2 is exactly zero, and the tool keeps a constant offset after start-up."""
    M, C, K, fi = nv.system(nv.MODEL1_NAME, "x", 5.0)
    assert K[1, 1] == 0.0
    e = nv.energies(M, C, K, fi, nv.single_sine(200.0, 30.0), 1.0, 512)
    assert e["energy_point"][2, 1] == 0.0
    assert e["energy_point"][2, 0] > 0.0
    # the zero mode (u2 alone, no spring of its own): the same period mean of u2 over late periods
    _t, u, _v, _a, _F = nv.trajectory(M, C, K, fi, nv.single_sine(200.0, 30.0), 8.0, 120)
    per = 120
    late = u[1][-1 - 4 * per : -1].reshape(4, per).mean(axis=1)
    np.testing.assert_allclose(late, late[0], rtol=1e-6)
    assert abs(late[0]) > 0.1 * np.abs(u[1]).max()


@pytest.mark.parametrize("model, direction", CASES, ids=CASE_IDS)
def test_energy_balance(model, direction):
    """work = dissipated + stored (signed, no absolute values) to 1e-9; also for several components."""
    M, C, K, fi = nv.system(model, direction, 5.0)
    for comps in (nv.single_sine(200.0, 30.0), MULTI):
        e = nv.energies(M, C, K, fi, comps, 1.0, 1024)
        assert abs(e["work"] - e["dissipated"] - e["stored_energy"]) < 1e-9 * abs(e["work"])


def test_dissipated_is_the_sum_over_dampers():
    model, direction = nv.MODEL2_NAME, "y"
    M, C, K, fi = nv.system(model, direction, 5.0)
    _t, _u, v, _a, _F = nv.trajectory(M, C, K, fi, nv.single_sine(200.0, 30.0), 0.2, 64)
    _, elements, _, _ = nv.chain(model, direction)
    by_element = sum(c * (v[i] - (0.0 if j is None else v[j])) ** 2 for i, j, _, c in elements)
    np.testing.assert_allclose(np.einsum("in,ij,jn->n", v, C, v), by_element, rtol=1e-12, atol=1e-14 * by_element.max())


@pytest.mark.parametrize(
    "model, direction", [(nv.MODEL1_NAME, "x"), (nv.MODEL2_NAME, "z")], ids=["model1-x", "model2-z"]
)
def test_amplitude_squared_scaling(model, direction):
    M, C, K, fi = nv.system(model, direction, 3.0)
    big = flat(nv.energies(M, C, K, fi, nv.single_sine(200.0, 45.0), 1.0, 256))
    small = flat(nv.energies(M, C, K, fi, nv.single_sine(50.0, 45.0), 1.0, 256))
    assert rel_err(small * 16.0, big) < 1e-12
    multi = flat(nv.steady_state_energies(M, C, K, fi, MULTI, 1.0))
    half = flat(nv.steady_state_energies(M, C, K, fi, [(a / 2, f, p) for a, f, p in MULTI], 1.0))
    assert rel_err(half * 4.0, multi) < 1e-12


def closed_form_mean_abs(X, Y):
    """Period mean of |Im(X e^{iθ}) Im(Y e^{iθ})| (docs/physics.md, section 5.2)."""
    a = np.arccos(np.clip(np.cos(np.angle(X) - np.angle(Y)), -1.0, 1.0))
    return np.abs(X) * np.abs(Y) * (np.sin(a) + np.cos(a) * (np.pi / 2 - a)) / np.pi


@pytest.mark.parametrize("model, direction", CASES, ids=CASE_IDS)
def test_period_means_equal_the_closed_form(model, direction):
    M, C, K, fi = nv.system(model, direction, 5.0)
    comps = nv.single_sine(200.0, 30.0)
    ss = nv.steady_state_energies(M, C, K, fi, comps, 300.0)
    w = 2 * np.pi * 30.0
    U = np.linalg.solve(K - w**2 * M + 1j * w * C, 200.0 * np.eye(M.shape[0])[fi])
    V, A = 1j * w * U, -(w**2) * U
    T = 300.0
    closed = (
        np.stack(
            [
                np.diag(M) * closed_form_mean_abs(A, V),
                np.diag(C) * np.abs(V) ** 2 / 2,
                np.diag(K) * closed_form_mean_abs(U, V),
            ]
        )
        * T
    )
    assert rel_err(ss["energy_point"], closed) < 1e-10
    assert ss["input_energy"] == pytest.approx(closed_form_mean_abs(200.0, V[fi]) * T, rel=1e-10)
    assert ss["work"] == pytest.approx(0.5 * np.real(200.0 * np.conj(V[fi])) * T, rel=1e-10)
    assert ss["dissipated"] == pytest.approx(0.5 * np.real(np.conj(V) @ C @ V) * T, rel=1e-10)
    assert ss["work"] == pytest.approx(ss["dissipated"], rel=1e-10)


@pytest.mark.parametrize("comps", [nv.single_sine(200.0, 30.0), MULTI], ids=["sine", "multi"])
def test_time_domain_on_the_steady_state_equals_the_period_average(comps):
    """Started on the steady state, a whole number of periods of the time-domain quadrature gives the
    period-average energies: two independent computations of the same numbers."""
    for model, direction in [(nv.MODEL1_NAME, "x"), (nv.MODEL2_NAME, "z")]:
        M, C, K, fi = nv.system(model, direction, 5.0)
        td = nv.energies(M, C, K, fi, comps, 0.2, 2048, t0_state=steady_initial_state(M, C, K, fi, comps))
        ss = nv.steady_state_energies(M, C, K, fi, comps, 0.2)
        assert rel_err(td["energy_point"], ss["energy_point"]) < 2e-9
        for q in ("input_energy", "work", "dissipated"):
            assert td[q] == pytest.approx(ss[q], rel=2e-9)


def test_steady_state_average_is_converged():
    M, C, K, fi = nv.system(nv.MODEL2_NAME, "x", 5.0)
    a = flat(nv.steady_state_energies(M, C, K, fi, MULTI, 1.0, samples_per_period=4096))
    b = flat(nv.steady_state_energies(M, C, K, fi, MULTI, 1.0, samples_per_period=16384))
    assert rel_err(a, b) < 1e-11


@pytest.fixture(scope="module")
def richardson_levels():
    """The seed-study cases over 1 s at 2048 (the default), 4096 and 8192 samples per period."""
    return {
        case: [flat(nv.case_energies(*case, 30.0, 200.0, 5.0, 1.0, s)) for s in (2048, 4096, 8192)] for case in CASES
    }


@pytest.mark.parametrize("model, direction", CASES, ids=CASE_IDS)
def test_richardson_accuracy(richardson_levels, model, direction):
    """Halving h twice: the default grid is within 1e-8 of the finest, and the step h/2 -> h/4 changes
    every energy by less than 2e-9, so the default's own error is below 1e-8."""
    e1, e2, e4 = richardson_levels[model, direction]
    assert rel_err(e1, e4) < 1e-8
    assert rel_err(e2, e4) < 2e-9


def test_richardson_is_needed():
    """Without the extrapolation step the trapezoid values are visibly off (second order)."""
    M, C, K, fi = nv.system(nv.MODEL2_NAME, "z", 5.0)
    comps = nv.single_sine(200.0, 30.0)
    plain = flat(nv.energies(M, C, K, fi, comps, 1.0, 256, extrapolate=False))
    fine = flat(nv.energies(M, C, K, fi, comps, 1.0, 4096))
    assert rel_err(plain, fine) > 1e-5


# ---------------------------------------------------------------------------
# (b) the package against the reference, through hte_sweep.simulate only
# ---------------------------------------------------------------------------

PACKAGE_CASES = [(30.0, 200.0, 5.0), (250.0, 200.0, 3.0)]  # frequency [Hz], F0 [N], tool mass [kg]
PACKAGE_IDS = ["30Hz-5kg", "250Hz-3kg"]
DURATION = 2.0
REFERENCE_SAMPLES = 1024  # per period: within 4e-9 (30 Hz) and 8e-10 (250 Hz) of 8192 per period
# Largest relative error measured at the default dt, 2 s, both cases: rk4 4.5e-7, newmark 2.8e-6,
# exact 2.0e-6 (its quadrature; its end state agrees to 2e-13). All three within 1e-5.
TOLERANCE = 1e-5
TIME_STEPPING = [name for name, m in integrators.INTEGRATORS.items() if isinstance(m, TimeStepping)]

_reference_cache: dict = {}


def reference(frequency, amplitude, tool_mass, steady=False):
    key = (frequency, amplitude, tool_mass, steady)
    if key not in _reference_cache:
        _reference_cache[key] = {
            case: nv.case_energies(*case, frequency, amplitude, tool_mass, DURATION, REFERENCE_SAMPLES, steady=steady)
            for case in CASES
        }
    return _reference_cache[key]


def simulate(integrator, frequency, amplitude, tool_mass):
    import hte_sweep

    return hte_sweep.simulate(
        models=list(MODELS),
        directions=list(nv.DIRECTIONS),
        frequency=frequency,
        amplitude=amplitude,
        tool_mass=tool_mass,
        duration=DURATION,
        integrator=integrator,
    )


def package_errors(ds, ref):
    """Largest relative error per quantity of a simulate result against the reference dict."""
    assert list(ds.kind.values) == list(KINDS)
    worst = dict.fromkeys(("energy_point",) + SCALARS, 0.0)
    for (model, direction), e in ref.items():
        case = ds.sel(model=model, direction=direction).squeeze()
        assert int(case.status) == 0
        ep = np.asarray(case.energy_point.transpose("kind", "point").values, float)
        n = e["energy_point"].shape[1]
        assert np.all(np.isnan(ep[:, n:]))  # model 1 has no point 3
        worst["energy_point"] = max(worst["energy_point"], rel_err(ep[:, :n], e["energy_point"]))
        for q in SCALARS:
            worst[q] = max(worst[q], rel_err(float(case[q]), e[q]))
    return worst


@pytest.mark.parametrize("integrator", TIME_STEPPING)
@pytest.mark.parametrize("frequency, amplitude, tool_mass", PACKAGE_CASES, ids=PACKAGE_IDS)
def test_time_domain_integrators_against_reference(integrator, frequency, amplitude, tool_mass):
    ds = simulate(integrator, frequency, amplitude, tool_mass)
    worst = package_errors(ds, reference(frequency, amplitude, tool_mass))
    print(integrator, frequency, {q: f"{v:.2e}" for q, v in worst.items()})
    assert max(worst.values()) < TOLERANCE, worst


@pytest.mark.parametrize("frequency, amplitude, tool_mass", PACKAGE_CASES, ids=PACKAGE_IDS)
def test_harmonic_against_reference_steady_state(frequency, amplitude, tool_mass):
    ds = simulate("harmonic", frequency, amplitude, tool_mass)  # the steady state, no transient
    ref = reference(frequency, amplitude, tool_mass, steady=True)
    worst = package_errors(ds, ref)
    print("harmonic", frequency, {q: f"{v:.2e}" for q, v in worst.items()})
    assert max(worst.values()) < 1e-9, worst
    assert all(e["stored_energy"] == 0.0 for e in ref.values())
