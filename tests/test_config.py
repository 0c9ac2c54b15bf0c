"""Sweep config: every key, the range forms, third-octave centres, one-line errors."""

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hte_sweep import __version__
from hte_sweep.cli import main
from hte_sweep.study.build import build
from hte_sweep.study.config import differences, load, parse
from hte_sweep.study.schema import DEFAULT_BATCH_SIZE, third_octave_centres

from .conftest import MODEL1, MODEL2

BASE = {
    "models": f"[{MODEL1}]",
    "directions": "[z]",
    "frequency": "30",
    "amplitude": "200",
    "tool_mass": "5",
    "duration": "1",
}
# IEC 61260-1 / ISO 266 preferred 1/3-octave band centres, 10 Hz to 500 Hz.
NOMINAL_10_TO_500 = [10, 12.5, 16, 20, 25, 31.5, 40, 50, 63, 80, 100, 125, 160, 200, 250, 315, 400, 500]


def config_text(**keys) -> str:
    """BASE with ``keys`` (YAML text of a value; None drops the key)."""
    merged = {**BASE, **keys}
    return "\n".join(f"{k}: {v}" for k, v in merged.items() if v is not None)


def error_of(**keys) -> str:
    with pytest.raises(ValueError) as exc:
        parse(config_text(**keys), name="probe")
    return str(exc.value)


def test_defaults():
    sweep = parse(config_text(), name="study")
    c = sweep.config
    assert (c.integrator, c.dt, c.batch_size, c.model_files) == ("rk4", "auto", DEFAULT_BATCH_SIZE, [])
    assert (c.cluster.workers, c.cluster.threads_per_worker, c.cluster.address) == (None, None, None)
    assert sweep.output == Path("results/study.zarr")
    assert sweep.grid.shape == (1, 1, 1, 1, 1, 1)


@pytest.mark.parametrize(
    "text, values",
    [
        ("30", [30.0]),
        ("[63, 31.5]", [63.0, 31.5]),
        ("{start: 50, stop: 400, num: 8}", [50, 100, 150, 200, 250, 300, 350, 400]),
        ("{start: 50, stop: 400, num: 8, spacing: linear}", [50, 100, 150, 200, 250, 300, 350, 400]),
        ("{start: 1, stop: 1000, num: 4, spacing: log}", [1, 10, 100, 1000]),
        ("{start: 7, stop: 7, num: 1}", [7.0]),
    ],
)
def test_numeric_axis_forms(text, values):
    for dim in ("frequency", "amplitude", "tool_mass"):
        sweep = parse(config_text(**{dim: text}), name="probe")
        np.testing.assert_allclose(getattr(sweep.grid, dim), values, rtol=1e-15)


@pytest.mark.parametrize(
    "limits, centres",
    [
        ((10, 500), NOMINAL_10_TO_500),
        ((9, 11), [10]),
        ((31.5, 31.5), [31.5]),
        ((700, 1300), [800, 1000, 1250]),
        ((1, 2), [1, 1.25, 1.6, 2]),
    ],
)
def test_third_octave_centres_are_the_nominal_values(limits, centres):
    assert third_octave_centres(*limits).tolist() == [float(c) for c in centres]
    sweep = parse(config_text(frequency=f"{{third_octave: [{limits[0]}, {limits[1]}]}}"), name="probe")
    assert sweep.grid.frequency.tolist() == [float(c) for c in centres]


def test_exponent_floats_are_numbers():
    # YAML 1.1 reads 1e-4 as a string; a config means seconds.
    assert parse(config_text(dt="1e-4"), name="probe").dt == 1e-4
    assert parse(config_text(duration="2.5E+0"), name="probe").duration == 2.5


def test_every_other_key():
    sweep = parse(
        config_text(
            models=f"[{MODEL1}, {MODEL2}]",
            directions="[x, y, z]",
            duration="2",
            integrator="newmark",
            dt="0.0005",
            output="elsewhere/run.zarr",
            cluster="{workers: 3, threads_per_worker: 2}",
            batch_size="17",
        ),
        name="probe",
    )
    c = sweep.config
    assert sweep.grid.models == (MODEL1, MODEL2) and sweep.grid.directions == ("x", "y", "z")
    assert (c.integrator, c.dt, c.duration, c.batch_size) == ("newmark", 0.0005, 2.0, 17)
    assert (c.cluster.workers, c.cluster.threads_per_worker) == (3, 2)
    assert sweep.output == Path("elsewhere/run.zarr")
    assert (
        parse(config_text(cluster="{address: 'tcp://10.0.0.1:8786'}"), name="p").config.cluster.address
        == "tcp://10.0.0.1:8786"
    )
    assert parse(config_text(amplitude="[0, 100]"), name="p").grid.amplitude.tolist() == [0.0, 100.0]


@pytest.mark.parametrize(
    "keys, expected",
    [
        (
            {"frequncy": "30"},
            "frequncy: unknown key; did you mean 'frequency'? (allowed: models, model_files, directions, frequency,",
        ),
        ({"duration": None}, "duration: missing (a required key)"),
        ({"models": MODEL1}, f"models: expected a list, got '{MODEL1}'"),
        ({"models": "[]"}, "models: must not be empty"),
        ({"models": "[nobody]"}, "models: unknown model 'nobody'; known: iso10068_2012_model1, iso10068_2012_model2"),
        ({"models": "[1]"}, "models[0]: expected a string, got 1"),
        ({"model_files": "user.yaml"}, "model_files: expected a list, got 'user.yaml'"),
        ({"model_files": "[missing.yaml]"}, "model_files: cannot read 'missing.yaml'"),
        ({"directions": "[x, w]"}, "directions: unknown direction 'w'; use x, y, z"),
        ({"directions": "[z, z]"}, "directions: names must be distinct"),
        ({"frequency": "abc"}, "frequency: expected a number, got 'abc'"),
        ({"frequency": "-3"}, "frequency: must be positive, got -3.0"),
        ({"frequency": ".inf"}, "frequency: must be finite"),
        ({"frequency": "[]"}, "frequency: must not be empty"),
        ({"frequency": "[10, abc]"}, "frequency[1]: expected a number, got 'abc'"),
        ({"frequency": "[10, 10]"}, "frequency: values must be distinct"),
        ({"frequency": "{start: 1, stop: 10}"}, "frequency.num: missing (a required key)"),
        ({"frequency": "{start: 1, stop: 10, num: 0}"}, "frequency.num: must be at least 1, got 0"),
        ({"frequency": "{start: 1, stop: 10, num: 2.5}"}, "frequency.num: expected an integer, got 2.5"),
        ({"frequency": "{start: x, stop: 10, num: 3}"}, "frequency.start: expected a number, got 'x'"),
        (
            {"frequency": "{start: 1, stop: 10, num: 3, spacing: cubic}"},
            "frequency.spacing: expected 'linear' or 'log', got 'cubic'",
        ),
        (
            {"frequency": "{start: -1, stop: 10, num: 3, spacing: log}"},
            "frequency: log spacing needs positive start and stop",
        ),
        (
            {"frequency": "{start: 1, stop: 10, num: 3, step: 1}"},
            "frequency.step: unknown key; did you mean 'stop'? (allowed: start, stop, num, spacing)",
        ),
        ({"frequency": "{start: 10, stop: 0, num: 3}"}, "frequency: must be positive, got 0.0"),
        ({"frequency": "{third_octave: [10]}"}, "frequency.third_octave: expected 2 values, got [10]"),
        ({"frequency": "{third_octave: [0, 500]}"}, "frequency.third_octave[0]: must be greater than 0"),
        ({"frequency": "{third_octave: [500, 10]}"}, "frequency: low limit 500 Hz is above high limit 10 Hz"),
        ({"frequency": "{third_octave: [11, 12]}"}, "frequency: no preferred 1/3-octave band centre between 11"),
        ({"frequency": "{third_octave: [10, 500], num: 3}"}, "frequency.num: unknown key; allowed: third_octave"),
        ({"amplitude": "{third_octave: [10, 500]}"}, "amplitude.third_octave: unknown key; allowed: start,"),
        ({"amplitude": "-1"}, "amplitude: must be zero or positive, got -1.0"),
        ({"amplitude": "{start: 1, stop: 2}"}, "amplitude.num: missing"),
        ({"tool_mass": "0"}, "tool_mass: must be positive, got 0.0"),
        ({"tool_mass": "[1, true]"}, "tool_mass[1]: expected a number, got True"),
        ({"duration": "0"}, "duration: must be a positive number of seconds, got 0"),
        ({"duration": "soon"}, "duration: expected a number of seconds, got 'soon'"),
        ({"duration": ".nan"}, "duration: must be a positive number of seconds, got nan"),
        ({"integrator": "euler"}, "integrator: unknown 'euler'; choose one of rk4, newmark, exact, harmonic"),
        ({"check_stability": "maybe"}, "check_stability: expected true or false, got 'maybe'"),
        ({"dt": "fast"}, "dt: expected a number of seconds or 'auto', got 'fast'"),
        ({"dt": "-0.001"}, "dt: must be a positive number of seconds or 'auto', got -0.001"),
        (
            {"models": f"[{MODEL2}]", "dt": "0.002"},
            "dt: 0.002 s is outside the stability region of rk4 for model "
            "iso10068_2012_model2, direction z, tool_mass 5 kg",
        ),
        ({"output": "''"}, "output: string should have at least 1 character"),
        ({"cluster": "4"}, "cluster: expected a mapping, got 4"),
        ({"cluster": "{nodes: 3}"}, "cluster.nodes: unknown key; allowed: workers, threads_per_worker, address"),
        ({"cluster": "{workers: 0}"}, "cluster.workers: must be at least 1, got 0"),
        ({"cluster": "{threads_per_worker: two}"}, "cluster.threads_per_worker: expected an integer, got 'two'"),
        ({"cluster": "{workers: 2, address: 'tcp://h:1'}"}, "cluster: give either address"),
        ({"batch_size": "0"}, "batch_size: must be at least 1, got 0"),
        ({"batch_size": "1.5"}, "batch_size: expected an integer, got 1.5"),
    ],
)
def test_errors_name_the_key(keys, expected):
    message = error_of(**keys)
    assert message.startswith(expected), message
    assert "\n" not in message


@pytest.mark.parametrize(
    "keys, expected",
    [
        ({"integrater": "rk4"}, "integrater: unknown key; did you mean 'integrator'? (allowed: models, model_files,"),
        (
            {"cluster": "{workres: 2}"},
            "cluster.workres: unknown key; did you mean 'workers'? (allowed: workers, threads_per_worker, address)",
        ),
        (
            {"amplitude": "{start: 1, stop: 2, nmu: 2}"},
            "amplitude.nmu: unknown key; did you mean 'num'? (allowed: start, stop, num, spacing)",
        ),
        (
            {"amplitude": "{start: 1, stop: 2, num: 2, spacing: lin}"},
            "amplitude.spacing: expected 'linear' or 'log', got 'lin'; did you mean 'linear'?",
        ),
        (
            {"models": "[iso10068_2012_modl1]"},
            f"models: unknown model 'iso10068_2012_modl1'; did you mean '{MODEL1}'? (known: {MODEL1}, {MODEL2})",
        ),
        ({"directions": "[Z]"}, "directions: unknown direction 'Z'; did you mean 'z'? (use x, y, z)"),
        (
            {"integrator": "newmarc"},
            "integrator: unknown 'newmarc'; did you mean 'newmark'? (choose one of rk4, newmark, exact, harmonic, spectral)",
        ),
        ({"steady_state": "of"}, "steady_state: expected 'auto' or 'off', got 'of'; did you mean 'off'?"),
        (
            {"forcing": "{w: {components: [{ratoi: 1}]}}"},
            "forcing.w.components[0].ratoi: unknown key; did you mean 'ratio'? (allowed: ratio, hz, amplitude, phase)",
        ),
        (
            {"forcing": "{w: {component: []}}"},  # the registry's kinds, and any registered after them
            "forcing.w.component: unknown key; did you mean 'components'? (allowed: components, file, random, recording, sine",
        ),
        (
            {"parameters": "{k_2: 1.1}"},
            "parameters.k_2: no model of the study has a coefficient 'k_2' (in z); "
            "did you mean 'k2'? (they have m1, m2, k1, c1, k2, c2)",
        ),
        (
            {"parameters": f"{{'{MODEL1}:zz:k2': 1.1}}"},
            f"parameters.{MODEL1}:zz:k2: unknown direction 'zz'; did you mean 'z'? (use x, y, z)",
        ),
        (
            {"sensitivity": "{parameters: {k2: [0.9, 1.1]}, sampels: 16}"},
            "sensitivity.sampels: unknown key; did you mean 'samples'? (allowed: ",
        ),
    ],
)
def test_a_misspelt_name_gets_a_suggestion(keys, expected):
    message = error_of(**keys)
    assert message.startswith(expected), message
    assert "\n" not in message


def test_no_suggestion_when_nothing_is_close():
    assert error_of(zzzz="1").startswith("zzzz: unknown key; allowed: models, ")
    assert (
        error_of(integrator="euler")
        == "integrator: unknown 'euler'; choose one of rk4, newmark, exact, harmonic, spectral"
    )


def test_explicit_dt_gives_the_integrators_fewest_steps_per_period_of_the_highest_frequency():
    # 25 Hz: a period of 0.04 s, so 10 steps need dt <= 0.004 s, 40 steps dt <= 0.001 s;
    # "auto" and "harmonic" have no such limit.
    for integrator, dt in (("rk4", "0.004"), ("newmark", "0.001"), ("exact", "0.004")):
        assert parse(config_text(frequency="[10, 25]", dt=dt, integrator=integrator), name="p").dt == float(dt)
    message = error_of(frequency="[10, 25]", dt="0.0041", integrator="exact")
    assert message == (
        "dt: 0.0041 s gives 9.76 steps per period at 25 Hz, the highest frequency; "
        "an explicit dt must give at least 10 for exact (dt <= 0.004 s)"
    )
    assert error_of(frequency="[10, 25]", dt="0.0011", integrator="newmark").endswith(
        "an explicit dt must give at least 40 for newmark (dt <= 0.001 s)"
    )
    assert parse(config_text(frequency="[10, 25]", dt="0.1", integrator="harmonic"), name="p").dt == 0.1


def test_check_stability_false_lets_an_unstable_rk4_dt_through():
    assert error_of(models=f"[{MODEL2}]", dt="0.002").startswith("dt: 0.002 s is outside the stability region of rk4")
    sweep = parse(config_text(models=f"[{MODEL2}]", dt="0.002", check_stability="false"), name="p")
    assert sweep.config.check_stability is False and sweep.steps.item() == 500


def test_malformed_files():
    with pytest.raises(ValueError, match=r"^config: not valid YAML at line 2: mapping values are not allowed here$"):
        parse("models: [a]\nduration: 1: 2\n", name="bad")
    with pytest.raises(ValueError, match=r"^config: expected a mapping of keys, got list$"):
        parse("- 1\n- 2\n", name="bad")
    with pytest.raises(ValueError, match=r"^config: the file is empty; expected a mapping of keys$"):
        parse("# nothing but a comment\n", name="bad")
    with pytest.raises(ValueError, match=r"^config: key 'workers' given twice \(again at line 8\)$"):
        parse(config_text() + "\ncluster: {workers: 1,\n  workers: 2}", name="bad")
    with pytest.raises(ValueError, match=r"^config: cannot read 'nowhere.yaml'"):
        load("nowhere.yaml")


def test_model_files_are_found_next_to_the_config(tmp_path):
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "mine.yaml").write_text("""
models:
  one_mass:
    directions:
      z:
        points: [{mass: 1.0}]
        elements: [{between: [ground, 1], k: 1000, c: 10}]
        tool_point: 1
        force_point: 1
""")
    config = tmp_path / "study.yaml"
    config.write_text(config_text(models="[one_mass, iso10068_2012_model1]", model_files="[models/mine.yaml]"))
    sweep = load(config)
    assert sweep.grid.models == ("one_mass", MODEL1) and sweep.n_point == 2
    (tmp_path / "models" / "mine.yaml").write_text("models: {broken: {directions: {z: {points: []}}}}")
    with pytest.raises(ValueError, match=r"^model_files: model 'broken', direction 'z', "):
        load(config)


def test_output_must_be_creatable(tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a directory")
    assert "output: cannot create" in error_of(output=str(blocker / "run.zarr"))
    assert "output: " in error_of(output=str(blocker)) and "is not a directory" in error_of(output=str(blocker))
    config = tmp_path / "study.yaml"
    config.write_text(config_text())
    assert load(config, out=tmp_path / "x.zarr").output == tmp_path / "x.zarr"
    with pytest.raises(ValueError, match=r"^out: cannot create") as refused:  # the command line says --out
        load(config, out=blocker / "x.zarr")
    assert refused.value.key == "out"


def test_hash_covers_what_fixes_the_results():
    base = parse(config_text(), name="a").config_hash
    assert len(base) == 64
    # Layout, comments, the output and the cluster do not change the results.
    same = [
        config_text(frequency="[30.0]") + "\n# a comment",
        config_text(output="other.zarr"),
        config_text(cluster="{workers: 1}"),
        config_text(frequency="{start: 30, stop: 30, num: 1}"),
        config_text(check_stability="false"),
    ]
    assert all(parse(text, name="b").config_hash == base for text in same)
    different = [
        config_text(duration="2"),
        config_text(frequency="31"),
        config_text(dt="0.0001"),
        config_text(integrator="harmonic"),
        config_text(batch_size="3"),
    ]
    assert len({parse(text, name="c").config_hash for text in different} | {base}) == len(different) + 1


def test_validate_prints_cases_work_and_time(tmp_path):
    config = tmp_path / "study.yaml"
    config.write_text(
        config_text(
            models=f"[{MODEL1}, {MODEL2}]",
            directions="[x, y, z]",
            amplitude="[100, 200]",
            duration="300",
            output=str(tmp_path / "study.zarr"),
        )
    )
    result = CliRunner().invoke(main, ["validate", str(config)])
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert "2 models x 3 directions x 1 waveform x 1 frequency x 2 amplitudes x 1 tool mass = 12 cases" in out
    study = build(
        models=[MODEL1, MODEL2], directions=["x", "y", "z"], frequency=30, amplitude=200, tool_mass=5, duration=300.0
    )
    work, steps = int(np.ceil(study.work).sum()), study.case_steps().sum()
    assert (
        f"with amplitude scaling: 6 cases run, {work:.3g} case-steps ({steps:.3g} without the periodic "
        "steady state) in 1 batch; about" in out
    )
    assert f"without amplitude scaling: 12 cases run, {2 * work:.3g} case-steps ({2 * steps:.3g} without" in out
    assert "(new)" in out
    assert not (tmp_path / "study.zarr").exists()


def test_cli_error_is_one_line_exit_2_and_creates_nothing(tmp_path):
    out = tmp_path / "never.zarr"
    config = tmp_path / "bad.yaml"
    config.write_text(config_text(frequency="{start: 1, stop: 10, num: 0}", output=str(out)))
    for command in (["validate", str(config)], ["run", str(config)]):
        result = CliRunner().invoke(main, command)
        assert result.exit_code == 2
        assert result.stderr == "error: frequency.num: must be at least 1, got 0\n"
        assert result.stdout == ""
    assert not out.exists()


def test_grids_too_large_for_memory_are_refused_before_anything_is_built():
    from hte_sweep.study.config import parse

    base = "models: [iso10068_2012_model1]\ndirections: [x]\namplitude: 1\ntool_mass: 1\nduration: 1\n"
    with pytest.raises(ValueError, match=r"^frequency.num: input should be less than or equal to 1000000"):
        parse(base + "frequency: {start: 10, stop: 20, num: 100000000000}\n", name="big")
    with pytest.raises(ValueError, match=r"^grid: 400,000,000 cases"):
        parse(
            base.replace("amplitude: 1", "amplitude: {start: 1, stop: 2, num: 400}")
            + "frequency: {start: 10, stop: 20, num: 1000000}\n",
            name="big",
        )


# --- what a store's config differs in ------------------------------------------------


def stored(**keys) -> dict:
    """The attributes of a store made by this version from BASE with ``keys``."""
    return {"config_text": config_text(**keys), "hte_sweep_version": __version__}


@pytest.mark.parametrize(
    "store_keys, keys, expected",
    [
        ({"duration": "2"}, {}, "differs in: duration"),
        ({"frequency": "[30, 40]", "amplitude": "100"}, {}, "differs in: frequency, amplitude"),
        (
            {"forcing": "{w: {components: [{ratio: 1}, {ratio: 3, amplitude: 0.5}]}}"},
            {"forcing": "{w: {components: [{ratio: 1}, {ratio: 3, amplitude: 0.2}]}}"},
            "differs in: forcing.w.components",
        ),
        (
            {"parameters": "{k2: [1, 1.1]}"},
            {"parameters": "{k2: [1, 1.2], c2: 1.1}"},
            "differs in: parameters.k2, parameters.c2",
        ),
        ({"integrator": "newmark"}, {}, "differs in: integrator"),
        # Keys the hash leaves out are never named, and a key given as its default or a range given as
        # its values is no difference.
        (
            {"duration": "2", "cluster": "{workers: 2}", "output": "x.zarr", "check_stability": "false"},
            {"cluster": "{address: 'tcp://h:1'}"},
            "differs in: duration",
        ),
        (
            {"duration": "2", "integrator": "rk4", "frequency": "{start: 30, stop: 40, num: 2}"},
            {"frequency": "[30, 40]"},
            "differs in: duration",
        ),
    ],
)
def test_differences_name_the_keys_the_hash_covers(store_keys, keys, expected):
    assert differences(stored(**store_keys), parse(config_text(**keys), name="p")) == expected


def test_differences_beyond_the_keys():
    sweep = parse(config_text(), name="p")
    assert (
        differences({**stored(), "hte_sweep_version": "0.0.1"}, sweep)
        == f"made by hte-sweep 0.0.1, this is {__version__}"
    )
    assert (
        differences({**stored(duration="2"), "hte_sweep_version": "0.0.1"}, sweep)
        == f"differs in: duration; made by hte-sweep 0.0.1, this is {__version__}"
    )
    assert differences({}, sweep) == "the store keeps no config text to compare"
    assert differences(stored(), parse(config_text(), name="p", steady_state="off")) == "differs in: steady_state"
    # A store whose config no longer validates is compared as written.
    assert differences(stored(frequency="{start: 30, stop: 40, nmu: 2}"), sweep) == "differs in: frequency"
