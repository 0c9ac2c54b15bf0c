"""The vibration measures on the command line: ``report`` and ``plot`` against the store's values,
``impedance`` against the API, bad input as one line and exit status 2."""

import csv
import io
import json
import math
import re

import matplotlib.image
import numpy as np
import pytest
from click.testing import CliRunner

import hte_sweep
from hte_sweep.cli import main
from hte_sweep.results.measures import MEASURES

from .analysis_stores import mark_not_computed, seed_dataset, write_store
from .conftest import MODEL1, MODEL2

TWO_WAVEFORMS = {
    "sine": {"components": [{"ratio": 1}]},
    "rotary": {"components": [{"ratio": 1}, {"ratio": 2, "amplitude": 0.5, "phase": 90}]},
}


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def waveforms():
    return seed_dataset(forcing=TWO_WAVEFORMS)


@pytest.fixture(scope="module")
def waveforms_store(tmp_path_factory, waveforms):
    return write_store(waveforms, tmp_path_factory.mktemp("waveforms") / "waveforms.zarr")


def a_hv(ds, forcing, model):
    """sqrt(a_hwx^2 + a_hwy^2 + a_hwz^2) from the store's values."""
    return math.sqrt(
        sum(ds.weighted_acceleration.sel(forcing=forcing, model=model, direction=d).item() ** 2 for d in "xyz")
    )


def test_json_measures_are_the_store_values_and_the_exposure_follows_them(waveforms_store, waveforms):
    result = run("report", waveforms_store, "--format", "json", "--hours", "2")
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["units"]["weighted_acceleration"] == "m/s^2" and doc["units"]["absorbed_power"] == "W"
    assert doc["units"]["hours_to_action_value"] == "h"
    assert list(doc["measures"]) == ["sine", "rotary"]
    for forcing in ("sine", "rotary"):
        for model in (MODEL1, MODEL2):
            for direction in "xyz":
                for name in MEASURES:
                    want = waveforms[name].sel(forcing=forcing, model=model, direction=direction).item()
                    assert doc["measures"][forcing][model][direction][name] == want
            # By hand: a_hv from the three a_hw, A(8) = a_hv sqrt(2 h / 8 h), 8 h (2.5 / a_hv)^2.
            total = a_hv(waveforms, forcing, model)
            values = doc["exposure"]["values"][forcing][model]
            assert values["vibration_total_value"] == pytest.approx(total, rel=1e-14)
            assert values["daily_exposure"] == pytest.approx(total / 2, rel=1e-14)
            assert values["hours_to_action_value"] == pytest.approx(8 * (2.5 / total) ** 2, rel=1e-14)
            assert values["hours_to_limit_value"] == pytest.approx(8 * (5.0 / total) ** 2, rel=1e-14)
    assert [doc["exposure"][key] for key in ("hours", "action_value", "limit_value")] == [2.0, 2.5, 5.0]


def test_text_shows_the_measures_and_the_exposure_of_each_waveform(waveforms_store, waveforms):
    result = run("report", waveforms_store)
    assert result.exit_code == 0, result.output
    text = result.stdout
    for forcing in ("sine", "rotary"):
        section = text.split(f"Vibration measures of the tool point (ISO 5349-1) (forcing {forcing})\n")[1]
        lines = section.split("\n\n")[0].splitlines()
        assert lines[0].split() == [
            "model",
            "direction",
            "a_rms",
            "[m/s^2]",
            "a_hw",
            "[m/s^2]",
            "absorbed",
            "power",
            "[W]",
        ]
        for line in lines[1:]:
            model, direction, *values = line.split()
            for name, value in zip(MEASURES, values):
                want = waveforms[name].sel(forcing=forcing, model=model, direction=direction).item()
                assert float(value) == pytest.approx(want, rel=1e-5)
        assert len(lines) == 1 + 6
        exposure = text.split(f"Daily exposure for 8 h a day (a_hv: x, y and z at once) (forcing {forcing})\n")[1]
        lines = exposure.split("\n\n")[0].splitlines()[1:]
        rows = {line.split()[0]: line.split()[1:] for line in lines}
        for model in (MODEL1, MODEL2):
            total = a_hv(waveforms, forcing, model)
            a_hv_cell, a8_cell, *times = rows[model]
            assert [float(a_hv_cell), float(a8_cell)] == pytest.approx([total, total], rel=1e-5)  # 8 h: A(8) = a_hv
            # Times as people write them ("5 min", "1 h 30 min"), to the minute or, below one, the second.
            text_times = re.findall(r"\d+ h \d+ min|\d+ min|\d+ s|\d+ h|never", " ".join(times))
            for got, want in zip(text_times, [8 * (2.5 / total) ** 2, 8 * (5 / total) ** 2], strict=True):
                assert abs(hours_of(got) - want) <= (1 / 7200 if want < 1 / 60 else 1 / 120), (got, want)


def hours_of(text: str) -> float:
    """Hours of a time written ``N h MM min``, ``N min``, ``N s`` or ``N h``."""
    scale = {"h": 1.0, "min": 1 / 60, "s": 1 / 3600}
    parts = text.split()
    return sum(float(number) * scale[unit] for number, unit in zip(parts[::2], parts[1::2]))


def test_csv_rows_of_the_measures_are_tidy(waveforms_store, waveforms):
    result = run("report", waveforms_store, "--format", "csv", "--hours", "0.5")
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    measures = [r for r in rows if r["table"] == "measures"]
    assert len(measures) == 2 * 2 * 3 * 3  # forcings, models, directions, measures
    for r in measures:
        want = waveforms[r["kind"]].sel(forcing=r["forcing"], model=r["model"], direction=r["direction"]).item()
        assert float(r["value"]) == want
        assert r["units"] == ("W" if r["kind"] == "absorbed_power" else "m/s^2")
        assert (r["frequency"], r["amplitude"], r["tool_mass"]) == ("30", "200", "5")
    exposure = [r for r in rows if r["table"] == "exposure"]
    assert len(exposure) == 2 * 2 * 5
    for r in exposure:
        total = a_hv(waveforms, r["forcing"], r["model"])
        want = {
            "exposure_hours": 0.5,
            "vibration_total_value": total,
            "daily_exposure": total * 0.25,
            "hours_to_action_value": 8 * (2.5 / total) ** 2,
            "hours_to_limit_value": 8 * (5 / total) ** 2,
        }
        assert float(r["value"]) == pytest.approx(want[r["kind"]], rel=1e-14)
        assert r["direction"] == ""


def test_failed_and_missing_cases(tmp_path, waveforms):
    # A case not computed yet has no measures; a_hv of its model is n/a too.
    store = write_store(mark_not_computed(waveforms, model=MODEL2, direction="z"), tmp_path / "part.zarr")
    doc = json.loads(run("report", store, "--format", "json").stdout)
    assert doc["measures"]["sine"][MODEL2]["z"]["weighted_acceleration"] is None
    assert doc["measures"]["sine"][MODEL2]["x"]["weighted_acceleration"] > 0
    assert doc["exposure"]["values"]["sine"][MODEL2]["vibration_total_value"] is None
    assert doc["exposure"]["values"]["sine"][MODEL1]["vibration_total_value"] > 0


@pytest.mark.slow
def test_a_store_without_measures_or_without_a_direction_reports_what_it_can(tmp_path):
    old = write_store(seed_dataset(directions="z").drop_vars(list(MEASURES)), tmp_path / "old.zarr")
    result = run("report", old)
    assert result.exit_code == 0, result.output
    assert (
        "Note: vibration measures skipped: the store has no tool_acceleration_rms, weighted_acceleration, "
        "absorbed_power (written before hte-sweep had them)"
    ) in result.stdout
    assert "Vibration measures" not in result.stdout and "Table 2" in result.stdout
    assert json.loads(run("report", old, "--format", "json").stdout)["measures"] is None
    plotted = run("plot", old, "--out", tmp_path / "figures")
    assert plotted.exit_code == 0 and "note: vibration measure figures skipped" in plotted.stderr
    two = write_store(seed_dataset(directions=["x", "z"]), tmp_path / "two.zarr")
    result = run("report", two)
    assert result.exit_code == 0, result.output
    assert "Note: a_hv and A(8) skipped: they need the directions x, y and z; the store has x, z" in result.stdout
    assert "Vibration measures of the tool point" in result.stdout and "Daily exposure" not in result.stdout


@pytest.mark.parametrize(
    "hours, message",
    [
        ("0", "error: --hours: must be a positive, finite number of hours, got '0'"),
        ("-2", "error: --hours: must be a positive, finite number of hours, got '-2'"),
        ("nan", "error: --hours: must be a positive, finite number of hours, got 'nan'"),
        ("inf", "error: --hours: must be a positive, finite number of hours, got 'inf'"),
        ("eight", "error: --hours: expected a number of hours, got 'eight'"),
    ],
)
def test_bad_hours_give_one_line_and_exit_2(waveforms_store, hours, message):
    result = run("report", waveforms_store, "--hours", hours)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [message]


@pytest.mark.slow
def test_plot_draws_the_measures_versus_frequency_of_every_waveform_in_one_figure(tmp_path):
    ds = seed_dataset(models=MODEL1, frequency=[10.0, 31.5, 100.0, 315.0], forcing=TWO_WAVEFORMS)
    store = write_store(mark_not_computed(ds, direction="y", frequency=31.5), tmp_path / "part.zarr")
    result = run("plot", store, "--out", tmp_path / "figures")
    assert result.exit_code == 0, result.output
    pngs = [line.removeprefix("wrote ") for line in result.stdout.splitlines() if line.endswith(".png")]
    measures = [p for p in pngs if "measures_vs_frequency" in p]
    assert [p.rsplit("/", 1)[1] for p in measures] == ["measures_vs_frequency_F200N_m5kg.png"]
    image = matplotlib.image.imread(measures[0])
    assert image.shape[:2] == (1050, 1650) and np.ptp(image[..., :3]) > 0.5
    from hte_sweep.outputs import plots

    figure = next(f for s, f in plots.figures(plots.prepare(ds)) if s.startswith("measures"))
    legend = [t.get_text() for t in figure.legends[0].get_texts()]
    assert "forcing sine" in legend and "forcing rotary" in legend  # a line style per waveform
    assert len(figure.axes[0].lines) == 2  # model 1, each waveform


# ------------------------------------------------------------------------------------------- impedance


def test_impedance_figures_per_direction(tmp_path):
    result = run("impedance", "--directions", "x,z", "--frequency", "5:1000", "--points", "50", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    assert result.stdout.splitlines() == [
        f"wrote {tmp_path / name}" for name in ("dpmi_x.png", "dpmi_x.svg", "dpmi_z.png", "dpmi_z.svg")
    ]
    image = matplotlib.image.imread(tmp_path / "dpmi_z.png")
    assert image.shape[:2] == (960, 1200) and np.ptp(image[..., :3]) > 0.5


def test_impedance_csv_is_the_api_table(tmp_path):
    result = run(
        "impedance",
        "--models",
        MODEL2,
        "--models",
        MODEL1,
        "--directions",
        "y",
        "--frequency",
        "10:500",
        "--points",
        "5",
        "--format",
        "csv",
    )
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    f = np.geomspace(10.0, 500.0, 5)
    ds = hte_sweep.impedance([MODEL2, MODEL1], "y", f)
    assert [r["model"] for r in rows] == [MODEL2] * 5 + [MODEL1] * 5
    assert [float(r["frequency_Hz"]) for r in rows] == pytest.approx(list(f) * 2, rel=1e-6)
    for r in rows:
        z = ds.impedance.sel(model=r["model"]).sel(frequency=float(r["frequency_Hz"]), method="nearest").item()
        assert complex(float(r["impedance_real_N_s_per_m"]), float(r["impedance_imag_N_s_per_m"])) == pytest.approx(
            z, rel=1e-6
        )
        assert float(r["impedance_phase_deg"]) == pytest.approx(np.degrees(np.angle(z)), abs=1e-5)
    written = run("impedance", "--directions", "y", "--format", "csv", "--out", tmp_path / "table")
    assert written.stdout == f"wrote {tmp_path / 'table' / 'dpmi.csv'}\n"
    assert len((tmp_path / "table" / "dpmi.csv").read_text().splitlines()) == 1 + 2 * 200


@pytest.mark.parametrize(
    "args, message",
    [
        (("--models", "nope", "--format", "csv"), f"error: --models: unknown model 'nope'; known: {MODEL1}, {MODEL2}"),
        (
            ("--directions", "x,w", "--format", "csv"),
            f"error: --directions: model '{MODEL1}' has no direction 'w'; it has x, y, z",
        ),
        (("--models", ",", "--format", "csv"), "error: --models: empty"),
        (
            ("--frequency", "0:100", "--format", "csv"),
            "error: --frequency: LO must be a positive number of Hz, got '0'",
        ),
        (("--frequency", "100:10", "--format", "csv"), "error: --frequency: LO must be below HI, got '100:10'"),
        (("--frequency", "10:abc", "--format", "csv"), "error: --frequency: HI expected a number of Hz, got 'abc'"),
        (("--frequency", "-3", "--format", "csv"), "error: --frequency: must be a positive number of Hz, got '-3'"),
        (
            ("--frequency", "1:2:3", "--format", "csv"),
            "error: --frequency: expected LO:HI or one frequency [Hz], got '1:2:3'",
        ),
        (("--points", "1", "--format", "csv"), "error: --points: must be 2 to 100000, got 1"),
        (("--points", "many", "--format", "csv"), "error: --points: expected a whole number, got 'many'"),
        (("--format", "png"), "error: --format: unknown 'png'; choose one of figures, csv"),
        ((), "error: --out: required for figures; the directory to write them to (or use --format csv)"),
        (
            ("--model-file", "absent.yaml", "--format", "csv"),
            "error: --model-file: cannot read 'absent.yaml': No such file or directory",
        ),
    ],
)
def test_impedance_bad_input_gives_one_line_and_exit_2(args, message):
    result = run("impedance", *args)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [message]


def test_readme_example_of_the_measures_runs(capsys):
    from .docs_text import python_blocks, section

    (code,) = python_blocks(section("measures"))
    exec(compile(code, "docs (measures)", "exec"), {})
    out = capsys.readouterr().out
    assert "3.162 (2.0, 2.0, 1.414" in out and "True" in out
    assert "iso10068_2012_model2" in out and "241.0" in out  # |Z| of model 2 z at 500 Hz
