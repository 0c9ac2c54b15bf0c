"""Coefficient scales as grid dims: bitwise references, dataset records, sweeps, one-line refusals."""

import json
from importlib import resources

import numpy as np
import pytest
import xarray as xr
import yaml
from click.testing import CliRunner

from hte_sweep import simulate
from hte_sweep.cli import main
from hte_sweep.results.variables import VARIABLES
from hte_sweep.study.cases import with_grid_dims
from hte_sweep.study.config import load
from hte_sweep.sweep import runner

from .analysis_stores import write_store
from .conftest import MODEL1, MODEL2, TINY_SWEEP

K2 = f"{MODEL1}:z:k2"
K2_DIM = f"scale_{MODEL1}__z__k2"
SHORT = dict(frequency=30.0, amplitude=200.0, tool_mass=5.0, duration=2.0)


def builtin_models() -> dict:
    return yaml.safe_load(resources.files("hte_sweep.study").joinpath("data", "iso10068_2012.yaml").read_text())


def assert_same_results(a: xr.Dataset, b: xr.Dataset):
    """Every result variable of ``a`` and ``b`` bitwise equal (their coordinates may differ)."""
    for name in VARIABLES:
        assert a[name].dtype == b[name].dtype, name
        assert a[name].values.tobytes() == b[name].values.tobytes(), f"{name} differs"


@pytest.mark.parametrize("integrator", ["rk4", "harmonic"])
def test_scale_one_on_every_axis_reproduces_the_unscaled_results_bitwise(integrator):
    plain = simulate(directions=["x", "z"], integrator=integrator, **SHORT)
    keys = {"m1": 1.0, "m4": [1.0], "k2": 1.0, f"{MODEL2}:c3": 1.0, f"{MODEL1}:x:c2": [1.0]}
    scaled = simulate(directions=["x", "z"], integrator=integrator, parameters=keys, **SHORT)
    # A key given a list is a dim; one given a number, a scalar coordinate.
    assert [d for d in scaled.energy.dims if d.startswith("scale_")] == ["scale_m4", f"scale_{MODEL1}__x__c2"]
    assert all(scaled[d].ndim == 0 for d in ("scale_m1", "scale_k2", f"scale_{MODEL2}__c3"))
    assert_same_results(scaled.squeeze([d for d in scaled.dims if d.startswith("scale_")], drop=True), plain)


@pytest.mark.parametrize("integrator", ["rk4", "newmark", "harmonic"])
def test_k2_scaled_by_1_3_equals_a_model_file_with_that_k2_bitwise(tmp_path, integrator):
    data = builtin_models()
    mine = data["models"][MODEL1]
    mine["directions"]["z"]["elements"][1]["k"] = 50000 * 1.3  # the built-in k2 of z, times 1.3
    path = tmp_path / "scaled.yaml"
    path.write_text(yaml.safe_dump({"models": {"scaled_model1": mine}}))
    by_file = simulate(models="scaled_model1", directions="z", model_files=[path], integrator=integrator, **SHORT)
    scaled = simulate(models=MODEL1, directions="z", integrator=integrator, parameters={K2: [1.0, 1.3]}, **SHORT)
    assert_same_results(scaled.sel({K2_DIM: 1.3}, drop=True), by_file)
    assert scaled.energy.sel({K2_DIM: 1.3}).values.tobytes() != scaled.energy.sel({K2_DIM: 1.0}).values.tobytes()


def test_a_scaled_mass_of_a_list_equals_a_model_file_with_that_mass(tmp_path):
    data = builtin_models()
    mine = data["models"][MODEL2]
    mine["directions"]["z"]["points"][2]["mass"][1] = 0.0100 * 2.5  # m4 of z
    mine["directions"]["x"]["elements"][3]["c"] = 79.9 * 0.0  # c4 of x to zero
    path = tmp_path / "scaled.yaml"
    path.write_text(yaml.safe_dump({"models": {"scaled_model2": mine}}))
    by_file = simulate(models="scaled_model2", directions=["x", "z"], model_files=[path], integrator="rk4", **SHORT)
    scaled = simulate(
        models=MODEL2,
        directions=["x", "z"],
        integrator="rk4",
        parameters={f"{MODEL2}:z:m4": 2.5, f"{MODEL2}:x:c4": 0.0},
        **SHORT,
    )
    assert scaled[f"scale_{MODEL2}__z__m4"].ndim == scaled[f"scale_{MODEL2}__x__c4"].ndim == 0
    assert_same_results(scaled, by_file)


def test_a_key_without_a_model_scales_the_coefficient_of_every_model_and_direction_that_has_it():
    both = simulate(directions=["y", "z"], integrator="harmonic", parameters={"k3": [1.0, 0.5]}, **SHORT)
    one = simulate(models=MODEL2, directions="y", integrator="harmonic", parameters={f"{MODEL2}:y:k3": 0.5}, **SHORT)
    assert both.scale_k3.attrs["coefficients"] == f"{MODEL2}:y:k3, {MODEL2}:z:k3"
    assert "unscaled_value" not in both.scale_k3.attrs  # 4907 in y, 43635 in z
    np.testing.assert_array_equal(
        both.energy.sel(model=MODEL2, direction="y", scale_k3=0.5).squeeze().values, one.energy.squeeze().values
    )
    # Model 1 has no k3: its cases are the same at every factor.
    m1 = both.energy.sel(model=MODEL1)
    assert m1.sel(scale_k3=1.0).values.tobytes() == m1.sel(scale_k3=0.5).values.tobytes()


def test_the_dataset_records_what_each_scale_dim_scales():
    ds = simulate(models=MODEL1, directions="z", integrator="harmonic", parameters={K2: [0.0, 1.3]}, **SHORT)
    attrs = ds[K2_DIM].attrs
    assert (attrs["key"], attrs["coefficients"], attrs["unscaled_value"], attrs["unscaled_units"]) == (
        K2,
        K2,
        50000.0,
        "N/m",
    )
    assert ds[K2_DIM].values.tolist() == [0.0, 1.3]
    assert ds.energy.dims == (K2_DIM, "kind")  # the other arguments are scalars


@pytest.mark.parametrize(
    "parameters, message",
    [
        ({"k5": 1.1}, "parameters.k5: no model of the study has a coefficient 'k5' (in z); they have m1, m2, "),
        ({"m4": 1.1}, "parameters.m4: no model of the study has a coefficient 'm4'"),
        ({f"{MODEL1}:m4": 1.1}, f"parameters.{MODEL1}:m4: model {MODEL1} has no coefficient 'm4' (in z)"),
        ({"model3:k2": 1.1}, "parameters.model3:k2: unknown model 'model3'; known: "),
        ({f"{MODEL2}:k2": 1.1}, f"parameters.{MODEL2}:k2: model '{MODEL2}' is not one of the study's models"),
        ({f"{MODEL1}:w:k2": 1.1}, f"parameters.{MODEL1}:w:k2: unknown direction 'w'; use x, y, z"),
        ({f"{MODEL1}:x:k2": 1.1}, f"parameters.{MODEL1}:x:k2: direction 'x' is not one of the study's directions (z)"),
        ({"a:b:c:k2": 1.1}, "parameters.a:b:c:k2: expected COEF, MODEL:COEF or MODEL:DIRECTION:COEF"),
        ({"m1": 0.0}, f"parameters.m1: scales a mass ({MODEL1}:z:m1): its scale factors must be positive, got 0"),
        ({"k1": [1.0, -0.1]}, "parameters.k1: must be zero or positive, got -0.1"),
        ({"k1": [1.0, 1.0]}, "parameters.k1: values must be distinct"),
        ({"k1": []}, "parameters.k1: must not be empty"),
        ({"k1": "big"}, "parameters.k1: expected scale factors (a number, a list or a range), got 'big'"),
        ({"k2": 1.1, K2: 1.2}, f"parameters.{K2}: scales {K2}, which parameters.k2 scales already"),
        ("k2", "parameters: expected a mapping of keys"),
    ],
)
def test_bad_keys_and_factors_are_refused_naming_the_key(parameters, message):
    with pytest.raises(ValueError) as err:
        simulate(models=MODEL1, directions="z", integrator="harmonic", parameters=parameters, **SHORT)
    assert str(err.value).startswith(message), str(err.value)


def test_zero_stiffness_and_damping_are_allowed():
    ds = simulate(models=MODEL1, directions="z", integrator="rk4", parameters={"k1": 0.0, "c2": 0.0}, **SHORT)
    assert int(ds.status.max()) == 0 and bool(np.isfinite(ds.energy).all())


# --- configs ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, message",
    [
        ("{k9: 1.1}", "parameters.k9: no model of the study has a coefficient 'k9'"),
        ("{k2: {start: 1, stop: 2}}", "parameters.k2.num: missing (a required key)"),
        (
            "{k2: {start: 1, stop: 2, num: 3, step: 1}}",
            "parameters.k2.step: unknown key; did you mean 'stop'? (allowed: start, stop, num, spacing)",
        ),
        ("{k2: [1, x]}", "parameters.k2[1]: expected a number, got 'x'"),
        ("[k2]", "parameters: expected a mapping"),
    ],
)
def test_config_refuses_bad_parameters_with_one_line(write_config, text, message):
    path = write_config(parameters=yaml.safe_load(text))
    result = CliRunner().invoke(main, ["validate", str(path)])
    assert result.exit_code == 2, result.output
    assert result.stderr.splitlines() == [result.stderr.strip()] and result.stderr.startswith(f"error: {message}"), (
        result.stderr
    )


@pytest.mark.slow
def test_config_parameters_take_the_forms_of_the_other_axes(write_config):
    path = write_config(parameters={"k2": {"start": 0.8, "stop": 1.2, "num": 3}, f"{MODEL2}:m4": [1.0, 2.0], "c1": 1.1})
    sweep = load(path)
    assert sweep.grid.dims[6:] == ("scale_k2", f"scale_{MODEL2}__m4", "scale_c1")
    np.testing.assert_allclose(sweep.grid.axes["scale_k2"], [0.8, 1.0, 1.2])
    assert sweep.grid.shape[6:] == (3, 2, 1)
    result = CliRunner().invoke(main, ["validate", str(path)])
    assert result.exit_code == 0 and "3 values of scale_k2 x 2 values of scale_" in result.output, result.output
    assert load(write_config("other", parameters={"k2": [0.8, 1.0, 1.2]})).config_hash != sweep.config_hash


@pytest.mark.slow
def test_sweep_with_scale_dims_equals_simulate_bitwise(write_config, dask_scheduler):
    parameters = {"k2": [0.8, 1.25], f"{MODEL2}:x:m4": [1.0, 3.0]}
    path = write_config("scaled", parameters=parameters, batch_size=3)
    summary = runner.run_sweep(load(path), scheduler=dask_scheduler, echo=lambda _: None, amplitude_scaling=False)
    assert not summary.interrupted and summary.cases_done == 128
    got = xr.open_zarr(summary.output)
    expected = with_grid_dims(simulate(**TINY_SWEEP, parameters=parameters))  # every grid dim, as a store
    assert got.energy.dims == expected.energy.dims
    assert got["scale_k2"].attrs["coefficients"] == expected["scale_k2"].attrs["coefficients"]
    assert_same_results(got.load(), expected)


@pytest.mark.slow
def test_report_and_plot_take_a_scale_dim_in_at(tmp_path):
    ds = simulate(
        directions=["x", "y", "z"],
        frequency=[30.0, 60.0],
        integrator="harmonic",
        duration=10.0,
        parameters={"k2": [1.0, 1.3]},
    )
    store = write_store(ds, tmp_path / "scaled.zarr")
    result = CliRunner().invoke(
        main, ["report", str(store), "--at", "frequency=30", "scale_k2=1.3", "--format", "json"]
    )
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["grid_point"] == {"frequency": 30.0, "amplitude": 200.0, "tool_mass": 5.0, "scale_k2": 1.3}
    expected = ds.energy.sel(frequency=30.0, scale_k2=1.3, model=MODEL1, direction="z", kind="inertia").item()
    assert doc["energy"]["sine"][MODEL1]["z"]["inertia"] == expected
    # A scale dim left open takes the factor nearest 1, the model's own coefficient, as plot does.
    own = CliRunner().invoke(main, ["report", str(store), "--at", "frequency=30", "--format", "json"])
    assert own.exit_code == 0 and json.loads(own.stdout)["grid_point"]["scale_k2"] == 1.0, own.output
    out = tmp_path / "figures"
    result = CliRunner().invoke(main, ["plot", str(store), "--out", str(out), "--at", "frequency=30", "scale_k2=1.3"])
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in out.glob("*.png"))
    assert "dk_by_kind_f30Hz_m5kg_k2x1.3.png" in names
    assert "dk_vs_frequency_k2x1.3.png" in names and "dk_vs_frequency_k2x1.png" not in names


def test_the_readme_examples_of_parameters_and_sensitivity_are_valid_configs():
    import re

    from hte_sweep.study.config import parse

    from .test_readme import section

    blocks = re.findall(r"```yaml\n(.*?)```", section("scales"), re.S)
    assert len(blocks) == 2
    base = (
        f"models: [{MODEL1}, {MODEL2}]\ndirections: [z]\nfrequency: 30\namplitude: 200\ntool_mass: 5\n"
        "duration: 1\nintegrator: harmonic\n"
    )
    scaled = parse(base + blocks[0], name="readme")
    assert scaled.grid.dims[6:] == (K2_DIM, "scale_m4") and scaled.grid.shape[6:] == (3, 4)
    study = parse(base + blocks[1], name="readme")
    assert study.grid.dims[-1] == "sample" and study.sensitivity.n_rows == 1024 * 6
