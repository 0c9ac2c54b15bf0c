"""Messages: bad input is one line naming the key, the file and the line at fault, exit status 2, with
nothing on disk touched; numbers beyond float64 are neither warned about nor taken for results.

A forcing file changed before a resume, a CSV header as Excel writes it and cells such as ``1_0`` of a
forcing file are tested in test_reliability_bounds.py.
"""

import math
import os
import warnings

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

import hte_sweep
from hte_sweep.analysis.fit import read_measured
from hte_sweep.cli import main
from hte_sweep.results.variables import STATUS_NONFINITE, STATUS_OK
from hte_sweep.study.config import parse
from hte_sweep.sweep.runner import _which

from .conftest import MODEL1, MODEL2
from .reliability import ONE_CASE, tree_digest

GRID = ONE_CASE


def refusal(text: str, base=None) -> str:
    with pytest.raises(ValueError) as caught:
        parse(text, name="m", **({"base": base} if base is not None else {}))
    message = str(caught.value)
    assert "\n" not in message
    return message


def one_line(result) -> str:
    """The message of a command refused as bad input."""
    assert result.exit_code == 2, result.output
    assert isinstance(result.exception, SystemExit)
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    return lines[0]


# --- a component's frequency is named by its own key -----------------------------------------


@pytest.mark.parametrize(
    "forcing, integrator, message",
    [
        (
            "{w: {components: [{ratio: 1}, {ratio: 1.0e12}]}}",
            "rk4",
            "forcing.w.components[1].ratio: 1e+12 x 20 Hz = 2e+13 Hz over a duration of 1 s needs 2.56e+15 steps at "
            "dt auto (128 per period); a case may take at most 1e+12",
        ),
        (
            "{w: {components: [{ratio: 1.0e150}]}}",
            "harmonic",
            "forcing.w.components[0].ratio: 1e+150 x 20 Hz = 2e+151 Hz makes w^2 = (2 pi f)^2 in the dynamic stiffness",
        ),
        (
            "{w: {components: [{ratio: 1}, {hz: 1.0e12}]}}",
            "rk4",
            "forcing.w.components[1].hz: 1e+12 Hz over a duration of 1 s needs 1.28e+14 steps",
        ),
    ],
)
def test_a_component_frequency_out_of_range_is_named_by_its_ratio_or_hz(forcing, integrator, message):
    assert refusal(GRID + f"integrator: {integrator}\nforcing: {forcing}\n").startswith(message)


def test_a_case_frequency_out_of_range_is_still_named_frequency():
    text = GRID.replace("[20.0]", "[20.0, 1.0e300]") + "forcing: {w: {components: [{ratio: 1}, {ratio: 2}]}}\n"
    assert refusal(text).startswith("frequency: 2e+300 Hz over a duration of 1 s needs")


def test_a_ratio_of_a_forcing_file_out_of_range_names_the_file_line_and_column(tmp_path):
    (tmp_path / "w.csv").write_text("ratio,amplitude\n1,1\n1e12,0.5\n")
    config = tmp_path / "study.yaml"
    config.write_text(GRID + f"forcing: {{w: {{file: w.csv}}}}\noutput: {str(tmp_path / 'never.zarr')!r}\n")
    before = tree_digest(tmp_path)
    line = one_line(CliRunner().invoke(main, ["run", str(config)]))
    assert line == (
        f"error: forcing.w.file: {str(tmp_path / 'w.csv')!r} line 3, column ratio: 1e+12 x 20 Hz = 2e+13 Hz over a "
        "duration of 1 s needs 2.56e+15 steps at dt auto (128 per period); a case may take at most 1e+12"
    )
    assert tree_digest(tmp_path) == before


# --- a component's amplitude far from 1 -----------------------------------------------------------


@pytest.mark.parametrize("integrator", ["rk4", "exact", "harmonic"])
def test_a_component_amplitude_far_from_1_is_computed_right_or_failed_without_a_warning(integrator):
    """The kernels run a case at a force F0 a_max within their range (a_max the largest component
    amplitude) and scale its results, as they do for F0 alone; numbers beyond float64 are status 1."""
    grid = dict(models=[MODEL1, MODEL2], directions=["x", "z"], frequency=[30.0], tool_mass=[5.0], duration=0.2)

    def run(weight, amplitude):
        forcing = [{"ratio": 1, "amplitude": weight}, {"ratio": 2, "amplitude": weight / 2, "phase": 30}]
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            return hte_sweep.simulate(amplitude=[amplitude], forcing=forcing, integrator=integrator, **grid)

    expected = run(1.0, 1.0).energy
    for weight, amplitude in [(1e25, 1e-5), (1e-30, 1.0), (1e10, 1e10)]:
        ds = run(weight, amplitude)
        assert (ds.status == STATUS_OK).all(), (weight, amplitude)
        force = weight * amplitude
        np.testing.assert_allclose(ds.energy / force / force, expected, rtol=1e-12, err_msg=f"{weight:g} {amplitude:g}")
    for weight, amplitude in [(1e300, 1.0), (1.0, 1e200)]:  # energies of order 1e600 and 1e400
        ds = run(weight, amplitude)
        assert (ds.status == STATUS_NONFINITE).all() and np.isnan(ds.energy).all(), (weight, amplitude)


def test_a_sweep_with_a_component_amplitude_beyond_float64_reports_its_cases_failed(tmp_path):
    config = tmp_path / "huge.yaml"
    config.write_text(
        GRID
        + "integrator: harmonic\nforcing: {w: {components: [{ratio: 1, amplitude: 1.0e300}]}}\n"
        + f"output: {str(tmp_path / 'huge.zarr')!r}\n"
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # a warning would end the run
        result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 0, result.output
    assert "1 failed (status 1" in result.stdout


# --- impedance over a bounded range of frequencies ----------------------------------------------------


@pytest.mark.parametrize(
    "frequency, message",
    [
        ("1e-300:1e300", "error: --frequency: LO must be within 0.001 to 1e+06 Hz, got '1e-300'"),
        ("10:1e300", "error: --frequency: HI must be within 0.001 to 1e+06 Hz, got '1e300'"),
        ("2e6", "error: --frequency: must be within 0.001 to 1e+06 Hz, got '2e6'"),
    ],
)
def test_impedance_refuses_frequencies_beyond_its_range_in_one_line(frequency, message, tmp_path):
    result = CliRunner().invoke(
        main, ["impedance", "--format", "csv", "--frequency", frequency, "--out", str(tmp_path / "out")]
    )
    assert one_line(result) == message
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match=r"^frequency: must be within 0\.001 to 1e\+06 Hz, got 1e\+300$"):
        hte_sweep.impedance(MODEL1, "z", [10.0, 1e300])


def test_impedance_at_the_ends_of_its_range_is_finite():
    result = CliRunner().invoke(main, ["impedance", "--format", "csv", "--frequency", "0.001:1e6", "--points", "40"])
    assert result.exit_code == 0, result.output
    rows = [line.split(",") for line in result.stdout.splitlines()[1:]]
    assert len(rows) == 2 * 3 * 40
    assert all(math.isfinite(float(cell)) for row in rows for cell in row[2:])


def test_a_model_whose_impedance_leaves_float64_is_refused_naming_the_frequency(tmp_path):
    chain = {
        "points": [{"mass": 1e10}, {"mass": 1e10}],
        "elements": [{"between": ["ground", 1], "k": 1e307, "c": 10}, {"between": [1, 2], "k": 1e307, "c": 20}],
        "tool_point": 2,
        "force_point": 2,
    }
    (tmp_path / "m.yaml").write_text(yaml.safe_dump({"models": {"stiff": {"directions": {"z": chain}}}}))
    args = ["impedance", "--models", "stiff", "--directions", "z", "--model-file", str(tmp_path / "m.yaml")]
    result = CliRunner().invoke(main, [*args, "--format", "csv", "--frequency", "0.001:1e6"])
    assert one_line(result) == (
        "error: --frequency: at 0.001 Hz the impedance or apparent mass of model stiff, direction z is beyond "
        "float64; choose frequencies nearer the model's resonances"
    )


# --- damage notes name many batches briefly ---------------------------------------------------------


def test_a_note_names_runs_of_batches_as_ranges_and_counts_what_it_leaves_out():
    assert _which([4]) == "batch 4 is"
    assert _which([4, 3]) == "batches 3, 4 are"
    assert _which(range(150)) == "batches 0-149 are"
    assert _which([*range(100), 150]) == "batches 0-99, 150 are"
    assert _which(range(0, 300, 2)) == "batches 0, 2, 4, 6, 8, 10, 12, 14 and 142 more (150 in all) are"
    assert len(_which(range(0, 10**6, 2))) < 100


# --- phases modulo 360 --------------------------------------------------------------------------


@pytest.mark.parametrize("integrator", ["rk4", "harmonic"])
def test_a_phase_is_reduced_modulo_360_to_the_very_numbers(integrator):
    def run(phase):
        forcing = [{"ratio": 1}, {"ratio": 2, "amplitude": 0.5, "phase": phase}]
        return hte_sweep.simulate(MODEL1, "z", 30.0, 100.0, 5.0, duration=0.3, integrator=integrator, forcing=forcing)

    for phase, same in ((370.0, 10.0), (10.0 + 360 * 10**6, 10.0), (-370.0, -10.0), (720.0, 0.0)):
        ds, expected = run(phase), run(same)
        for name in expected.data_vars:
            np.testing.assert_array_equal(ds[name].values, expected[name].values, err_msg=f"{phase} {name}")
        assert ds.attrs["forcing_components"] == expected.attrs["forcing_components"]


def test_a_phase_of_a_forcing_file_is_reduced_too(tmp_path):
    def components(phase):
        (tmp_path / "w.csv").write_text(f"ratio,amplitude,phase\n1,1,0\n2,0.5,{phase}\n")
        return parse(GRID + "forcing: {w: {file: w.csv}}\n", name="f", base=tmp_path).grid.forcings[0].components

    assert components(370) == components(10)
    assert components(370)[1].phase == math.radians(10.0)


# --- measured impedance files are read as forcing files are ----------------------------------------

HEADER = "frequency,real,imag\n"
ROWS = "".join(f"{f:g},{100.0 + f:g},{f / 2:g}\n" for f in (10, 20, 40, 80, 160, 320, 480))


@pytest.mark.parametrize(
    "text, message",
    [
        (HEADER + "1_0,1,1\n" + ROWS, "line 2, column frequency: expected a number, got '1_0'"),
        (HEADER + ROWS + "500,1,\u0661\n", "line 9, column imag: expected a number, got '\u0661'"),
        (HEADER + ROWS + "1e300,1,1\n", "line 9, column frequency: must be within 0.001 to 1e+06 Hz, got 1e+300"),
        (HEADER + ROWS + "1e-300,1,1\n", "line 9, column frequency: must be within 0.001 to 1e+06 Hz, got 1e-300"),
        (HEADER + ROWS + "500,1e308,1e308\n", "line 9: |Z| must be within 1e-06 to 1e+09 N s/m, got 1.41e+308"),
        (HEADER + ROWS + '500,1,"' + "9" * 200_000 + "\n", "line 9: not CSV (field larger than field limit"),
        (HEADER + ROWS + "500,1\0,1\n", "is not a text file (it holds NUL bytes); give a CSV file"),
        (HEADER + ROWS + "500,1,1 \xe9\n", "line 9: not UTF-8 text (byte 0xe9); save it as UTF-8"),
    ],
)
def test_a_measured_file_is_refused_in_one_line_naming_the_file_and_line(text, message, tmp_path):
    path = tmp_path / "m.csv"
    path.write_bytes(text.encode("latin-1") if "not UTF-8" in message else text.encode())
    out = tmp_path / "fitted.yaml"
    args = [
        "fit",
        str(path),
        "--model",
        MODEL1,
        "--direction",
        "z",
        "--free",
        "k1,c1",
        "--name",
        "me",
        "--out",
        str(out),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        line = one_line(CliRunner().invoke(main, args))
    assert line.startswith(f"error: measured: {str(path)!r} ") and message in line, line
    assert len(line) < 200 + len(str(path)) and "9999999999" not in line
    assert not out.exists()


@pytest.mark.parametrize("kind", ["character device", "FIFO", "directory"])
def test_a_measured_file_must_be_a_regular_file(kind, tmp_path):
    if kind == "character device":
        path = "/dev/zero"
    elif kind == "FIFO":
        os.mkfifo(tmp_path / "pipe.csv")
        path = str(tmp_path / "pipe.csv")
    else:
        path = str(tmp_path)
    with pytest.raises(ValueError) as caught:
        read_measured(path)
    assert str(caught.value) == f"measured: {path!r} is a {kind}, not a regular file; give a CSV file"


def test_a_measured_file_over_its_cap_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr("hte_sweep.analysis.fit.MAX_CSV_BYTES", 100)
    (tmp_path / "m.csv").write_text(HEADER + ROWS * 3)
    with pytest.raises(ValueError, match=r"is larger than 100 bytes$"):
        read_measured(tmp_path / "m.csv")


def test_a_measured_file_as_excel_writes_it_is_read(tmp_path):
    (tmp_path / "plain.csv").write_text(HEADER + ROWS)
    (tmp_path / "excel.csv").write_text("Frequency, Real ,IMAG\r\n" + ROWS.replace("\n", "\r\n"), encoding="utf-8-sig")
    plain, excel = read_measured(tmp_path / "plain.csv")[""], read_measured(tmp_path / "excel.csv")[""]
    np.testing.assert_array_equal(plain.frequency, excel.frequency)
    np.testing.assert_array_equal(plain.impedance, excel.impedance)


def test_measured_arrays_are_bounded_as_files_are():
    from hte_sweep.analysis.fit import fit_impedance

    f = np.array([10.0, 20.0, 40.0, 1e300])
    with pytest.raises(ValueError, match=r"^measured: frequencies must be within 0\.001 to 1e\+06 Hz$"):
        fit_impedance((f, np.full(4, 100 + 10j)), MODEL1, "z", name="me", free="k1")
    with pytest.raises(ValueError, match=r"^measured: every \|Z\| must be within 1e-06 to 1e\+09 N s/m$"):
        fit_impedance((f[:3], np.array([100.0, 1e300, 100.0])), MODEL1, "z", name="me", free="k1")


# --- glove parameters ----------------------------------------------------------------------------


LIMITS = [("stiffness", "k", 1e13, "1e+12 N/m"), ("damping", "c", 1e7, "1e+06 N s/m"), ("mass", "m", 11.0, "10 kg")]


@pytest.mark.parametrize("key, letter, value, limit", LIMITS)
def test_a_glove_parameter_beyond_any_glove_is_refused_naming_it(key, letter, value, limit, tmp_path):
    glove = {"stiffness": 5e4, "damping": 50.0, key: value}
    detail = f"must be at most {limit} (beyond any glove), got {value:g}"
    config = tmp_path / "study.yaml"
    config.write_text(GRID + f"glove: {{soft: {glove}}}\noutput: {str(tmp_path / 'never.zarr')!r}\n")
    before = tree_digest(tmp_path)
    assert one_line(CliRunner().invoke(main, ["run", str(config)])) == f"error: glove['soft'].{key}: {detail}"
    assert tree_digest(tmp_path) == before
    option = f"soft:k={glove['stiffness']:g},c={glove['damping']:g},m={glove.get('mass', 0):g}"
    result = CliRunner().invoke(main, ["glove", "--glove", option, "--out", str(tmp_path / "figures")])
    assert one_line(result) == f"error: --glove soft {letter}: {detail}"
    assert not (tmp_path / "figures").exists()
    with pytest.raises(ValueError, match=rf"^glove\.{key}: must be at most"):
        hte_sweep.transmissibility(MODEL1, "z", glove=glove)


@pytest.mark.parametrize(
    "option, message",
    [
        ("soft:k=1_0,c=50", "error: --glove: 'soft:k=1_0,c=50': k: expected a number, got '1_0'"),
        ("soft:k=5e4,c=0x10", "error: --glove: 'soft:k=5e4,c=0x10': c: expected a number, got '0x10'"),
        ("soft:k=inf,c=50", "error: --glove: 'soft:k=inf,c=50': k: expected a finite number, got 'inf'"),
        (f"soft:k=5e4,c={'x' * 200}", "error: --glove: 'soft:k=5e4,c=xxxxxxxxxxxxxxxxxxxx"),
    ],
)
def test_a_glove_on_the_command_line_takes_plain_numbers(option, message):
    line = one_line(CliRunner().invoke(main, ["glove", "--glove", option]))
    assert line.startswith(message) and len(line) < 200, line


@pytest.mark.parametrize("contact", ["single", "split"])
def test_gloves_at_their_bounds_give_finite_numbers(contact):
    f = np.geomspace(1e-3, 1e6, 30)
    for glove in (
        {"stiffness": 1e12, "damping": 1e6, "mass": 10.0},
        {"stiffness": 1e12, "damping": 0.0},
        {"stiffness": 0.0, "damping": 1e6, "mass": 10.0},
    ):
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            warnings.simplefilter("ignore", UserWarning)  # beyond ISO 10068's 10-500 Hz
            ds = hte_sweep.transmissibility([MODEL1, MODEL2], ["x", "y", "z"], f, glove=glove, contact=contact)
        assert np.isfinite(ds.transmissibility).all() and np.isfinite(ds.tr_m).all(), glove


def test_a_glove_that_makes_a_case_take_too_many_steps_is_named():
    text = GRID.replace("duration: 1", "duration: 30000") + "glove: {rigid: {stiffness: 1.0e12, damping: 1.0e6}}\n"
    assert refusal(text).startswith(
        f"glove['rigid']: in model {MODEL1}, direction x, tool_mass 2 kg: rk4 at dt auto needs "
    )
