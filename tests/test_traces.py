"""Case traces: from the sweeps' own kernels, so their last cumulative energies are the case's."""

import itertools

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

import hte_sweep
from hte_sweep.cli import main
from hte_sweep.engine import integrators
from hte_sweep.engine.integrators import TimeStepping

from .conftest import MODEL1, MODEL2

TIME_STEPPING = [name for name, m in integrators.INTEGRATORS.items() if isinstance(m, TimeStepping)]
ROTARY = {"components": [{"ratio": 1}, {"ratio": 2, "amplitude": 0.5, "phase": 90}]}


@pytest.mark.slow
@pytest.mark.parametrize("integrator", TIME_STEPPING)
@pytest.mark.parametrize(
    "options",
    [
        dict(duration=2.0),
        dict(duration=3.01, frequency=31.7),
        dict(duration=1.0, dt=1e-4),
        dict(duration=1.5, forcing=ROTARY),
    ],
    ids=["periods", "partial-period", "explicit-dt", "waveform"],
)
def test_the_last_cumulative_energies_are_the_cases(integrator, options):
    tr = hte_sweep.trace(MODEL2, "x", integrator=integrator, every=50, **options)
    ds = hte_sweep.simulate(
        models=MODEL2, directions="x", integrator=integrator, steady_state="off", **options
    ).squeeze()
    last = tr.cumulative_energy.isel(time=-1).values
    np.testing.assert_allclose(last, ds.energy_point.values, rtol=1e-12)
    assert tr.time.values[-1] == pytest.approx(options["duration"], rel=1e-12)


def test_the_powers_integrate_to_the_cumulative_energies():
    # Every step sampled: the trapezoid rule on the absolute powers is an independent quadrature.
    tr = hte_sweep.trace(MODEL1, "z", duration=0.5, every=1)
    t = tr.time.values
    powers = np.abs(tr.power.values)
    integral = np.sum(0.5 * (powers[1:] + powers[:-1]) * np.diff(t)[:, None, None], axis=0)
    np.testing.assert_allclose(integral, tr.cumulative_energy.isel(time=-1).values, rtol=2e-3)
    steps = np.diff(tr.cumulative_energy.values, axis=0)
    assert np.all(steps[:, [0, 2]] >= 0)  # inertia and elasticity: sums of total variations
    # Dissipation: a trapezoid sum with its Hermite end term, which moves by rounding only.
    assert np.all(steps[:, 1] >= -1e-12 * tr.cumulative_energy.values.max())


def test_the_trace_starts_at_rest_and_labels_its_case():
    tr = hte_sweep.trace(MODEL1, "y", frequency=40.0, amplitude=100.0, tool_mass=3.0, duration=0.2, every=10)
    assert np.all(tr.isel(time=0)[["u", "v", "force"]].to_array() == 0)
    assert tr.attrs["model"] == MODEL1 and tr.attrs["frequency"] == 40.0 and tr.attrs["forcing"] == "sine"
    assert tr.u.attrs["units"] == "m" and tr.cumulative_energy.dims == ("time", "kind", "point")


def test_a_trace_spells_its_units_as_the_results_do():
    from hte_sweep.results.variables import VARIABLES

    spelt = {variable.units for variable in VARIABLES.values()} | {"m", "m/s", "N", "s"}
    tr = hte_sweep.trace(MODEL1, "y", frequency=40.0, amplitude=100.0, tool_mass=3.0, duration=0.05)
    units = {name: tr[name].attrs["units"] for name in tr.variables if "units" in tr[name].attrs}
    assert units["a"] == "m/s^2"
    assert set(units.values()) <= spelt, units


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(integrator="harmonic"), "integrator: harmonic has no time steps to trace"),
        (dict(every=0), "every: expected a whole number of steps >= 1, got 0"),
        (dict(frequency=-1.0), "frequency: must be positive"),
    ],
)
def test_bad_arguments_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        hte_sweep.trace(MODEL1, "z", **{"duration": 0.1, **kwargs})


@pytest.mark.slow
def test_the_command_writes_the_trace_and_a_figure(write_config, tmp_path):
    config = write_config(duration=0.2)
    out = tmp_path / "traces"
    result = CliRunner().invoke(
        main,
        [
            "trace",
            str(config),
            "--case",
            f"model={MODEL2},direction=z,frequency=80,amplitude=250,tool_mass=6",
            "--out",
            str(out),
            "--every",
            "4",
        ],
    )
    assert result.exit_code == 0, result.output
    (store,) = out.glob("*.zarr")
    (png,) = out.glob("*.png")
    tr = xr.open_zarr(store)
    assert tr.attrs["frequency"] == 80.0 and png.stat().st_size > 20_000
    direct = hte_sweep.trace(MODEL2, "z", frequency=80.0, amplitude=250.0, tool_mass=6.0, duration=0.2, every=4)
    np.testing.assert_array_equal(tr.cumulative_energy.values, direct.cumulative_energy.values)


@pytest.mark.slow
@pytest.mark.parametrize(
    "selection",
    [
        ["--at", f"model={MODEL2}", "direction=z", "frequency=80", "amplitude=250", "tool_mass=6"],
        ["--at", f"model={MODEL2},direction=z", "--at", "frequency=80 amplitude=250,tool_mass=6"],
        ["--case", f"model={MODEL2},direction=z,frequency=80,amplitude=250,tool_mass=6"],
    ],
    ids=["at-spaces", "at-commas-twice", "case"],
)
def test_a_case_is_picked_with_at_as_in_report_and_plot(write_config, tmp_path, selection):
    config = write_config(duration=0.2)
    out = tmp_path / "traces"
    result = CliRunner().invoke(main, ["trace", str(config), *selection, "--out", str(out), "--every", "8"])
    assert result.exit_code == 0, result.output
    (store,) = out.glob("*.zarr")
    tr = xr.open_zarr(store)
    assert (tr.attrs["model"], tr.attrs["frequency"], tr.attrs["tool_mass"]) == (MODEL2, 80.0, 6.0)


def test_at_and_case_together_are_refused(write_config, tmp_path):
    config = write_config(duration=0.2)
    args = ["trace", str(config), "--at", f"model={MODEL2}", "--case", "direction=z", "--out", str(tmp_path / "t")]
    result = CliRunner().invoke(main, args)
    assert (
        result.exit_code == 2 and result.stderr == "error: --case: give the case with --at or with --case, not both\n"
    )
    assert not (tmp_path / "t").exists()


def test_an_at_error_names_at(write_config, tmp_path):
    config = write_config(duration=0.2)
    result = CliRunner().invoke(main, ["trace", str(config), "--at", "direction=z", "--out", str(tmp_path / "t")])
    assert result.exit_code == 2 and result.stderr.startswith("error: --at: model: the config has several")


@pytest.mark.parametrize(
    "case, message",
    [
        ("model=nobody,direction=z,frequency=80,amplitude=250,tool_mass=6", "--case: model=nobody: not in the config"),
        ("direction=z,frequency=80,amplitude=250,tool_mass=6", "--case: model: the config has several"),
        (f"model={MODEL2},direction=z,frequency=50,amplitude=250,tool_mass=6", "--case: frequency=50: not a value"),
        (f"model={MODEL2},direction=z,frequency=80,amplitude=250,mass=6", "--case: unknown key 'mass'"),
        (f"model={MODEL2},direction=z,frequency=x,amplitude=250,tool_mass=6", "--case: frequency: expected a number"),
        (
            f"model={MODEL2},direction=z,frequency=80,amplitude=250,tool_mas=6",
            "--case: unknown key 'tool_mas'; did you mean 'tool_mass'? (use model, direction,",
        ),
        (
            f"model={MODEL2}x,direction=z,frequency=80,amplitude=250,tool_mass=6",
            f"--case: model={MODEL2}x: not in the config; did you mean '{MODEL2}'? (choose one of {MODEL1}, {MODEL2})",
        ),
    ],
)
def test_a_bad_case_is_one_line(write_config, tmp_path, case, message):
    result = CliRunner().invoke(
        main, ["trace", str(write_config(duration=0.2)), "--case", case, "--out", str(tmp_path / "t")]
    )
    assert result.exit_code == 2
    (line,) = result.stderr.splitlines()
    assert line.startswith(f"error: {message}"), line
    assert not (tmp_path / "t").exists()


def test_a_scaled_case_is_the_case_of_a_model_with_that_coefficient(tmp_path):
    # k2 of model 1, z, scaled by 1.3 through `parameters`, and written into a model file by hand.
    model_file = tmp_path / "stiffer.yaml"
    model_file.write_text(
        "models:\n  stiffer:\n    directions:\n      z:\n"
        "        points: [{mass: 1.2458}, {mass: 0.0742}]\n"
        "        elements:\n          - {between: [ground, 1], k: 1000, c: 108.1}\n"
        f"          - {{between: [1, 2], k: {50000 * 1.3!r}, c: 142.4}}\n"
        "        tool_point: 2\n        force_point: 2\n"
    )
    scaled = hte_sweep.trace(MODEL1, "z", duration=0.5, every=25, parameters={"k2": 1.3})
    by_hand = hte_sweep.trace("stiffer", "z", duration=0.5, every=25, model_files=[model_file])
    np.testing.assert_allclose(scaled.cumulative_energy.values, by_hand.cumulative_energy.values, rtol=1e-13)
    assert scaled.attrs["scale k2"] == 1.3
    with pytest.raises(ValueError, match="parameters: a trace takes one scale factor per key"):
        hte_sweep.trace(MODEL1, "z", duration=0.1, parameters={"k2": [1.0, 1.3]})


def test_the_command_picks_the_scale_factor_of_the_case(write_config, tmp_path):
    config = write_config(
        models=[MODEL1],
        directions=["z"],
        frequency=30,
        amplitude=200,
        tool_mass=5,
        duration=0.3,
        parameters={"k2": [1.0, 1.3]},
    )
    out = tmp_path / "traces"
    result = CliRunner().invoke(main, ["trace", str(config), "--case", "scale_k2=1.3", "--out", str(out)])
    assert result.exit_code == 0, result.output
    (store,) = out.glob("*_k2x1.3.zarr")
    direct = hte_sweep.trace(MODEL1, "z", duration=0.3, parameters={"k2": 1.3})
    np.testing.assert_array_equal(xr.open_zarr(store).cumulative_energy.values, direct.cumulative_energy.values)
    bad = CliRunner().invoke(main, ["trace", str(config), "--case", "frequency=30", "--out", str(out)])
    assert bad.exit_code == 2 and "--case: scale_k2: the config has several; choose one of 1, 1.3" in bad.stderr


def test_a_window_keeps_the_samples_of_a_full_trace_and_progress_reaches_the_end():
    kw = dict(model=MODEL1, direction="z", duration=0.5, every=4)
    whole = hte_sweep.trace(**kw)
    told = []
    part = hte_sweep.trace(**kw, window=(0.2, 0.3), progress=lambda done, total: told.append((done, total)))
    kept = whole.sel(time=slice(0.2, 0.3))
    assert part.sizes["time"] == kept.sizes["time"] > 10
    for name in ("u", "force", "cumulative_energy"):
        assert part[name].values.tobytes() == kept[name].values.tobytes()
    assert told and told[-1][0] == told[-1][1] and all(a[0] <= b[0] for a, b in itertools.pairwise(told))
    from hte_sweep.errors import InputError

    with pytest.raises(InputError, match="window: the start must be before the end"):
        hte_sweep.trace(**kw, window=(0.3, 0.2))


def test_the_trace_command_takes_a_window(tmp_path):
    config = tmp_path / "one.yaml"
    config.write_text(
        f"models: [{MODEL1}]\ndirections: [z]\nfrequency: 30\namplitude: 200\ntool_mass: 5\nduration: 0.5\n"
    )
    result = CliRunner().invoke(main, ["-q", "trace", str(config), "--out", str(tmp_path / "t"), "--window", "0.4:"])
    assert result.exit_code == 0, result.output
    (store,) = (tmp_path / "t").glob("*_t0.4-s.zarr")
    assert float(xr.open_zarr(store).time.min()) >= 0.4
    bad = CliRunner().invoke(main, ["trace", str(config), "--out", str(tmp_path / "t"), "--window", "a:b"])
    assert bad.exit_code == 2 and bad.stderr.startswith("error: --window: expected START:END in seconds")


def test_the_figure_of_a_long_trace_zooms_on_its_first_and_last_periods():
    from hte_sweep.outputs.trace_figure import ZOOM_PERIODS, trace_figure

    long = hte_sweep.trace(MODEL2, "z", frequency=30.0, amplitude=100.0, tool_mass=5.0, duration=3.0)
    figure = trace_figure(long)
    assert len(figure.axes) == 12  # 4 rows: the start, the whole run, the end
    window = ZOOM_PERIODS / 30.0
    start, whole, end = figure.axes[0], figure.axes[1], figure.axes[2]
    assert start.get_xlim()[1] < 1.1 * window and end.get_xlim()[0] > 3.0 - 1.1 * window
    assert whole.get_xlim()[1] >= 3.0
    assert start.get_ylim() == whole.get_ylim() == end.get_ylim()  # one scale for the motion
    short = trace_figure(hte_sweep.trace(MODEL2, "z", frequency=30.0, amplitude=100.0, tool_mass=5.0, duration=0.5))
    assert len(short.axes) == 4
