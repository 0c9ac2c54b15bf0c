import math

import numpy as np
import pytest

import hte_sweep

from .conftest import MODEL1, MODEL2


def test_simulate_returns_the_schema():
    ds = hte_sweep.simulate(
        models=[MODEL1, MODEL2],
        directions=["x", "z"],
        frequency=[30.0, 60.0],
        amplitude=200.0,
        tool_mass=[1.0, 5.0],
        duration=0.5,
    )
    assert dict(ds.sizes) == {
        "model": 2,
        "direction": 2,
        "frequency": 2,
        "tool_mass": 2,
        "kind": 3,
        "point": 3,
    }
    # One amplitude, the default waveform: scalar coordinates.
    assert ds.forcing.item() == "sine" and ds.amplitude.item() == 200.0
    assert ds.kind.values.tolist() == ["inertia", "dissipation", "elasticity"]
    assert ds.point.values.tolist() == [1, 2, 3]
    assert ds.energy.dims == ("model", "direction", "frequency", "tool_mass", "kind")
    assert ds.status.dtype == np.int8 and np.all(ds.status == 0)
    assert np.all(np.isnan(ds.energy_point.sel(model=MODEL1, point=3)))
    np.testing.assert_allclose(ds.energy, ds.energy_point.sum("point"))
    for name, var in ds.data_vars.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    assert ds.attrs["integrator"] == "rk4" and ds.attrs["duration"] == 0.5
    assert ds.attrs["hte_sweep_version"] == hte_sweep.__version__


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(models="nope"), "models: unknown model 'nope'"),
        (dict(directions="w"), "directions: unknown direction 'w'"),
        (dict(frequency=0.0), "frequency: must be positive, got 0.0"),
        (dict(frequency=[30.0, -5.0]), "frequency: must be positive, got -5.0"),
        (dict(tool_mass=-1.0), "tool_mass: must be positive, got -1.0"),
        (dict(amplitude=math.nan), "amplitude: must be finite, got nan"),
        (dict(frequency=math.inf), "frequency: must be finite, got inf"),
        (dict(duration=0.0), "duration: must be a positive number of seconds, got 0.0"),
        (dict(duration=math.nan), "duration: must be a positive number of seconds, got nan"),
        (dict(dt=-1e-4), "dt: must be a positive number of seconds"),
        (dict(dt="fast"), "dt: expected a number of seconds or 'auto', got 'fast'"),
        (dict(dt=2e-3), "dt: 0.002 s is outside the stability region of rk4"),
        (dict(dt=5e-3, integrator="newmark"), "dt: 0.005 s gives 6.67 steps per period at 30 Hz"),
        (dict(integrator="euler"), "integrator: unknown 'euler'"),
        (dict(frequency=[]), "frequency: must not be empty"),
    ],
)
def test_bad_input_names_argument_and_value(kwargs, message):
    with pytest.raises(ValueError) as err:
        hte_sweep.simulate(**{"duration": 0.1, **kwargs})
    assert message in str(err.value)


@pytest.mark.parametrize("options", [dict(), dict(dt=1e-4)], ids=["periodic", "whole-duration"])
def test_progress_shows_a_bar_and_changes_no_number(capsys, options):
    kw = dict(directions=["x", "z"], frequency=[10.0, 80.0], duration=20.0, **options)
    quiet = hte_sweep.simulate(**kw)
    shown = hte_sweep.simulate(**kw, progress=True)
    err = capsys.readouterr().err
    assert "simulate" in err and "100%" in err and "case-steps" in err
    for name in quiet.data_vars:
        assert quiet[name].values.tobytes() == shown[name].values.tobytes(), name


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(frequency="abc"), "frequency: expected a number, got 'abc'"),
        (dict(frequency=True), "frequency: expected a number, got True"),
        (dict(amplitude=[100.0, "200"]), "amplitude: expected a number, got '200'"),
        (dict(tool_mass=np.array([True, False])), "tool_mass: expected a number, got True"),
        (dict(frequency=None), "frequency: expected a number, got None"),
    ],
)
def test_wrong_types_name_the_argument(kwargs, message):
    with pytest.raises(ValueError) as err:
        hte_sweep.simulate(**{"duration": 0.1, "integrator": "harmonic", **kwargs})
    assert str(err.value) == message


def test_one_model_file_may_be_given_as_a_string(tmp_path):
    path = tmp_path / "one.yaml"
    path.write_text(
        "models: {one: {directions: {z: {points: [{mass: 1.0}], tool_point: 1, force_point: 1, "
        "elements: [{between: [ground, 1], k: 1000, c: 10}]}}}}\n"
    )
    for given in (str(path), path):
        ds = hte_sweep.simulate(models="one", directions="z", duration=0.1, integrator="harmonic", model_files=given)
        assert ds.model.item() == "one"


def test_numpy_scalars_are_accepted_for_duration_and_dt():
    plain = hte_sweep.simulate(models=MODEL1, directions="z", duration=0.5, dt=1e-4)
    for duration, dt in ((np.int64(1) / 2, np.float64(1e-4)), (np.float32(0.5), np.float64(1e-4))):
        ds = hte_sweep.simulate(models=MODEL1, directions="z", duration=duration, dt=dt)
        assert ds.energy.values.tobytes() == plain.energy.values.tobytes()
    ds = hte_sweep.simulate(
        models=MODEL1, directions="z", duration=np.int64(1), dt=np.int64(1) / 10000, integrator="exact"
    )
    assert ds.attrs["duration"] == 1.0 and ds.dt.item() == 1e-4


def test_a_dt_that_does_not_divide_the_duration_is_stated():
    ds = hte_sweep.simulate(models=MODEL1, directions="z", duration=1.0, dt=3e-4)
    assert ds.attrs["dt_note"] == (
        "dt 0.0003 s does not divide the duration of 1 s: 3334 steps of 0.00029994001 s are taken"
    )
    assert ds.dt.item() == 1.0 / 3334
    exact = hte_sweep.simulate(models=MODEL1, directions="z", duration=1.0, dt=2.5e-4)
    assert "dt_note" not in exact.attrs and exact.dt.item() == 2.5e-4


@pytest.mark.parametrize("door", ["simulate", "trace"])
def test_the_front_doors_take_the_study_keys_of_the_schema(door):
    """simulate() and trace() write their arguments out for readers; they are the schema's, with its defaults."""
    import inspect

    from hte_sweep.study import schema

    local = {"simulate": {"threads", "progress"}, "trace": {"every", "realisation", "window", "progress"}}[door]
    params = inspect.signature(getattr(hte_sweep, door)).parameters
    taken = {
        name: (schema.REQUIRED if p.default is inspect.Parameter.empty else p.default)
        for name, p in params.items()
        if name not in local
    }
    assert taken == schema.signature(door)
    assert set(params) - set(taken) == local


def test_build_refuses_a_name_that_is_no_study_key():
    from hte_sweep.study.build import build

    with pytest.raises(TypeError, match="'gloves'"):
        build(gloves=1.0)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the diverging case overflows, as it should
def test_check_stability_false_runs_a_dt_outside_the_stability_region():
    # Model 2's x chain is stable with rk4 up to dt of about 1.08 ms (its fastest eigenvalue); 2 ms
    # gives 50 steps per period at 10 Hz, so only stability refuses it.
    case = dict(models=MODEL2, directions="x", frequency=10.0, duration=2.0, dt=2e-3)
    message = r"^dt: 0.002 s is outside the stability region of rk4 for model iso10068_2012_model2, direction x"
    with pytest.raises(ValueError, match=message):
        hte_sweep.simulate(**case)
    with pytest.raises(ValueError, match=message):
        hte_sweep.trace(MODEL2, "x", **{k: v for k, v in case.items() if k not in ("models", "directions")})
    ds = hte_sweep.simulate(**case, check_stability=False)
    assert ds.status.item() in (1, 2)  # diverged: non-finite, or the energy balance is lost
    tr = hte_sweep.trace(MODEL2, "x", frequency=10.0, duration=2.0, dt=2e-3, check_stability=False, every=100)
    # a stable run stays within millimetres; this one grows without bound
    assert not np.all(np.isfinite(tr.u)) or float(abs(tr.u).max()) > 1.0
