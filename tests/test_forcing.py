"""Waveforms of several components: definitions, every integrator against the naive reference.

References: the naive reference of tests/naive.py (exact trajectory and
energies, periodic steady state by averaging), linearity (components at one
frequency add up, docs/physics.md, section 2.2) and the orthogonality of
harmonics (section 5.3).
"""

import math

import numpy as np
import pytest
from click.testing import CliRunner

import hte_sweep
from hte_sweep.cli import main
from hte_sweep.engine import integrators
from hte_sweep.engine.forcing import SINE, Component, Sinusoids
from hte_sweep.engine.integrators import TimeStepping
from hte_sweep.engine.integrators.harmonic import TrigPolynomial, mean_abs_product, period_mean_abs_product
from hte_sweep.study.config import load, parse

from . import naive as nv
from .conftest import MODEL1, MODEL2

TIME_STEPPING = [name for name, m in integrators.INTEGRATORS.items() if isinstance(m, TimeStepping)]
# The integrators of deterministic forces (spectral takes random ones alone).
PERIODIC = [name for name, m in integrators.INTEGRATORS.items() if getattr(m, "forces", "periodic") == "periodic"]
# The 3-harmonic waveform: ratios 1, 2, 3; amplitudes 1, 0.5, 0.25; phases 0, 90, 45 degrees.
THREE = {
    "three": {
        "components": [
            {"ratio": 1},
            {"ratio": 2, "amplitude": 0.5, "phase": 90},
            {"ratio": 3, "amplitude": 0.25, "phase": 45},
        ]
    }
}
SEED = dict(models=[MODEL1, MODEL2], directions=["x", "y", "z"], frequency=30.0, amplitude=200.0, tool_mass=5.0)
ENERGIES = ("energy_point", "input_energy", "work", "dissipated", "stored_energy")


def naive_components(definition, frequency, amplitude):
    """A waveform definition as the naive reference's components (F_k [N], f_k [Hz], phi_k [rad])."""
    return [
        (
            amplitude * c.get("amplitude", 1.0),
            c["ratio"] * frequency if "ratio" in c else c["hz"],
            math.radians(c.get("phase", 0.0)),
        )
        for c in definition["components"]
    ]


def max_rel(a, b):
    """The largest relative difference of ``a`` from ``b`` (dims of length 1 aside)."""
    a, b = np.squeeze(np.asarray(a, float)), np.squeeze(np.asarray(b, float))
    mask = np.isfinite(b) & (b != 0)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    assert np.all(a[np.isfinite(b) & (b == 0)] == 0)
    return float(np.max(np.abs(a[mask] - b[mask]) / np.abs(b[mask]), initial=0.0))


# --- definitions -------------------------------------------------------------------


@pytest.mark.parametrize("integrator", PERIODIC)
def test_one_component_at_ratio_one_is_bitwise_the_sine(integrator):
    kw = dict(directions=["x", "z"], frequency=[30.0, 80.0], duration=1.0, integrator=integrator)
    sine = hte_sweep.simulate(**kw)
    mine = hte_sweep.simulate(**kw, forcing={"mine": {"components": [{"ratio": 1, "amplitude": 1, "phase": 0}]}})
    assert sine.forcing.item() == "sine" and mine.forcing.values.tolist() == ["mine"]  # the default, a scalar
    for name in sine.data_vars:
        assert sine[name].values.tobytes() == mine[name].values.tobytes(), name


@pytest.mark.slow
@pytest.mark.parametrize("integrator", PERIODIC)
def test_two_components_at_one_frequency_are_one_sine_of_their_summed_amplitude(integrator):
    kw = dict(directions=["x", "z"], frequency=40.0, duration=1.0, integrator=integrator)
    split = hte_sweep.simulate(
        **kw,
        amplitude=100.0,
        forcing={
            "components": [{"ratio": 1, "amplitude": 0.7, "phase": 30}, {"hz": 40.0, "amplitude": 1.3, "phase": 30}]
        },
    )
    whole = hte_sweep.simulate(**kw, amplitude=200.0, forcing={"components": [{"ratio": 1, "phase": 30}]})
    for name in ENERGIES:
        assert max_rel(split[name].values, whole[name].values) < 1e-12, name


@pytest.mark.parametrize("forcing", [{"sine": {"sine": {}}}, {"sine": {"sine": None}}])
def test_the_sine_spelt_out_is_the_default(forcing):
    kw = dict(directions="z", duration=0.5, integrator="harmonic")
    default, spelt = hte_sweep.simulate(**kw), hte_sweep.simulate(**kw, forcing=forcing)
    assert spelt.isel(forcing=0).equals(default)  # a mapping of names gives a dim, the default a scalar
    assert {**spelt.attrs, "created": None} == {**default.attrs, "created": None}  # the same recorded definition


def test_the_dataset_records_every_waveform():
    import json

    ds = hte_sweep.simulate(
        directions="z", duration=0.5, integrator="harmonic", forcing={**THREE, "sine": {"components": [{"ratio": 1}]}}
    )
    assert ds.forcing.values.tolist() == ["three", "sine"]
    recorded = json.loads(ds.attrs["forcing_components"])
    assert recorded["sine"] == {"components": [{"ratio": 1.0, "amplitude": 1.0, "phase": 0.0}]}
    assert [c["phase"] for c in recorded["three"]["components"]] == pytest.approx([0.0, 90.0, 45.0])
    assert SINE.definition() == recorded["sine"]


def test_a_waveform_from_a_csv_file_equals_its_components(tmp_path):
    (tmp_path / "rotary.csv").write_text("ratio,amplitude,phase\n1,1,0\n\n2,0.5,90\n3,0.25,45\n")
    kw = dict(directions="z", duration=0.5, integrator="harmonic")
    from_file = hte_sweep.simulate(**kw, forcing={"three": {"file": str(tmp_path / "rotary.csv")}})
    listed = hte_sweep.simulate(**kw, forcing=THREE)
    np.testing.assert_array_equal(from_file.energy.values, listed.energy.values)


@pytest.mark.parametrize(
    "forcing, message",
    [
        ({"w": {"components": []}}, "forcing.w.components: must not be empty"),
        ({"w": {"components": [{"ratio": 0}]}}, "forcing.w.components[0].ratio: must be positive, got 0"),
        ({"w": {"components": [{"ratio": 1}, {"hz": -5}]}}, "forcing.w.components[1].hz: must be positive, got -5"),
        ({"w": {"components": [{"ratio": float("inf")}]}}, "forcing.w.components[0].ratio: must be finite, got inf"),
        (
            {"w": {"components": [{"ratio": 1, "amplitude": -1}]}},
            "forcing.w.components[0].amplitude: must be zero or positive, got -1",
        ),
        (
            {"w": {"components": [{"ratio": 1, "amplitude": float("nan")}]}},
            "forcing.w.components[0].amplitude: must be finite, got nan",
        ),
        (
            {"w": {"components": [{"ratio": 1, "phase": "east"}]}},
            "forcing.w.components[0].phase: expected a number, got 'east'",
        ),
        (
            {"w": {"components": [{"ratio": 1, "hz": 30}]}},
            "forcing.w.components[0]: give either ratio (a multiple of the case's frequency) or hz (an absolute "
            "frequency), not both",
        ),
        ({"w": {"components": [{"amplitude": 1}]}}, "forcing.w.components[0]: give either ratio"),
        (
            {"w": {"components": [{"ratio": 1, "freq": 2}]}},
            "forcing.w.components[0].freq: unknown key; allowed: ratio, hz, amplitude, phase",
        ),
        ({"w": {"waves": []}}, "forcing.w.waves: unknown key; allowed: components, file, random, recording, sine"),
        ({"w": {"components": [{"ratio": 1}], "file": "a.csv"}}, "forcing.w: give either components or file, not both"),
        ({"w": {"file": "absent.csv"}}, "forcing.w.file: cannot read 'absent.csv': No such file or directory"),
        ({"w": [1, 2]}, "forcing.w: expected a mapping with components, file"),
        ({}, "forcing: must not be empty"),
        ({"w": {}}, "forcing.w: give one of components, file"),
        ({"w": {"sine": {"phase": 90}}}, "forcing.w.sine.phase: unknown key; sine takes none"),
        ({"w": {"sine": [1]}}, "forcing.w.sine: expected a mapping with no keys, {}, got [1]"),
    ],
)
def test_bad_definitions_name_the_waveform_and_the_field(forcing, message):
    with pytest.raises(ValueError) as err:
        hte_sweep.simulate(directions="z", duration=0.5, forcing=forcing)
    assert str(err.value).startswith(message), str(err.value)


@pytest.mark.parametrize(
    "text, message",
    [
        ("1,1,0\n2,0.5,90\n", "has no header row; expected the columns ratio or hz, amplitude and optionally phase"),
        ("ratio,amplitude\n1,1\n2,abc\n", "line 3, column amplitude: expected a number, got 'abc'"),
        ("ratio,amplitude,colour\n1,1,red\n", "line 1: unknown column 'colour'"),
        ("ratio,hz,amplitude\n1,30,1\n", "line 1: expected the columns ratio or hz, amplitude and optionally phase"),
        ("ratio,amplitude\n", "has a header but no components"),
        ("ratio,amplitude\n1\n", "line 2: expected 2 cells, got 1"),
        ("ratio,amplitude\n0,1\n", "line 2, column ratio: must be positive, got 0.0"),
    ],
)
def test_bad_csv_files_name_the_line_and_column(tmp_path, text, message):
    (tmp_path / "w.csv").write_text(text)
    config = tmp_path / "study.yaml"
    config.write_text(
        f"models: [{MODEL1}]\ndirections: [z]\nfrequency: 30\namplitude: 100\ntool_mass: 5\n"
        f"duration: 1\nforcing: {{w: {{file: w.csv}}}}\noutput: {tmp_path / 'never.zarr'}\n"
    )
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 2
    (line,) = result.stderr.splitlines()
    assert line.startswith("error: forcing.w.file: ") and message in line, line
    assert not (tmp_path / "never.zarr").exists()


def test_an_explicit_dt_must_resolve_the_highest_component():
    with pytest.raises(ValueError) as err:
        hte_sweep.simulate(directions="z", frequency=[20.0, 30.0], duration=1.0, dt=2e-3, forcing=THREE)
    assert str(err.value) == (
        "dt: 0.002 s gives 5.56 steps per period at 90 Hz, the highest frequency (forcing "
        "three, component 3); an explicit dt must give at least 10 for rk4 (dt <= 0.001111 s)"
    )


@pytest.mark.slow
def test_auto_steps_resolve_the_highest_component():
    sine = hte_sweep.simulate(directions="y", duration=1.0)
    three = hte_sweep.simulate(directions="y", duration=1.0, forcing=THREE)
    assert float(three.dt.max()) < float(sine.dt.min()) / 2.5


def test_harmonic_refuses_a_waveform_without_a_common_period():
    with pytest.raises(
        ValueError,
        match=r"^forcing.odd: its components have no common period at frequency "
        r"30 Hz .* integrator harmonic needs a periodic force",
    ):
        hte_sweep.simulate(
            directions="z",
            duration=1.0,
            integrator="harmonic",
            forcing={"odd": {"components": [{"ratio": 1}, {"hz": 31.4159265}]}},
        )
    # The time-stepping integrators need no common period.
    ds = hte_sweep.simulate(
        directions="z", duration=0.2, forcing={"odd": {"components": [{"ratio": 1}, {"hz": 31.4159265}]}}
    )
    assert bool((ds.status == 0).all())


# --- the periodic steady state -------------------------------------------------------


@pytest.mark.parametrize("x, y", [(1.0 + 0j, 1.0 + 0j), (2 + 1j, -0.3 + 0.7j), (1j, 1.0 + 0j)])
def test_exact_period_mean_of_one_component_is_the_closed_form(x, y):
    got = period_mean_abs_product(TrigPolynomial.from_phasors({1: x}, 1), TrigPolynomial.from_phasors({1: y}, 1))
    assert got == pytest.approx(float(mean_abs_product(np.array(x), np.array(y))), rel=1e-12)


@pytest.mark.parametrize("model, direction", [(MODEL1, "x"), (MODEL1, "z"), (MODEL2, "x"), (MODEL2, "y")])
def test_harmonic_of_three_harmonics_against_the_naive_steady_state(model, direction):
    ds = hte_sweep.simulate(
        models=model,
        directions=direction,
        frequency=30.0,
        amplitude=200.0,
        tool_mass=5.0,
        duration=10.0,
        integrator="harmonic",
        forcing=THREE,
    ).squeeze()
    M, C, K, fi = nv.system(model, direction, 5.0)
    ref = nv.steady_state_energies(M, C, K, fi, naive_components(THREE["three"], 30.0, 200.0), 10.0)
    n = ref["energy_point"].shape[1]
    assert max_rel(ds.energy_point.values[:, :n], ref["energy_point"]) < 1e-9
    for name in ("input_energy", "work", "dissipated"):
        assert float(ds[name]) == pytest.approx(ref[name], rel=1e-9), name


def test_damper_powers_add_over_harmonics_and_absolute_energies_do_not():
    kw = dict(
        directions=["x", "y", "z"], frequency=30.0, amplitude=200.0, tool_mass=5.0, duration=1.0, integrator="harmonic"
    )
    three = hte_sweep.simulate(**kw, forcing=THREE)
    parts = [hte_sweep.simulate(**kw, forcing={"components": [c]}) for c in THREE["three"]["components"]]
    summed = {name: sum(p[name].values for p in parts) for name in ("energy_point", "dissipated", "work")}
    dissipation = three.energy_point.sel(kind="dissipation").values
    assert max_rel(dissipation, summed["energy_point"][..., 1, :]) < 1e-12
    for name in ("dissipated", "work"):
        assert max_rel(three[name].values, summed[name]) < 1e-12, name
    # INE and ELA take absolute values: the sum of the parts differs by several percent.
    for kind, k in (("inertia", 0), ("elasticity", 2)):
        whole = np.squeeze(three.energy.sel(kind=kind).values)  # three waveforms named: a dim of one
        apart = np.nansum(summed["energy_point"][..., k, :], -1)
        assert np.all(np.abs(whole / apart - 1) > 0.01), kind
    # Against the naive reference, point by point: the non-additive sums are right.
    for model in (MODEL1, MODEL2):
        M, C, K, fi = nv.system(model, "z", 5.0)
        ref = nv.steady_state_energies(M, C, K, fi, naive_components(THREE["three"], 30.0, 200.0), 1.0)
        got = three.energy_point.sel(model=model, direction="z").squeeze().values
        assert max_rel(got[:, : ref["energy_point"].shape[1]], ref["energy_point"]) < 1e-9


# --- time domain, 300 s --------------------------------------------------------------

TRANSIENT = 15.0  # s: whole periods of 30 Hz; the slowest transient has decayed by e^-16 by then


@pytest.fixture(scope="module")
def naive_three_300s():
    """The 300 s seed study under THREE by the naive reference: the trajectory from rest over the
    transient, then whole steady periods (docs/physics.md, section 6), the stored energy at 300 s
    from the steady phasors."""
    comps = naive_components(THREE["three"], 30.0, 200.0)
    out = {}
    for model in (MODEL1, MODEL2):
        for direction in "xyz":
            M, C, K, fi = nv.system(model, direction, 5.0)
            head = nv.energies(M, C, K, fi, comps, TRANSIENT, samples_per_period=512)
            tail = nv.steady_state_energies(M, C, K, fi, comps, 300.0 - TRANSIENT)
            ref = {name: head[name] + tail[name] for name in ("energy_point", "input_energy", "work", "dissipated")}
            u = sum(np.imag(U * np.exp(1j * w * 300.0)) for w, U, _, _ in nv.steady_phasors(M, C, K, fi, comps))
            v = sum(np.imag(V * np.exp(1j * w * 300.0)) for w, _, V, _ in nv.steady_phasors(M, C, K, fi, comps))
            ref["stored_energy"] = 0.5 * v @ M @ v + 0.5 * u @ K @ u
            out[(model, direction)] = ref
    return out


@pytest.fixture(scope="module")
def time_domain_three_300s():
    return {name: hte_sweep.simulate(**SEED, duration=300.0, integrator=name, forcing=THREE) for name in TIME_STEPPING}


@pytest.mark.slow
@pytest.mark.parametrize("integrator", TIME_STEPPING)
def test_three_harmonics_over_300_s_against_the_naive_reference(integrator, naive_three_300s, time_domain_three_300s):
    ds = time_domain_three_300s[integrator]
    assert bool((ds.status == 0).all())
    for (model, direction), ref in naive_three_300s.items():
        case = ds.sel(model=model, direction=direction).squeeze()
        n = ref["energy_point"].shape[1]
        assert max_rel(case.energy_point.values[:, :n], ref["energy_point"]) < 1e-5, (model, direction)
        for name in ("input_energy", "work", "dissipated"):
            assert float(case[name]) == pytest.approx(ref[name], rel=1e-5), (model, direction, name)
        assert float(case.stored_energy) == pytest.approx(ref["stored_energy"], rel=1e-4), (model, direction)


def test_harmonic_agrees_with_the_time_domain_on_inertia_and_dissipation(time_domain_three_300s):
    steady = hte_sweep.simulate(**SEED, duration=300.0, integrator="harmonic", forcing=THREE)
    for ds in time_domain_three_300s.values():
        ratio = (steady.energy / ds.energy).sel(kind=["inertia", "dissipation"]).values
        assert np.all(np.abs(ratio - 1) < 5e-3)


# --- configs/tools.yaml ---------------------------------------------------------------


@pytest.mark.slow
def test_the_tools_study_runs_and_reports_and_plots_per_waveform(tmp_path, dask_scheduler):
    from pathlib import Path

    import yaml

    configs = Path(__file__).resolve().parents[1] / "configs"
    full = load(configs / "tools.yaml")
    assert [w.name for w in full.grid.forcings] == ["sine", "rotary", "percussive"]
    assert len(full.grid.forcings[2].components) == 10 and full.grid.size == 972
    # The same study, smaller: two bands, one tool mass, 1 s.
    data = yaml.safe_load((configs / "tools.yaml").read_text())
    data.update(frequency=[31.5, 100], tool_mass=5, duration=1.0, output=str(tmp_path / "tools.zarr"))
    data["forcing"]["percussive"]["file"] = str(configs / "percussive.csv")
    config = tmp_path / "tools.yaml"
    config.write_text(yaml.safe_dump(data, sort_keys=False))
    assert CliRunner().invoke(main, ["run", str(config), "--scheduler", dask_scheduler]).exit_code == 0
    report = CliRunner().invoke(main, ["report", str(tmp_path / "tools.zarr"), "--at", "frequency=31.5"])
    assert report.exit_code == 0, report.output
    assert (
        "Table 2. D_K = E(iso10068_2012_model2) / E(iso10068_2012_model1) * 100 [%] (forcing rotary)" in report.stdout
    )
    table3 = report.stdout[report.stdout.index("Table 3.") :].splitlines()
    assert [row.split()[0] for row in table3[2:5]] == ["sine", "rotary", "percussive"]
    plot = CliRunner().invoke(
        main, ["plot", str(tmp_path / "tools.zarr"), "--out", str(tmp_path / "fig"), "--at", "frequency=31.5"]
    )
    assert plot.exit_code == 0, plot.output
    names = sorted(p.name for p in (tmp_path / "fig").iterdir())
    # Every waveform in each figure: a panel of bars each, bars grouped by waveform, a line each.
    assert names == [
        "dk_by_kind_f31.5Hz_m5kg.png",
        "dk_input_f31.5Hz_m5kg.png",
        "dk_vs_frequency_m5kg.png",
        "energy_vs_frequency_F100N_m5kg.png",
        "measures_vs_frequency_F100N_m5kg.png",
    ]


def test_a_config_names_waveforms_like_simulate(tmp_path):
    sweep = parse(
        f"models: [{MODEL2}]\ndirections: [z]\nfrequency: 30\namplitude: 100\ntool_mass: 5\n"
        "duration: 1\nforcing:\n  rotary: {components: [{ratio: 1}, {ratio: 2, amplitude: 0.5}]}\n",
        name="w",
    )
    (waveform,) = sweep.grid.forcings
    assert waveform == Sinusoids("rotary", (Component(ratio=1.0), Component(ratio=2.0, amplitude=0.5)))
    other = parse(
        f"models: [{MODEL2}]\ndirections: [z]\nfrequency: 30\namplitude: 100\ntool_mass: 5\n"
        "duration: 1\nforcing:\n  rotary: {components: [{ratio: 1}, {ratio: 2, amplitude: 0.6}]}\n",
        name="w",
    )
    assert other.config_hash != sweep.config_hash
