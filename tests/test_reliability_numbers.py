"""Numbers that are wrong must not be marked ok: each case here once came back with status 0 and
energies far from an independent reference (tests/naive.py, a closed form)."""

from __future__ import annotations

import numpy as np
import pytest

from hte_sweep import simulate
from hte_sweep.engine import integrators
from hte_sweep.engine.integrators import TimeStepping
from hte_sweep.results.variables import STATUS_OK

from . import naive as nv
from .conftest import MODEL2

# What the coarsest explicit dt keeps every energy within (docs/integrators.md).
TOLERANCE = 0.01
TIME_STEPPING = [name for name, m in integrators.INTEGRATORS.items() if isinstance(m, TimeStepping)]


def flat(ds):
    """The per-point energies and the input energy of a one-case dataset, as naive.py orders them."""
    return np.concatenate([ds.energy_point.values.ravel(), ds.input_energy.values.ravel()])


@pytest.fixture(scope="module")
def model2_z_100hz():
    """Model 2 z, 100 Hz, 200 N, 5 kg, 1 s from rest, by naive.py (exact state, Richardson quadrature)."""
    e = nv.case_energies(MODEL2, "z", 100.0, 200.0, 5.0, 1.0, samples_per_period=2048)
    return np.concatenate([np.ravel(e["energy_point"]), [e["input_energy"]]])


def test_newmark_at_8_steps_per_period_is_refused_or_right(model2_z_100hz):
    """newmark at dt = 1/800 s on a 100 Hz force came back 15 % off with status 0."""
    try:
        ds = simulate([MODEL2], "z", 100.0, 200.0, 5.0, duration=1.0, integrator="newmark", dt=1 / 800)
    except ValueError as exc:
        assert str(exc).startswith("dt: 0.00125 s gives 8 steps per period at 100 Hz"), exc
        return
    assert (np.abs(flat(ds) - model2_z_100hz) / np.abs(model2_z_100hz)).max() < TOLERANCE


@pytest.mark.parametrize("name", TIME_STEPPING)
def test_the_coarsest_explicit_dt_keeps_the_energies_within_the_stated_tolerance(name, model2_z_100hz):
    """At ``min_steps_per_period`` every energy is within TOLERANCE of the converged one;
    a step 1 % coarser is refused. (newmark at 8 steps per period was 15 % off, with status 0.)"""
    fewest = integrators.get(name).min_steps_per_period
    assert fewest >= 8  # the energy sums resolve a sign change of a power per step
    case = ([MODEL2], "z", 100.0, 200.0, 5.0)
    ds = simulate(*case, duration=1.0, integrator=name, dt=1.0 / (100.0 * fewest))
    assert int(ds.status.item()) == STATUS_OK
    err = np.abs(flat(ds) - model2_z_100hz) / np.abs(model2_z_100hz)
    assert err.max() < TOLERANCE, (name, err)
    with pytest.raises(ValueError, match=f"an explicit dt must give at least {fewest} for {name} "):
        simulate(*case, duration=1.0, integrator=name, dt=1.01 / (100.0 * fewest))


def test_the_fewest_steps_per_period_are_in_the_integrators_table():
    for row in integrators.table().splitlines()[2:]:
        name = row.split("`")[1]
        method = integrators.get(name)
        fewest = str(method.min_steps_per_period) if isinstance(method, TimeStepping) else "-"
        assert row.rstrip(" |").rsplit("| ", 1)[1] == fewest, row


# ---------------------------------------------------------------------------------------------
# harmonic on chains that never reach a steady state from rest

ONE_MASS_K = (2 * np.pi * 60.0) ** 2 * 2  # 1 kg and a 1 kg tool: 60 Hz


def one_mass_file(tmp_path, k=ONE_MASS_K, c=0.0):
    import yaml

    path = tmp_path / "one.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "models": {
                    "one": {
                        "directions": {
                            "z": {
                                "points": [{"mass": 1.0}],
                                "elements": [{"between": ["ground", 1], "k": k, "c": c}],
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


def from_rest_and_steady(M, C, K, fi, frequency, duration):
    """naive.py's energies from rest and of the steady state, as (INE, DIS, ELA) sums."""
    comps = nv.single_sine(200.0, frequency)
    rest = nv.energies(M, C, K, fi, comps, duration, samples_per_period=512)
    steady = nv.steady_state_energies(M, C, K, fi, comps, duration, samples_per_period=1024)
    return rest["energy_point"].sum(axis=1), steady["energy_point"].sum(axis=1)


def assert_no_steady_state(ds):
    from hte_sweep.results.variables import STATUS_NO_STEADY_STATE

    assert ds.status.values.ravel().tolist() == [STATUS_NO_STEADY_STATE]
    assert np.isnan(ds.energy.values).all() and np.isnan(ds.input_energy.values).all()


def test_harmonic_flags_an_undamped_mode(tmp_path):
    """One undamped mass at 60 Hz driven at 30 Hz: the free oscillation started from rest never
    decays, so the energies from rest stay far from the steady state's (122.5 J of inertia and
    253.3 J of elasticity against 37.5 and 150.1 J over 10 s); harmonic said status 0."""
    M, C, K, fi = nv.assemble([1.0], [(0, None, ONE_MASS_K, 0.0)], 0, 0, 1.0)
    rest, steady = from_rest_and_steady(M, C, K, fi, 30.0, 10.0)
    assert rest[0] > 3 * steady[0] and rest[2] > 1.5 * steady[2]  # the premise, independently
    ds = simulate(
        "one", "z", 30.0, 200.0, 1.0, duration=10.0, integrator="harmonic", model_files=[one_mass_file(tmp_path)]
    )
    assert_no_steady_state(ds)
    # A damper makes the transient decay: harmonic is computed, and is the steady state of naive.py.
    damped = simulate(
        "one",
        "z",
        30.0,
        200.0,
        1.0,
        duration=10.0,
        integrator="harmonic",
        model_files=[one_mass_file(tmp_path, c=50.0)],
    )
    M, C, K, fi = nv.assemble([1.0], [(0, None, ONE_MASS_K, 50.0)], 0, 0, 1.0)
    expected = nv.steady_state_energies(M, C, K, fi, nv.single_sine(200.0, 30.0), 10.0)["energy_point"]
    assert int(damped.status.item()) == STATUS_OK
    np.testing.assert_allclose(damped.energy_point.values.reshape(3, 1), expected, rtol=1e-9)


@pytest.mark.parametrize("scales", [{"k1": 0.0, "c1": 0.0}, {"k1": 0.0}], ids=["floating", "offset"])
def test_harmonic_flags_a_chain_free_to_drift(scales):
    """Model 1 z without its ground spring: with no ground damper either the chain drifts away
    (elasticity 1.66e5 J from rest against 101.7 J steady over 10 s); with one it settles at an
    offset that the elastic energies see (1290 J against 73 J). harmonic said status 0 to both."""
    p = {**nv.MODEL1["z"], **{k: nv.MODEL1["z"][k] * f for k, f in scales.items()}}
    M, C, K, fi = nv.assemble([p["m1"], p["m2"]], [(0, None, p["k1"], p["c1"]), (0, 1, p["k2"], p["c2"])], 1, 1, 5.0)
    rest, steady = from_rest_and_steady(M, C, K, fi, 30.0, 10.0)
    assert rest[2] > 10 * steady[2]  # the premise, independently
    ds = simulate(
        ["iso10068_2012_model1"], "z", 30.0, 200.0, 5.0, duration=10.0, integrator="harmonic", parameters=scales
    )
    assert_no_steady_state(ds)


def test_harmonic_keeps_a_static_offset_that_no_spring_sees():
    """Model 1 x has no spring between hand and tool (k2 = 0): the tool settles at an offset, which
    no elastic energy sees, so the steady state is the one reached from rest (docs/physics.md, 10.4)."""
    M, C, K, fi = nv.system("iso10068_2012_model1", "x", 5.0)
    ds = simulate(["iso10068_2012_model1"], "x", 30.0, 200.0, 5.0, duration=10.0, integrator="harmonic")
    assert int(ds.status.item()) == STATUS_OK
    expected = nv.steady_state_energies(M, C, K, fi, nv.single_sine(200.0, 30.0), 10.0)["energy_point"]
    np.testing.assert_allclose(ds.energy_point.values.reshape(expected.shape), expected, rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# The balance residual of an undamped chain whose motion is periodic


@pytest.mark.parametrize("name", TIME_STEPPING)
def test_an_undamped_periodic_chain_balances(name, tmp_path):
    """One undamped mass at 60 Hz driven at 30 Hz for 10 s: the motion from rest is periodic and the
    signed work over whole periods is about 0 (8e-13 J against 178 J of absolute work), so a residual
    divided by the signed work was of order 1 and the case "diverged" although its energies are right."""
    M, C, K, fi = nv.assemble([1.0], [(0, None, ONE_MASS_K, 0.0)], 0, 0, 1.0)
    ref = nv.energies(M, C, K, fi, nv.single_sine(200.0, 30.0), 10.0, samples_per_period=1024)
    assert abs(ref["work"]) < 1e-9 * ref["input_energy"]  # the premise, independently
    ds = simulate("one", "z", 30.0, 200.0, 1.0, duration=10.0, integrator=name, model_files=[one_mass_file(tmp_path)])
    assert int(ds.status.item()) == STATUS_OK
    assert abs(ds.balance_residual.item()) < 1e-4
    got = ds.energy_point.values.ravel()
    expected = ref["energy_point"].ravel()
    assert got[1] == expected[1] == 0.0  # no damper
    # rk4 damps the free oscillation a little (|R(i w dt)| < 1): 1.4e-4 less inertia over 10 s.
    rtol = 3e-4 if name == "rk4" else 1e-4
    np.testing.assert_allclose(got[[0, 2]], expected[[0, 2]], rtol=rtol)
    np.testing.assert_allclose(ds.input_energy.item(), ref["input_energy"], rtol=rtol)


# ---------------------------------------------------------------------------------------------
# trace --case with a value that is not finite


@pytest.mark.parametrize(
    "key, value",
    [("frequency", "inf"), ("amplitude", "-inf"), ("tool_mass", "nan"), ("scale_k2", "inf"), ("scale_k2", "Infinity")],
)
def test_trace_refuses_a_case_value_that_is_not_finite(write_config, tmp_path, key, value):
    """``inf <= inf``: a case value of inf passed the 0.5 % match and traced the first grid value."""
    from click.testing import CliRunner

    from hte_sweep.cli import main

    config = write_config(
        models=["iso10068_2012_model1"],
        directions=["z"],
        frequency=[30, 80],
        amplitude=[100, 250],
        tool_mass=[2, 6],
        duration=0.1,
        parameters={"k2": [1.0, 1.3]},
    )
    case = {"frequency": "30", "amplitude": "100", "tool_mass": "2", "scale_k2": "1", key: value}
    out = tmp_path / "t"
    result = CliRunner().invoke(
        main, ["trace", str(config), "--case", ",".join(f"{k}={v}" for k, v in case.items()), "--out", str(out)]
    )
    assert result.exit_code == 2, result.output
    (line,) = result.stderr.splitlines()
    assert line == f"error: --case: {key}: expected a finite number, got {value!r}", line
    assert not out.exists()
