"""The time-domain kernels against independent references.

References: the matrix-exponential ("exact") discretisation at a fine step,
the closed-form steady state, the signed energy balance, convergence order,
linearity in F0 and the structure of model 1, direction x.
"""

import re

import numpy as np
import pytest

from hte_sweep.cases import Grid
from hte_sweep.dataset import STATUS_NONFINITE, STATUS_OK
from hte_sweep.engine import compute
from hte_sweep.kernels import codegen, harmonic
from hte_sweep.stepping import STEPS_PER_PERIOD

from .conftest import MODEL1, MODEL2, SEED, max_rel

SEED_DURATION = 300.0
ENERGY_KEYS = ("energy_point", "input_energy", "work", "dissipated")


@pytest.fixture(scope="module")
def converged(lib, seed_cases):
    """The seed study with the exact discretisation at dt = 1e-5 s."""
    return compute(seed_cases, lib, integrator="exact", duration=SEED_DURATION, dt=1e-5)


@pytest.mark.parametrize("integrator", ["rk4", "newmark", "exact"])
def test_seed_study_at_defaults_matches_converged_exact(lib, seed_cases, converged, integrator):
    res = compute(seed_cases, lib, integrator=integrator, duration=SEED_DURATION)
    assert np.all(res["status"] == STATUS_OK)
    for key in ENERGY_KEYS:
        assert max_rel(res[key], converged[key]) < 1e-4, key
    assert np.max(np.abs(res["balance_residual"])) < 1e-6


def test_converged_reference_balances_energy(converged):
    assert np.max(np.abs(converged["balance_residual"])) < 1e-9


def test_transient_adds_to_elasticity_only(lib, seed_cases, converged):
    # physics.md section 3: inertia and dissipation within ~0.1 % of the
    # steady state, elasticity visibly above it because of the start-up drift.
    steady = compute(seed_cases, lib, integrator="harmonic", duration=SEED_DURATION)
    ratio = converged["energy"] / steady["energy"]
    assert np.all(np.abs(ratio[:, :2] - 1) < 2e-3)
    assert np.all(ratio[:, 2] > 1.003)


@pytest.mark.parametrize("integrator", ["rk4", "newmark", "exact"])
def test_period_mean_power_after_transient_matches_closed_form(lib, seed_cases, integrator):
    t1, t2 = 20.0, 21.0  # 30 whole periods at 30 Hz, long after the transient
    # The default steps per period, as one dt for both runs so that the
    # difference holds the steady power alone.
    dt = 1 / (30.0 * STEPS_PER_PERIOD[integrator])
    e1 = compute(seed_cases, lib, integrator=integrator, duration=t1, dt=dt)
    e2 = compute(seed_cases, lib, integrator=integrator, duration=t2, dt=dt)
    steady = compute(seed_cases, lib, integrator="harmonic", duration=t2 - t1)
    for key in ("energy_point", "input_energy", "work", "dissipated"):
        assert max_rel(e2[key] - e1[key], steady[key]) < 1e-5, key


@pytest.mark.parametrize("integrator, order", [("rk4", 4), ("newmark", 2), ("exact", 4)])
def test_convergence_order(lib, integrator, order):
    cases = Grid([MODEL1], ["y"], [30.0], [200.0], [5.0]).cases()
    duration = 0.5
    ref = compute(cases, lib, integrator="exact", duration=duration, dt=duration / 2**19)
    h0 = 1 / (30 * 16)
    errors = []
    for k in range(3):
        res = compute(cases, lib, integrator=integrator, duration=duration, dt=h0 / 2**k)
        errors.append(max(abs(res[key].ravel()[0] / ref[key].ravel()[0] - 1) for key in ("work", "dissipated", "input_energy")))
    observed = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(observed - order) < 0.3), observed


def test_energies_scale_as_amplitude_squared(lib):
    cases = Grid([MODEL1, MODEL2], ["x", "z"], [40.0], [100.0, 300.0], [2.0]).cases()
    res = compute(cases, lib, duration=2.0)
    for key in ENERGY_KEYS + ("stored_energy",):
        lo, hi = res[key][0::2], res[key][1::2]
        assert max_rel(hi, 9 * lo) < 1e-10, key


def test_model1_x_tool_point_has_no_elasticity(lib):
    cases = Grid([MODEL1], ["x"], [30.0, 80.0], [200.0], [5.0]).cases()
    for integrator in ("rk4", "newmark", "exact"):
        res = compute(cases, lib, integrator=integrator, duration=2.0)
        assert np.all(res["energy_point"][:, 2, 1] == 0.0)
        assert np.all(res["energy_point"][:, 2, 0] > 0.0)


def test_zero_force_gives_zero_energy(lib):
    cases = Grid([MODEL1, MODEL2], ["y"], [30.0], [0.0], [5.0]).cases()
    for integrator in ("rk4", "newmark", "exact", "harmonic"):
        res = compute(cases, lib, integrator=integrator, duration=1.0)
        assert np.all(res["status"] == STATUS_OK)
        for key in ENERGY_KEYS + ("stored_energy", "balance_residual"):
            assert np.all(np.nan_to_num(res[key]) == 0.0), key


def test_batch_is_bitwise_the_same_as_one_case_at_a_time(lib):
    grid = Grid([MODEL1, MODEL2], ["x", "y", "z"], [25.0, 31.5], [200.0], [2.0, 5.0])
    cases = grid.cases()
    together = compute(cases, lib, duration=0.5, threads=2)
    order = np.random.default_rng(0).permutation(len(cases))
    shuffled = compute(cases.take(order), lib, duration=0.5, threads=1)
    for key, value in together.items():
        np.testing.assert_array_equal(shuffled[key], value[order], err_msg=key)
    for n in (0, 7, len(cases) - 1):
        alone = compute(cases.take([n]), lib, duration=0.5, n_point=3)
        for key, value in together.items():
            np.testing.assert_array_equal(alone[key][0], value[n], err_msg=key)


def test_unstable_explicit_dt_is_refused(lib):
    cases = Grid([MODEL2], ["x"], [30.0], [200.0], [5.0]).cases()
    with pytest.raises(ValueError, match=r"dt: .*model iso10068_2012_model2, direction x.*largest stable dt is 0.00108"):
        compute(cases, lib, duration=1.0, dt=2e-3)


def test_diverging_case_is_flagged_not_fatal(lib):
    cases = Grid([MODEL2], ["x", "y"], [30.0], [200.0], [5.0]).cases()
    res = compute(cases, lib, duration=5.0, dt=1.5e-3, check_stability=False)
    assert res["status"].tolist() == [STATUS_NONFINITE, STATUS_OK]
    assert np.all(np.isnan(res["energy"][0])) and np.all(np.isfinite(res["energy"][1]))


def test_harmonic_matches_closed_form_power(lib):
    s = lib.system(MODEL2, "z", 5.0)
    out = harmonic.steady_state_energies(s, 30.0, 200.0, 1.0)
    # Mean input power of a steady state equals the mean dissipated power.
    assert out["work"] == pytest.approx(out["dissipated"], rel=1e-12)


def test_kernel_vectorises_across_lanes(tmp_path, monkeypatch):
    monkeypatch.setenv("HTE_SWEEP_CACHE_DIR", str(tmp_path))
    codegen.kernel.cache_clear()
    try:
        kern = codegen.kernel("rk4", 2, 1)
        rows = len(codegen.rows("rk4", 2))
        kern(np.zeros(rows * codegen.TILE), 1, 1e-4, 0, 1)
        asm = kern.inspect_asm(kern.signatures[0])
    finally:
        codegen.kernel.cache_clear()
    packed = len(re.findall(r"\bvfmadd\w*pd\b", asm))
    scalar = len(re.findall(r"\bvfmadd\w*sd\b", asm))
    assert packed > 50 and scalar < packed / 10, (packed, scalar)
