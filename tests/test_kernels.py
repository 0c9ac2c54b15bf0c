"""The time-domain kernels against independent references.

References: the matrix-exponential ("exact") discretisation at a fine step,
the closed-form steady state, the signed energy balance, convergence order,
linearity in F0 and the structure of model 1, direction x (docs/physics.md,
sections 4-7 and 10). The naive reference of tests/naive.py is in
test_naive.py.
"""

import platform
import re
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from hte_sweep.engine import integrators
from hte_sweep.engine.forcing import SINE
from hte_sweep.engine.integrators import TimeStepping
from hte_sweep.engine.kernels import codegen
from hte_sweep.results.compute import compute
from hte_sweep.results.variables import STATUS_NONFINITE, STATUS_OK
from hte_sweep.study.build import build

from .conftest import MODEL1, MODEL2, SEED, max_rel

x86_64_only = pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"), reason="reads x86-64 assembly")

SEED_DURATION = 300.0
ENERGY_KEYS = ("energy_point", "input_energy", "work", "dissipated")
TIME_STEPPING = [name for name, m in integrators.INTEGRATORS.items() if isinstance(m, TimeStepping)]


def run(grid=SEED, **options):
    """Every result of ``grid`` (keyword arguments of ``build``) computed in this process."""
    return compute(build(**{**grid, **options}))


@pytest.fixture(scope="module")
def converged():
    """The seed study with the exact discretisation at dt = 1e-5 s."""
    return run(integrator="exact", duration=SEED_DURATION, dt=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("integrator", TIME_STEPPING)
def test_seed_study_at_defaults_matches_converged_exact(converged, integrator):
    res = run(integrator=integrator, duration=SEED_DURATION)
    assert np.all(res["status"] == STATUS_OK)
    for key in ENERGY_KEYS:
        assert max_rel(res[key], converged[key]) < 1e-4, key
    assert np.max(np.abs(res["balance_residual"])) < 1e-6


def test_converged_reference_balances_energy(converged):
    assert np.max(np.abs(converged["balance_residual"])) < 1e-9


def test_transient_adds_to_elasticity_only(converged):
    # docs/physics.md, section 6: inertia and dissipation within ~0.1 % of the
    # steady state, elasticity visibly above it because of the start-up drift.
    steady = run(integrator="harmonic", duration=SEED_DURATION)
    ratio = converged["energy"] / steady["energy"]
    assert np.all(np.abs(ratio[:, :2] - 1) < 2e-3)
    assert np.all(ratio[:, 2] > 1.003)


@pytest.mark.parametrize("integrator", TIME_STEPPING)
def test_period_mean_power_after_transient_matches_closed_form(integrator):
    t1, t2 = 20.0, 21.0  # 30 whole periods at 30 Hz, long after the transient
    # The default steps per period, as one dt for both runs so that the
    # difference holds the steady power alone.
    dt = 1 / (30.0 * integrators.get(integrator).steps_per_period)
    e1 = run(integrator=integrator, duration=t1, dt=dt)
    e2 = run(integrator=integrator, duration=t2, dt=dt)
    steady = run(integrator="harmonic", duration=t2 - t1)
    for key in ("energy_point", "input_energy", "work", "dissipated"):
        assert max_rel(e2[key] - e1[key], steady[key]) < 1e-5, key


def convergence_order(integrator: str) -> np.ndarray:
    """Observed orders of ``integrator`` from three halvings of dt, against exact at a fine step."""
    grid = dict(models=[MODEL1], directions=["y"], frequency=[30.0], amplitude=[200.0], tool_mass=[5.0])
    duration = 0.5
    ref = run(grid, integrator="exact", duration=duration, dt=duration / 2**19)
    per_period = 16  # doubled until the integrator allows it
    while per_period < integrators.get(integrator).min_steps_per_period:
        per_period *= 2
    h0 = 1 / (30 * per_period)
    errors = []
    for k in range(3):
        res = run(grid, integrator=integrator, duration=duration, dt=h0 / 2**k)
        errors.append(
            max(abs(res[key].ravel()[0] / ref[key].ravel()[0] - 1) for key in ("work", "dissipated", "input_energy"))
        )
    return np.log2(np.array(errors[:-1]) / np.array(errors[1:]))


@pytest.mark.parametrize("integrator", TIME_STEPPING)
def test_convergence_order(integrator):
    order = integrators.get(integrator).order
    observed = convergence_order(integrator)
    assert np.all(np.abs(observed - order) < 0.3), observed


def test_energies_scale_as_amplitude_squared():
    res = run(
        dict(
            models=[MODEL1, MODEL2], directions=["x", "z"], frequency=[40.0], amplitude=[100.0, 300.0], tool_mass=[2.0]
        ),
        duration=2.0,
    )
    for key in ENERGY_KEYS + ("stored_energy",):
        lo, hi = res[key][0::2], res[key][1::2]
        assert max_rel(hi, 9 * lo) < 1e-10, key


def test_model1_x_tool_point_has_no_elasticity():
    grid = dict(models=[MODEL1], directions=["x"], frequency=[30.0, 80.0], amplitude=[200.0], tool_mass=[5.0])
    for integrator in TIME_STEPPING:
        res = run(grid, integrator=integrator, duration=2.0)
        assert np.all(res["energy_point"][:, 2, 1] == 0.0)
        assert np.all(res["energy_point"][:, 2, 0] > 0.0)


def test_zero_force_gives_zero_energy():
    grid = dict(models=[MODEL1, MODEL2], directions=["y"], frequency=[30.0], amplitude=[0.0], tool_mass=[5.0])
    for integrator in integrators.names():
        if integrator == "spectral":  # of random forces; test_random.py has its zero force
            continue
        res = run(grid, integrator=integrator, duration=1.0)
        assert np.all(res["status"] == STATUS_OK)
        for key in ENERGY_KEYS + ("stored_energy", "balance_residual"):
            assert np.all(np.nan_to_num(res[key]) == 0.0), key


def test_batch_is_bitwise_the_same_as_one_case_at_a_time():
    study = build(
        models=[MODEL1, MODEL2],
        directions=["x", "y", "z"],
        frequency=[25.0, 31.5],
        amplitude=[200.0],
        tool_mass=[2.0, 5.0],
        duration=0.5,
    )
    together = compute(study, threads=2)
    order = np.random.default_rng(0).permutation(study.grid.size)
    shuffled = compute(study, study.cases(order), study.case_plan(order), threads=1)
    for key, value in together.items():
        np.testing.assert_array_equal(shuffled[key], value[order], err_msg=key)
    for n in (0, 7, study.grid.size - 1):
        alone = compute(study, study.cases([n]), study.case_plan([n]))
        for key, value in together.items():
            np.testing.assert_array_equal(alone[key][0], value[n], err_msg=key)


def test_unstable_explicit_dt_is_refused():
    with pytest.raises(
        ValueError, match=r"dt: .*model iso10068_2012_model2, direction x.*largest stable dt is 0.00108"
    ):
        build(
            models=[MODEL2],
            directions=["x"],
            frequency=[30.0],
            amplitude=[200.0],
            tool_mass=[5.0],
            duration=1.0,
            dt=2e-3,
        )


def test_diverging_case_is_flagged_not_fatal():
    res = run(
        dict(models=[MODEL2], directions=["x", "y"], frequency=[30.0], amplitude=[200.0], tool_mass=[5.0]),
        duration=5.0,
        dt=1.5e-3,
        check_stability=False,
    )
    assert res["status"].tolist() == [STATUS_NONFINITE, STATUS_OK]
    assert np.all(np.isnan(res["energy"][0])) and np.all(np.isfinite(res["energy"][1]))


def test_harmonic_matches_closed_form_power(lib):
    s = lib.system(MODEL2, "z", 5.0)
    out = integrators.get("harmonic").energies(s, SINE, 30.0, 200.0, 1.0)
    # Mean input power of a steady state equals the mean dissipated power.
    assert out["work"] == pytest.approx(out["dissipated"], rel=1e-12)


def rk4_assembly(tmp_path, monkeypatch, p: int, fp: int) -> str:
    """The assembly of the rk4 kernel on ``p`` points, compiled afresh (numba shows none for a
    kernel loaded from its disk cache)."""
    monkeypatch.setenv("HTE_SWEEP_CACHE_DIR", str(tmp_path))
    codegen.clear_cache()
    rk4 = integrators.get("rk4")
    try:
        kern = codegen.kernel(rk4, SINE, p, fp)
        rows = len(codegen.layout(rk4, SINE, p).rows)
        kern(np.zeros(rows * codegen.TILE), np.zeros(4), 1, 0, 1)
        return kern.inspect_asm(kern.signatures[0])
    finally:
        codegen.clear_cache()


def fma_counts(asm: str) -> tuple[int, int]:
    """(packed, scalar) fused multiply-adds in a kernel's assembly."""
    return len(re.findall(r"\bvfmadd\w*pd\b", asm)), len(re.findall(r"\bvfmadd\w*sd\b", asm))


# A kernel that did not vectorise across its lanes has (almost) no packed FMAs. One that did keeps a
# few scalar ones where the vector width is narrower than the tile: (76, 0) with 512-bit vectors,
# (68, 8) with 256-bit ones.
def vectorised(packed: int, scalar: int) -> bool:
    return packed > 50 and scalar < packed / 5


@x86_64_only
def test_kernel_vectorises_across_lanes(tmp_path, monkeypatch):
    packed, scalar = fma_counts(rk4_assembly(tmp_path, monkeypatch, 2, 1))
    assert vectorised(packed, scalar), (packed, scalar)


@pytest.mark.slow
@x86_64_only
@pytest.mark.parametrize("cpu", ["haswell", "x86-64-v4"])
def test_kernel_vectorises_across_lanes_for_avx2_and_avx512_targets(tmp_path, cpu):
    # The same check with the kernel compiled for another x86-64 CPU than this one (numba's
    # NUMBA_CPU_NAME), so that it holds on AVX2 and AVX-512 hosts alike wherever it runs.
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json, re, sys\n"
        "import numpy as np\n"
        "from hte_sweep.engine import integrators\n"
        "from hte_sweep.engine.forcing import SINE\n"
        "from hte_sweep.engine.kernels import codegen\n"
        "rk4 = integrators.get('rk4')\n"
        "kern = codegen.kernel(rk4, SINE, 2, 1)\n"
        "kern(np.zeros(len(codegen.layout(rk4, SINE, 2).rows) * codegen.TILE), np.zeros(4), 1, 0, 1)\n"
        "print(json.dumps(kern.inspect_asm(kern.signatures[0])))\n"
    )
    env = {**os.environ, "NUMBA_CPU_NAME": cpu, "HTE_SWEEP_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    packed, scalar = fma_counts(json.loads(out.stdout.strip().splitlines()[-1]))
    assert vectorised(packed, scalar), (cpu, packed, scalar)


@pytest.mark.slow
@x86_64_only
def test_kernel_frame_is_aligned_for_its_vector_spills(tmp_path, monkeypatch):
    # Unaligned 512-bit spills straddle cache lines; how many did depended on the calling thread's stack.
    asm = rk4_assembly(tmp_path, monkeypatch, 3, 2)
    assert re.search(r"\band\w*\s+\$-64,\s*%rsp", asm)
    spills = re.findall(r"\b(vmov\w+)\s+%zmm\d+,\s*-?\d*\(%r[sb]p\)", asm)
    if "zmm" in asm:  # a CPU with 512-bit vectors
        assert spills and not [m for m in spills if m.startswith("vmovu")], sorted(set(spills))


@pytest.mark.slow
def test_threads_that_first_need_one_kernel_load_it_once(tmp_path, monkeypatch):
    monkeypatch.setenv("HTE_SWEEP_CACHE_DIR", str(tmp_path))
    codegen.clear_cache()
    rk4 = integrators.get("rk4")
    start = threading.Barrier(3)

    def load(_):
        start.wait()
        return codegen.kernel(rk4, SINE, 2, 1)

    try:
        with ThreadPoolExecutor(3) as pool:
            kernels = list(pool.map(load, range(3)))
    finally:
        codegen.clear_cache()
    assert kernels[0] is kernels[1] is kernels[2]
    assert sorted(p.suffix for p in (tmp_path / "kernels").iterdir() if p.is_file()) == [".py"]
