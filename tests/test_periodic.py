"""The periodic steady state: extrapolated whole periods against stepping through every one.

Reference: the same call with ``steady_state="off"`` (every period stepped),
and the physics of docs/physics.md, section 6: after the transient every
period adds the same energy.
"""

import numpy as np
import pytest
import yaml

import hte_sweep
from hte_sweep.engine.periodic import next_chunk
from hte_sweep.results.compute import compute
from hte_sweep.study.build import build

from .conftest import MODEL1, MODEL2

ENERGIES = ("energy_point", "input_energy", "work", "dissipated", "stored_energy")
ROTARY = {
    "rotary": {
        "components": [
            {"ratio": 1},
            {"ratio": 2, "amplitude": 0.5, "phase": 90},
            {"ratio": 3, "amplitude": 0.25, "phase": 45},
        ]
    }
}


def max_rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    mask = np.isfinite(b) & (b != 0)
    assert np.all(np.abs(a[np.isfinite(b) & (b == 0)]) <= 1e-300)
    return float(np.max(np.abs(a[mask] - b[mask]) / np.abs(b[mask]), initial=0.0))


@pytest.mark.slow
@pytest.mark.parametrize("duration", [1.0, 30.0, 300.0])
def test_auto_agrees_with_off_over_models_directions_frequencies_and_tool_masses(duration):
    grid = dict(
        models=[MODEL1, MODEL2],
        directions=["x", "y", "z"],
        frequency=[10.0, 31.5, 100.0, 500.0],
        amplitude=200.0,
        tool_mass=[1.0, 8.0],
        duration=duration,
    )
    auto, off = hte_sweep.simulate(**grid), hte_sweep.simulate(**grid, steady_state="off")
    for name in ENERGIES:
        assert max_rel(auto[name].values, off[name].values) < 1e-7, name
    assert np.all(auto.dt.values == off.dt.values)
    assert np.all(off.simulated_time.values == duration)
    assert np.all(auto.simulated_time.values <= duration)
    if duration == 300.0:
        # Every case settles within about 23 s (the slowest decay, 1.1 1/s, docs/physics.md section 6).
        assert float(auto.simulated_time.max()) < 30.0
    if duration == 1.0:
        assert np.all(auto.simulated_time.values == duration)  # shorter than any transient


def test_a_waveform_of_several_components_settles_too():
    grid = dict(directions=["x", "z"], frequency=[20.0, 63.0], tool_mass=5.0, duration=60.0, forcing=ROTARY)
    auto, off = hte_sweep.simulate(**grid), hte_sweep.simulate(**grid, steady_state="off")
    for name in ENERGIES:
        assert max_rel(auto[name].values, off[name].values) < 1e-7, name
    assert float(auto.simulated_time.max()) < 30.0


def test_a_force_without_a_common_period_runs_the_whole_duration():
    ds = hte_sweep.simulate(directions="z", duration=5.0, forcing={"components": [{"ratio": 1}, {"hz": 31.4159265}]})
    assert np.all(ds.simulated_time.values == 5.0)


def test_an_explicit_dt_runs_the_whole_duration():
    ds = hte_sweep.simulate(directions="z", duration=30.0, dt=1e-4)
    assert np.all(ds.simulated_time.values == 30.0) and np.all(ds.dt.values == 1e-4)


def test_the_duration_need_not_be_whole_periods():
    # 31.7 Hz over 10.01 s: 317.317 periods, the last partial one in shorter steps.
    grid = dict(directions=["y", "z"], frequency=31.7, duration=10.01)
    auto, off = hte_sweep.simulate(**grid), hte_sweep.simulate(**grid, steady_state="off")
    for name in ENERGIES:
        assert max_rel(auto[name].values, off[name].values) < 1e-7, name
    exact = hte_sweep.simulate(**grid, integrator="exact", dt=1e-5)
    for name in ENERGIES:
        assert max_rel(off[name].values, exact[name].values) < 1e-5, name
    assert float(np.abs(auto.balance_residual).max()) < 1e-6


def test_numbers_do_not_depend_on_the_other_cases_of_a_call():
    study = build(
        models=[MODEL1, MODEL2],
        directions=["x", "y", "z"],
        frequency=[12.5, 40.0, 200.0],
        amplitude=100.0,
        tool_mass=[2.0, 6.0],
        duration=40.0,
        forcing=ROTARY,
    )
    together = compute(study, threads=2)
    order = np.random.default_rng(1).permutation(study.grid.size)
    shuffled = compute(study, study.cases(order), study.case_plan(order), threads=1)
    for name, value in together.items():
        np.testing.assert_array_equal(shuffled[name], value[order], err_msg=name)
    for n in (0, 5, study.grid.size - 1):
        alone = compute(study, study.cases([n]), study.case_plan([n]), threads=1)
        for name, value in together.items():
            np.testing.assert_array_equal(alone[name][0], value[n], err_msg=name)
    assert float(together["simulated_time"].min()) < 40.0  # some lanes did settle


def user_model(tmp_path, c):
    """One mass on a spring and a damper of ``c`` N s/m to ground."""
    path = tmp_path / "light.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "models": {
                    "light": {
                        "directions": {
                            "z": {
                                "points": [{"mass": 1.0}],
                                "elements": [{"between": ["ground", 1], "k": 40000.0, "c": c}],
                                "tool_point": 1,
                                "force_point": 1,
                            }
                        }
                    }
                }
            }
        )
    )
    return path


def test_a_slow_transient_is_simulated_to_the_end(tmp_path):
    # c = 0.05 N s/m with 6 kg: decay rate c / 2M = 0.004 1/s, far slower than 20 s.
    ds = hte_sweep.simulate(
        models="light", directions="z", frequency=30.0, duration=20.0, model_files=[user_model(tmp_path, 0.05)]
    )
    off = hte_sweep.simulate(
        models="light",
        directions="z",
        frequency=30.0,
        duration=20.0,
        model_files=[user_model(tmp_path, 0.05)],
        steady_state="off",
    )
    assert ds.simulated_time.item() == 20.0 and ds.status.item() == 0
    assert max_rel(ds.energy.values, off.energy.values) < 1e-12


def test_an_undamped_model_never_settles_and_runs_without_error(tmp_path):
    ds = hte_sweep.simulate(
        models="light", directions="z", frequency=30.0, duration=10.0, model_files=[user_model(tmp_path, 0.0)]
    )
    assert ds.simulated_time.item() == 10.0 and ds.status.item() == 0
    assert ds.energy.sel(kind="inertia").item() > 0


def test_chunks_grow_by_a_quarter():
    assert [next_chunk(d) for d in (0, 8, 31, 32, 64, 320)] == [8, 8, 8, 8, 16, 80]


def test_settling_periods_of_a_stack_are_those_of_each_system():
    from hte_sweep.study.build import settling_periods
    from hte_sweep.study.models import builtin_library

    lib = builtin_library()
    systems = [
        lib.system(m, d, mass)
        for m in ("iso10068_2012_model1", "iso10068_2012_model2")
        for d in ("x", "z")
        for mass in (1.0, 8.0)
    ]
    eigenvalues = np.stack([s.eigenvalues() for s in systems[4:]])  # one point count: model 2
    periods = np.array([1 / 30, 1 / 500])
    stacked = settling_periods(eigenvalues, periods)
    assert stacked.shape == (len(eigenvalues), 2)
    for row, one in zip(stacked, eigenvalues):
        assert row.tolist() == settling_periods(one, periods).tolist()
    undamped = np.array([[1j, -1j, 0.0, 0.0]])
    assert settling_periods(undamped, periods)[0, 0] == np.iinfo(np.int64).max // 4
