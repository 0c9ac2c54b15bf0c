"""Sobol sensitivity through the sweep engine: independent references, reproducibility, the store,
the report and figures, and one-line refusals."""

import json

import numpy as np
import pytest
import xarray as xr
import yaml
from click.testing import CliRunner
from scipy import integrate

from hte_sweep import __version__
from hte_sweep.analysis import sensitivity_study, sobol
from hte_sweep.cli import main
from hte_sweep.results.compute import compute
from hte_sweep.results.dataset import dataset_attrs, to_dataset
from hte_sweep.study import sensitivity
from hte_sweep.study.config import load

from .conftest import MODEL1, MODEL2
from .reliability import StopAfter

HARMONIC = dict(frequency=30, amplitude=200, tool_mass=5, duration=300, integrator="harmonic")


def study_config(tmp_path, name="study", **keys):
    """A config file: both models in z at the article's point, harmonic, with ``keys``."""
    data = {
        "models": [MODEL1, MODEL2],
        "directions": ["z"],
        **HARMONIC,
        "output": str(tmp_path / f"{name}.zarr"),
        **keys,
    }
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def samples_in_process(path) -> tuple[xr.Dataset, sensitivity.Sensitivity]:
    """Every sample of the config at ``path`` computed in this process, as the store would hold them."""
    sweep = load(path)
    spec = sweep.study
    ds = to_dataset(spec.grid, compute(spec), dataset_attrs(spec.integrator.name, spec.duration, spec.grid))
    return ds, sweep.sensitivity


def indices_of(path) -> xr.Dataset:
    ds, spec = samples_in_process(path)
    return sobol.indices(ds, spec).squeeze(["forcing", "frequency", "amplitude", "tool_mass"])


# --- independent references --------------------------------------------------------------


def test_one_parameter_gets_first_order_and_total_index_1(tmp_path):
    path = study_config(
        tmp_path,
        models=[MODEL1],
        sensitivity={
            "parameters": {f"{MODEL1}:z:k2": [0.8, 1.2]},
            "samples": 64,
            "seed": 4,
            "outputs": ["energy_inertia", "energy_dissipation", "energy_elasticity", "input_energy", "absorbed_power"],
        },
    )
    values = indices_of(path).sel(direction="z", parameter=f"{MODEL1}:z:k2")
    assert values.sizes["output"] == 5
    for output in values.indexes["output"]:
        one = values.sel(output=output)
        for name in ("S1", "ST"):
            assert abs(float(one[name]) - 1.0) <= float(one[f"{name}_conf"]), (output, name, float(one[name]))


def test_a_coefficient_of_model_2_cannot_change_an_energy_of_model_1(tmp_path):
    path = study_config(
        tmp_path,
        sensitivity={
            "parameters": {f"{MODEL1}:z:c2": [0.8, 1.2], f"{MODEL2}:z:c3": [0.5, 1.5]},
            "samples": 64,
            "seed": 2,
        },
    )
    values = indices_of(path).sel(direction="z")
    for quantity in (
        "energy_inertia",
        "energy_dissipation",
        "energy_elasticity",
        "energy_all",
        "input_energy",
        "absorbed_power",
    ):
        model1 = values.sel(output=f"{MODEL1}:{quantity}", parameter=f"{MODEL2}:z:c3")
        model2 = values.sel(output=f"{MODEL2}:{quantity}", parameter=f"{MODEL1}:z:c2")
        for one in (model1, model2):
            for name in ("S1", "ST"):
                assert abs(float(one[name])) <= float(one[f"{name}_conf"]) + 1e-12, (quantity, name)
    # D_K depends on both.
    both = values.sel(output="dk_all")
    assert (both.ST.values > both.ST_conf.values).all()


OSCILLATOR = {
    "models": {
        "oscillator": {
            "description": "a mass on a spring and a damper",
            "directions": {
                d: {
                    "points": [{"mass": 1.0}],
                    "elements": [{"between": ["ground", 1], "k": 1.0e4, "c": 20.0}],
                    "tool_point": 1,
                    "force_point": 1,
                }
                for d in ("x", "y")
            },
        }
    }
}
F, F0, TOOL, T = 10.0, 50.0, 0.5, 2.0
C_BOUNDS, K_BOUNDS = (0.5, 1.5), (0.9, 1.1)


def _power(c: float, k: float) -> float:
    """Absorbed power of the one-point oscillator with the tool (docs/physics.md, 10.7 and 10.19):
    P = c w^2 |U|^2 / 2, U = F0 / (k - w^2 M + i w c)."""
    w = 2 * np.pi * F
    m = 1.0 + TOOL
    return 0.5 * c * w**2 * F0**2 / ((k - w**2 * m) ** 2 + (w * c) ** 2)


def _variance(f, low: float, high: float) -> float:
    mean = integrate.quad(f, low, high)[0] / (high - low)
    return integrate.quad(lambda s: (f(s) - mean) ** 2, low, high)[0] / (high - low)


def test_an_additive_output_gets_its_analytic_first_order_indices(tmp_path):
    # The total over x and y of the oscillator is P_x(c of x) + P_y(k of y): additive, so
    # S1 = ST = V_i / (V_x + V_y) and S2 = 0, with the variances from the closed form.
    (tmp_path / "oscillator.yaml").write_text(yaml.safe_dump(OSCILLATOR))
    path = study_config(
        tmp_path,
        models=["oscillator"],
        directions=["x", "y"],
        model_files=["oscillator.yaml"],
        frequency=F,
        amplitude=F0,
        tool_mass=TOOL,
        duration=T,
        sensitivity={
            "parameters": {"oscillator:x:c1": list(C_BOUNDS), "oscillator:y:k1": list(K_BOUNDS)},
            "samples": 512,
            "seed": 7,
            "outputs": ["energy_dissipation", "absorbed_power"],
        },
    )
    values = indices_of(path)
    v_x = _variance(lambda s: _power(20.0 * s, 1.0e4), *C_BOUNDS)
    v_y = _variance(lambda s: _power(20.0, 1.0e4 * s), *K_BOUNDS)
    exact = {"oscillator:x:c1": v_x / (v_x + v_y), "oscillator:y:k1": v_y / (v_x + v_y)}
    assert 0.2 < exact["oscillator:x:c1"] < 0.8  # both matter
    for output in ("oscillator:energy_dissipation", "oscillator:absorbed_power"):
        total = values.sel(output=output, direction="total")
        for key, s1 in exact.items():
            one = total.sel(parameter=key)
            for name in ("S1", "ST"):
                assert abs(float(one[name]) - s1) <= float(one[f"{name}_conf"]), (output, key, name)
                assert abs(float(one[name]) - s1) < 0.01  # measured: 7e-4 at N = 512
        s2 = total.S2.sel(parameter="oscillator:x:c1", parameter_2="oscillator:y:k1")
        assert abs(float(s2)) <= float(total.S2_conf.sel(parameter="oscillator:x:c1", parameter_2="oscillator:y:k1"))
        # Each direction alone depends on its own coefficient only.
        x = values.sel(output=output, direction="x")
        assert abs(float(x.ST.sel(parameter="oscillator:x:c1")) - 1) <= float(
            x.ST_conf.sel(parameter="oscillator:x:c1")
        )
        assert float(x.ST.sel(parameter="oscillator:y:k1")) == 0.0


def test_indices_are_reproducible_for_a_seed(tmp_path):
    section = {"parameters": {"k2": [0.9, 1.1], f"{MODEL2}:z:m1": [0.9, 1.1]}, "samples": 16, "seed": 11}
    first = indices_of(study_config(tmp_path, "a", sensitivity=section))
    again = indices_of(study_config(tmp_path, "b", sensitivity=section))
    other = indices_of(study_config(tmp_path, "c", sensitivity={**section, "seed": 12}))
    for name in sobol.INDICES:
        assert first[name].values.tobytes() == again[name].values.tobytes(), name
    assert not np.array_equal(first.ST.values, other.ST.values)


def test_the_sample_is_salibs_in_its_order_and_a_shuffled_one_is_refused(tmp_path):
    from SALib.sample import sobol as sobol_sample

    path = study_config(
        tmp_path, sensitivity={"parameters": {"k1": [0.5, 2.0], "c2": [0.8, 1.2]}, "samples": 16, "seed": 5}
    )
    ds, spec = samples_in_process(path)
    expected = sobol_sample.sample(
        {"num_vars": 2, "names": ["k1", "c2"], "bounds": [[0.5, 2.0], [0.8, 1.2]]}, 16, calc_second_order=True, seed=5
    )
    assert ds.sample_scale.values.tobytes() == expected.tobytes()
    assert ds.sample.values.tolist() == list(range(96)) and ds.parameter.values.tolist() == ["k1", "c2"]
    # Case s of model 1 has k1 and c2 of model 1 scaled by row s (and those of model 2 too: "k1" names both).
    lib_k1 = ds.parameter_coefficients.sel(parameter="k1").item()
    assert lib_k1 == f"{MODEL1}:z:k1, {MODEL2}:z:k1"
    shuffled = ds.isel(sample=np.r_[1, 0, 2:96])
    with pytest.raises(ValueError, match="not in SALib's order"):
        sobol.indices(shuffled.assign_coords(sample=np.arange(96)), spec)


# --- the store, the commands ------------------------------------------------------------


@pytest.mark.slow
def test_sensitivity_command_runs_the_samples_and_writes_the_indices(tmp_path, dask_scheduler, monkeypatch, capsys):
    path = study_config(
        tmp_path,
        batch_size=64,
        sensitivity={
            "parameters": {f"{MODEL1}:z:k2": [0.8, 1.2], f"{MODEL2}:z:k4": [0.8, 1.2]},
            "samples": 16,
            "seed": 1,
        },
    )
    run = CliRunner().invoke(main, ["sensitivity", str(path), "--scheduler", dask_scheduler])
    assert run.exit_code == 0, run.output
    assert "sensitivity: 2 parameters, N = 16 -> 96 samples" in run.output
    assert "indices: written to" in run.output and "done: 192 cases" in run.output
    store = tmp_path / "study.zarr"
    ds = xr.open_zarr(store)
    assert ds.energy.dims == ("model", "direction", "forcing", "frequency", "amplitude", "tool_mass", "sample", "kind")
    found = sensitivity_study.read_indices(store)
    expected = indices_of(path)
    for name in sobol.INDICES:
        assert found[name].squeeze().values.tobytes() == expected[name].values.tobytes(), name
    assert found.attrs["samples"] == 16 and found.attrs["seed"] == 1
    # The documented example reads them.
    from .docs_text import python_blocks, section

    (code,) = python_blocks(section("scales"))
    monkeypatch.chdir(tmp_path)
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "sensitivity.zarr").symlink_to(store)
    exec(compile(code, "docs (scales)", "exec"), {})
    assert f"{MODEL1}:z:k2" in capsys.readouterr().out
    # Run again: nothing to do.
    again = CliRunner().invoke(main, ["sensitivity", str(path), "--scheduler", dask_scheduler])
    assert again.exit_code == 0 and "indices: up to date" in again.output, again.output
    # Other outputs: the samples stay, the indices are computed again.
    config = yaml.safe_load(path.read_text())
    config["sensitivity"]["outputs"] = ["dk_all"]
    path.write_text(yaml.safe_dump(config))
    fewer = CliRunner().invoke(main, ["sensitivity", str(path), "--scheduler", dask_scheduler])
    assert fewer.exit_code == 0 and "indices: written" in fewer.output and "(192 done before this run)" in fewer.output
    indices = sensitivity_study.read_indices(store)
    assert indices.output.values.tolist() == ["dk_all"]
    assert indices.attrs["Conventions"] == "CF-1.10" and indices.attrs["hte_sweep_version"] == __version__

    report = CliRunner().invoke(main, ["report", str(store)])
    assert report.exit_code == 0, report.output
    assert "Drivers: parameters with total index ST >= 0.05" in report.output
    line = next(x for x in report.output.splitlines() if x.startswith("dk_all "))
    assert "model1:k2" in line and "model2:k4" in line
    doc = json.loads(CliRunner().invoke(main, ["report", str(store), "--format", "json"]).output)
    st = doc["outputs"][0]["indices"][f"{MODEL1}:z:k2"]["ST"]
    assert st == float(
        sensitivity_study.read_indices(store).ST.sel(output="dk_all", parameter=f"{MODEL1}:z:k2").squeeze()
    )
    html = CliRunner().invoke(main, ["report", str(store), "--format", "html", "--out", str(tmp_path / "s.html")])
    assert html.exit_code == 0, html.output
    page = (tmp_path / "s.html").read_text()
    assert "1. Drivers</h2>" in page and "model1:k2" in page and page.count("<img ") == 1
    assert "data:image/png;base64," in page and "@media print" in page
    figures = CliRunner().invoke(main, ["plot", str(store), "--out", str(tmp_path / "figures")])
    assert figures.exit_code == 0, figures.output
    assert sorted(p.name for p in (tmp_path / "figures").glob("*.png")) == ["sobol_dk_z_f30Hz_F200N_m5kg.png"]


@pytest.mark.slow
def test_an_interrupted_study_resumes_to_the_indices_of_an_uninterrupted_one(tmp_path, dask_scheduler):
    path = study_config(
        tmp_path,
        batch_size=16,
        sensitivity={"parameters": {"c2": [0.8, 1.2], f"{MODEL2}:z:m1": [0.9, 1.1]}, "samples": 16, "seed": 3},
    )
    sweep = load(path)
    stopped, written = sensitivity_study.run_sensitivity(
        sweep, scheduler=dask_scheduler, progress=StopAfter(2), echo=lambda _: None
    )
    assert stopped.interrupted and not written and sensitivity_study.read_indices(sweep.output) is None
    resumed, written = sensitivity_study.run_sensitivity(sweep, scheduler=dask_scheduler, echo=lambda _: None)
    assert not resumed.interrupted and written and resumed.cases_before == stopped.cases_done > 0
    found, expected = sensitivity_study.read_indices(sweep.output), indices_of(path)
    for name in sobol.INDICES:
        assert found[name].squeeze().values.tobytes() == expected[name].values.tobytes(), name


def test_report_of_a_sensitivity_store_without_its_indices_says_so(tmp_path, dask_scheduler):
    from hte_sweep.sweep.runner import run_sweep as run

    path = study_config(tmp_path, sensitivity={"parameters": {"k2": [0.8, 1.2]}, "samples": 16})
    run(load(path), scheduler=dask_scheduler, echo=lambda _: None)  # the samples, not the indices
    result = CliRunner().invoke(main, ["report", str(tmp_path / "study.zarr")])
    assert result.exit_code == 2
    assert (
        result.stderr.startswith("error: STORE: ")
        and "the sensitivity indices are not in the store yet" in result.stderr
    )


BAD = [
    (
        {"parameters": {"k9": [0.8, 1.2]}, "samples": 16},
        "sensitivity.parameters.k9: no model of the study has a coefficient 'k9'",
    ),
    ({"parameters": {"model3:k2": [0.8, 1.2]}, "samples": 16}, "sensitivity.parameters.model3:k2: unknown model"),
    (
        {"parameters": {f"{MODEL1}:w:k2": [0.8, 1.2]}, "samples": 16},
        f"sensitivity.parameters.{MODEL1}:w:k2: unknown direction 'w'",
    ),
    ({"parameters": {"k2": [1.2, 0.8]}, "samples": 16}, "sensitivity.parameters.k2: low must be below high"),
    ({"parameters": {"k2": [1.0, 1.0]}, "samples": 16}, "sensitivity.parameters.k2: low must be below high"),
    (
        {"parameters": {"m1": [0.0, 1.2]}, "samples": 16},
        f"sensitivity.parameters.m1: scales a mass ({MODEL1}:z:m1): its low bound must be positive, got 0",
    ),
    (
        {"parameters": {"k2": [-0.1, 1.2]}, "samples": 16},
        "sensitivity.parameters.k2: a scale factor cannot be negative",
    ),
    ({"parameters": {"k2": [0.8]}, "samples": 16}, "sensitivity.parameters.k2: expected bounds [low, high]"),
    ({"parameters": {"k2": [0.8, 1.2]}, "samples": 100}, "sensitivity.samples: must be a power of two, at least 16"),
    ({"parameters": {"k2": [0.8, 1.2]}, "samples": 8}, "sensitivity.samples: must be a power of two, at least 16"),
    ({"parameters": {"k2": [0.8, 1.2]}}, "sensitivity.samples: missing"),
    (
        {"parameters": {"k2": [0.8, 1.2]}, "samples": 16, "outputs": ["energy_all", "energy"]},
        "sensitivity.outputs[1]: unknown output 'energy'; did you mean 'energy_all'? (choose from energy_inertia,",
    ),
    ({"parameters": {"k2": [0.8, 1.2]}, "samples": 16, "seed": -1}, "sensitivity.seed: expected a whole number"),
    ({"parameters": {"k2": [0.8, 1.2]}, "samples": 16, "rounds": 2}, "sensitivity.rounds: unknown key"),
    (
        {"parameters": {"model3:*": [0.8, 1.2]}, "samples": 16},
        "sensitivity.parameters.model3:*: model 'model3' is not one of the study's models",
    ),
    (
        {"parameters": {f"{MODEL1}:x:*": [0.8, 1.2]}, "samples": 16},
        f"sensitivity.parameters.{MODEL1}:x:*: direction 'x' is not one of the study's directions",
    ),
    (
        {"parameters": {f"{MODEL1}:z:*": [0.8, 1.2], f"{MODEL1}:z:k2": [0.9, 1.1]}, "samples": 16},
        f"sensitivity.parameters.{MODEL1}:z:k2: named twice (on its own and by a wildcard)",
    ),
    (
        {"parameters": {f"{MODEL1}:*": [0.0, 1.2]}, "samples": 16},
        f"sensitivity.parameters.{MODEL1}:m1: scales a mass ({MODEL1}:z:m1): its low bound must be positive",
    ),
]


@pytest.mark.parametrize("section, message", BAD)
def test_bad_sensitivity_sections_are_refused_before_anything_runs(tmp_path, section, message):
    path = study_config(tmp_path, sensitivity=section)
    for command in ("validate", "sensitivity"):
        result = CliRunner().invoke(main, [command, str(path)])
        assert result.exit_code == 2, (command, result.output)
        assert result.stderr.count("\n") == 1 and result.stderr.startswith(f"error: {message}"), result.stderr
    assert not (tmp_path / "study.zarr").exists()


def test_a_wildcard_names_every_coefficient_of_a_model_or_chain_that_is_not_zero():
    from hte_sweep.study.sensitivity import parse

    lib = load_library()
    chain = {c.name: c.value for c in lib.chain(MODEL2, "z").coefficients()}
    spec = parse({"parameters": {f"{MODEL2}:z:*": [0.8, 1.2]}, "samples": 16}, lib, [MODEL1, MODEL2], ["x", "z"])
    assert spec.keys == tuple(f"{MODEL2}:z:{name}" for name, value in chain.items() if value != 0)
    assert np.all(spec.bounds == [0.8, 1.2])
    # MODEL:*: each coefficient of the model once, in every direction of the study.
    spec = parse(
        {"parameters": {f"{MODEL1}:*": [0.5, 2.0], "c2": [0.9, 1.1]}, "samples": 16}, lib, [MODEL1], ["x", "z"]
    )
    names = {c.name for d in ("x", "z") for c in lib.chain(MODEL1, d).coefficients()}
    assert set(spec.keys) == {f"{MODEL1}:{name}" for name in names} | {"c2"}
    scaled = dict(zip(spec.keys, spec.targets))
    assert sorted(t.direction for t in scaled[f"{MODEL1}:m1"]) == ["x", "z"]


def test_more_than_30_parameters_are_refused(tmp_path):
    section = {
        "parameters": {
            f"{m}:{d}:{c.name}": [0.8, 1.2]
            for m in (MODEL1, MODEL2)
            for d in "yz"
            for c in load_library().chain(m, d).coefficients()
        },
        "samples": 16,
    }
    assert len(section["parameters"]) == 36
    path = study_config(tmp_path, directions=["y", "z"], sensitivity=section)
    result = CliRunner().invoke(main, ["validate", str(path)])
    assert result.exit_code == 2 and result.stderr == "error: sensitivity.parameters: 36 parameters; at most 30\n"


def test_dk_outputs_need_two_models_and_run_needs_no_sensitivity_section(tmp_path):
    path = study_config(
        tmp_path, models=[MODEL1], sensitivity={"parameters": {"k2": [0.8, 1.2]}, "samples": 16, "outputs": ["dk_all"]}
    )
    result = CliRunner().invoke(main, ["validate", str(path)])
    assert (
        result.exit_code == 2
        and "sensitivity.outputs[0]: dk_all compares two models; the study has one" in result.stderr
    )
    path = study_config(tmp_path, sensitivity={"parameters": {"k2": [0.8, 1.2]}, "samples": 16})
    result = CliRunner().invoke(main, ["run", str(path)])
    assert result.exit_code == 2 and "is a sensitivity study; run it with hte-sweep sensitivity" in result.stderr
    plain = study_config(tmp_path, "plain")
    result = CliRunner().invoke(main, ["sensitivity", str(plain)])
    assert result.exit_code == 2 and result.stderr.startswith("error: sensitivity: missing;")
    overlap = study_config(
        tmp_path,
        "overlap",
        parameters={"k2": [1.0, 1.1]},
        sensitivity={"parameters": {f"{MODEL1}:z:k2": [0.8, 1.2]}, "samples": 16},
    )
    result = CliRunner().invoke(main, ["validate", str(overlap)])
    assert result.exit_code == 2 and result.stderr.startswith(
        f"error: sensitivity.parameters.{MODEL1}:z:k2: scales {MODEL1}:z:k2, which parameters.k2 scales already"
    )


def load_library():
    from hte_sweep.study.models import builtin_library

    return builtin_library()


@pytest.mark.slow
def test_sensitivity_from_python_returns_the_indices_of_the_command(tmp_path, dask_scheduler):
    from distributed import Client

    import hte_sweep

    section = {"parameters": {f"{MODEL1}:z:*": [0.8, 1.2]}, "samples": 16, "outputs": ["energy_all"], "seed": 2}
    path = study_config(tmp_path, models=[MODEL1], sensitivity=section)
    with Client(dask_scheduler) as client:
        got = hte_sweep.sensitivity(path, client=client, progress=False)
        again = hte_sweep.sensitivity(path, client=client, progress=False)  # up to date: read back
    want = indices_of(path)
    assert list(got.indexes["parameter"]) == [f"{MODEL1}:z:{c}" for c in ("m1", "m2", "k1", "c1", "k2", "c2")]
    for name in ("S1", "ST"):
        np.testing.assert_allclose(got[name].squeeze().values, want[name].squeeze().values, rtol=1e-12, atol=1e-15)
    xr.testing.assert_equal(got, again)
    plain = study_config(tmp_path, "plain")
    with pytest.raises(ValueError, match=r"^sensitivity: missing; hte_sweep\.sensitivity needs"):
        hte_sweep.sensitivity(plain)
