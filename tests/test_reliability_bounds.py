"""What bounds the input: a forcing CSV file read with a size cap and only if it is a regular file, quoted
in messages at most a few tens of characters at a time; a sensitivity sample count checked before it is
drawn; a waveform's component count checked before its kernel is compiled; a trace's size checked
before it is computed; names that become file names."""

import os
import signal
from contextlib import contextmanager

import numpy as np
import pytest
from click.testing import CliRunner

import hte_sweep
from hte_sweep.cli import main
from hte_sweep.engine.forcing import MAX_COMPONENTS, Component, Sinusoids
from hte_sweep.engine.forcing.csvfile import MAX_FILE_BYTES
from hte_sweep.study.config import load, parse

from .conftest import MODEL1, MODEL2
from .reliability import ONE_CASE

GRID = ONE_CASE + "integrator: harmonic\n"


def forcing_config(file: str) -> str:
    return GRID + f"forcing: {{perc: {{file: {file!r}}}}}\n"


@contextmanager
def within(seconds: int):
    """Fail instead of hanging."""

    def stop(signum, frame):
        pytest.fail(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, stop)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def refusal(tmp_path, file: str) -> str:
    with within(10), pytest.raises(ValueError) as caught:
        parse(forcing_config(file), name="f", base=tmp_path)
    message = str(caught.value)
    assert message.startswith("forcing.perc.file: ") and "\n" not in message
    return message


# --- the forcing CSV file ---------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["character device", "FIFO", "directory"])
def test_a_forcing_file_that_is_not_a_regular_file_is_refused_without_reading_it(kind, tmp_path):
    if kind == "character device":
        file = "/dev/zero"
    elif kind == "FIFO":
        os.mkfifo(tmp_path / "pipe.csv")
        file = "pipe.csv"
    else:
        (tmp_path / "dir.csv").mkdir()
        file = "dir.csv"
    message = refusal(tmp_path, file)
    assert message.endswith(f"is a {kind}, not a regular file; give a CSV file")


def test_a_forcing_file_over_the_cap_is_refused_even_where_its_size_is_not_known(tmp_path, monkeypatch):
    """A file of /proc says it has 0 bytes: the cap holds on what is read, not on what stat says."""
    from hte_sweep.engine.forcing import csvfile

    big = tmp_path / "big.csv"
    big.write_text("ratio,amplitude\n" + "1,1\n" * (MAX_FILE_BYTES // 4 + 1))
    assert refusal(tmp_path, "big.csv").endswith(f"is larger than {MAX_FILE_BYTES:,} bytes")
    monkeypatch.setattr(csvfile, "MAX_FILE_BYTES", 100)
    small = tmp_path / "small.csv"
    small.write_text("ratio,amplitude\n" + "1,1\n" * 30)
    assert small.stat().st_size > 100
    real_fstat = os.fstat

    def zero_size(fd):  # as /proc reports its files
        result = real_fstat(fd)
        return os.stat_result((*result[:6], 0, *result[7:]))

    monkeypatch.setattr(csvfile.os, "fstat", zero_size)
    assert refusal(tmp_path, "small.csv").endswith("is larger than 100 bytes")


def test_an_unclosed_quote_is_one_line_naming_the_line(tmp_path):
    (tmp_path / "q.csv").write_text('ratio,amplitude\n1,1\n2,"' + "9" * 140_000 + "\n")
    message = refusal(tmp_path, "q.csv")
    assert message.startswith(f"forcing.perc.file: {str(tmp_path / 'q.csv')!r} line 3: ")
    assert len(message) < 200 + len(str(tmp_path))
    assert "9999999999" not in message


def test_the_process_environment_is_never_printed(tmp_path):
    os.environ["HTE_SWEEP_SECRET_CHECK"] = "s3cr3t"
    try:
        message = refusal(tmp_path, "/proc/self/environ")
    finally:
        del os.environ["HTE_SWEEP_SECRET_CHECK"]
    assert "s3cr3t" not in message and "PATH=" not in message and len(message) < 200


def test_a_file_with_none_of_the_columns_is_not_quoted(tmp_path):
    (tmp_path / "pw.csv").write_text("root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1\n")
    message = refusal(tmp_path, "pw.csv")
    assert "bin/bash" not in message and "daemon" not in message
    assert message == (
        f"forcing.perc.file: {str(tmp_path / 'pw.csv')!r} line 1 is no header of the columns ratio or hz, amplitude "
        "and optionally phase"
    )


def test_an_unknown_column_is_quoted_briefly(tmp_path):
    (tmp_path / "u.csv").write_text("ratio,amplitude," + "z" * 500 + "\n1,1,1\n")
    message = refusal(tmp_path, "u.csv")
    assert "unknown column 'zzz" in message and "z" * 70 not in message
    assert len(message) < 200 + len(str(tmp_path))


def components(tmp_path, text: str, encoding="utf-8"):
    (tmp_path / "w.csv").write_text(text, encoding=encoding)
    return parse(forcing_config("w.csv"), name="f", base=tmp_path).grid.forcings[0].components


def test_a_header_as_excel_writes_it_is_accepted(tmp_path):
    """A UTF-8 byte order mark, capitalised names and CRLF line ends."""
    plain = components(tmp_path, "ratio,amplitude,phase\n1,1,0\n2,0.5,90\n")
    assert components(tmp_path, "Ratio,Amplitude,Phase\r\n1,1,0\r\n2,0.5,90\r\n", encoding="utf-8-sig") == plain
    assert components(tmp_path, "\ufeffHZ , AMPLITUDE\n40,1\n")[0].hz == 40.0


@pytest.mark.parametrize("cell", ["1_0", "\u0661", "0x10", "1,5"])  # \u0661: ARABIC-INDIC DIGIT ONE
def test_a_cell_is_a_plain_decimal_number(cell, tmp_path):
    """float() takes ``1_0`` (10) and other digits than ASCII ones; a CSV cell may not."""
    (tmp_path / "c.csv").write_text(f'ratio,amplitude\n1,"{cell}"\n')
    message = refusal(tmp_path, "c.csv")
    assert (
        message
        == f"forcing.perc.file: {str(tmp_path / 'c.csv')!r} line 2, column amplitude: expected a number, got {cell!r}"
    )


def test_numbers_in_every_plain_form_are_read(tmp_path):
    found = components(tmp_path, "ratio,amplitude,phase\n1e0, 0.5 ,-90\n+2.,.5E1,1E-1\n")
    assert [(c.ratio, c.amplitude) for c in found] == [(1.0, 0.5), (2.0, 5.0)]


def test_a_forcing_file_changed_before_a_resume_is_named(tmp_path):
    (tmp_path / "w.csv").write_text("ratio,amplitude\n1,1\n")
    config = tmp_path / "f.yaml"
    config.write_text(forcing_config("w.csv") + f"output: {str(tmp_path / 'f.zarr')!r}\n")
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 0, result.output
    (tmp_path / "w.csv").write_text("ratio,amplitude\n1,1\n3,0.5\n")
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 2, result.output
    assert (
        "holds results of a different config (no key differs; the contents of the file 'w.csv' of "
        "forcing perc do); use --overwrite"
    ) in result.stderr
    assert load(config).grid.forcings[0].components[1].ratio == 3.0


# --- the number of a waveform's components ---------------------------------------------------------

TOO_MANY = MAX_COMPONENTS + 1
LIMIT = f"a waveform may have at most {MAX_COMPONENTS} (its kernels' compile time grows steeply with the count)"


def many(n: int) -> list[dict]:
    return [{"ratio": k + 1, "amplitude": 1.0 / (k + 1)} for k in range(n)]


def test_a_waveform_of_too_many_components_is_refused_before_its_kernel_is_compiled():
    """A kernel is written out per component: 300 components had not compiled after 120 s."""
    with within(20), pytest.raises(ValueError) as caught:
        hte_sweep.simulate(directions="z", duration=0.01, forcing={"w": {"components": many(300)}})
    assert str(caught.value) == f"forcing.w.components: 300 components; {LIMIT}"
    with pytest.raises(ValueError) as caught:
        parse(GRID + f"forcing: {{w: {{components: {many(TOO_MANY)}}}}}\n", name="f")
    assert str(caught.value) == f"forcing.w.components: {TOO_MANY} components; {LIMIT}"
    sweep = parse(GRID + f"forcing: {{w: {{components: {many(MAX_COMPONENTS)}}}}}\n", name="f")
    assert len(sweep.grid.forcings[0].components) == MAX_COMPONENTS


def test_a_forcing_file_of_too_many_components_is_refused_before_its_rows_are_read(tmp_path):
    """1 MB of CSV holds 250,000 components; the count is refused before a cell is read, the file named."""
    header = "ratio,amplitude\n"
    n = (MAX_FILE_BYTES - len(header)) // 4
    (tmp_path / "w.csv").write_text(header + "1,x\n" + "1,1\n" * (n - 1))  # the cell x is never read
    assert (tmp_path / "w.csv").stat().st_size == MAX_FILE_BYTES
    shown = repr(str(tmp_path / "w.csv"))
    assert refusal(tmp_path, "w.csv") == f"forcing.perc.file: {shown} has {n:,} components; {LIMIT}"
    (tmp_path / "w.csv").write_text("ratio,amplitude\n" + "".join(f"{k + 1},1\n" for k in range(MAX_COMPONENTS)))
    assert len(components(tmp_path, (tmp_path / "w.csv").read_text())) == MAX_COMPONENTS


def test_run_refuses_too_many_components_in_one_line_and_creates_nothing(tmp_path):
    (tmp_path / "w.csv").write_text("ratio,amplitude\n" + "".join(f"{k + 1},1\n" for k in range(TOO_MANY)))
    config = tmp_path / "f.yaml"
    config.write_text(forcing_config("w.csv") + f"output: {str(tmp_path / 'f.zarr')!r}\n")
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 2, result.output
    shown = repr(str(tmp_path / "w.csv"))
    assert result.stderr == f"error: forcing.perc.file: {shown} has {TOO_MANY} components; {LIMIT}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.yaml", "w.csv"]


def test_a_forcing_kind_of_another_package_is_held_to_the_limit_too():
    with pytest.raises(ValueError) as caught:
        Sinusoids("square", tuple(Component(ratio=2.0 * k + 1) for k in range(TOO_MANY)))
    assert str(caught.value) == f"forcing.square: {TOO_MANY} components; {LIMIT}"


# --- the size of a trace ---------------------------------------------------------------------------

# Model 2 in z at 30 Hz: rk4's automatic step is 0.00026 s; a sample holds 29 numbers of 3 points.
LONG = dict(frequency=30.0, duration=3000.0, every=1)
TOO_LONG = (
    "every: 3000 s sampled every 1 step of 0.00026 s gives 11,520,001 samples of 29 numbers, 2.49 GiB; "
    "a trace holds at most 1 GiB: use a larger every (at least 3) or a duration of at most 1200 s"
)


def test_a_trace_too_large_for_memory_is_refused_before_it_is_computed():
    """At every step, 3000 s are 11.5 million samples: hours of stepping into gigabytes of samples."""
    import tracemalloc

    tracemalloc.start()
    try:
        with within(10), pytest.raises(ValueError) as caught:
            hte_sweep.trace(MODEL2, "z", **LONG)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert str(caught.value) == TOO_LONG
    assert peak < 100e6  # the imports and the study; the samples would take gigabytes


def test_the_trace_command_refuses_it_in_one_line_and_creates_nothing(tmp_path):
    config = tmp_path / "long.yaml"
    config.write_text(
        f"models: [{MODEL2}]\ndirections: [z]\nfrequency: 30\namplitude: 200\ntool_mass: 5\nduration: 3000\n"
    )
    out = tmp_path / "out"
    with within(20):
        result = CliRunner().invoke(
            main, ["trace", str(config), "--case", "direction=z", "--out", str(out), "--every", "1"]
        )
    assert result.exit_code == 2, result.output
    assert (
        result.stderr
        == "error: " + TOO_LONG.replace("every:", "--every:").replace("larger every", "larger --every") + "\n"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.yaml"]


def test_the_estimate_is_the_trace_and_its_advice_fits_the_limit(monkeypatch):
    """The sample count is the trace's, a partial last period included; the smallest every it
    advises is the smallest that fits."""
    from hte_sweep import tracing

    case = dict(frequency=30.0, duration=1.01)  # 30.3 periods: a last stage of shorter steps
    monkeypatch.setattr(tracing, "MAX_TRACE_BYTES", 50_000)
    with pytest.raises(ValueError) as caught:
        hte_sweep.trace(MODEL2, "z", **case, every=1)
    least = int(str(caught.value).split("(at least ")[1].split(")")[0])
    with pytest.raises(ValueError, match=f"every {least - 1} steps"):
        hte_sweep.trace(MODEL2, "z", **case, every=least - 1)
    tr = hte_sweep.trace(MODEL2, "z", **case, every=least)
    assert tr.nbytes - tr.kind.nbytes - tr.point.nbytes == tr.sizes["time"] * 29 * 8 <= 50_000


@pytest.mark.slow
def test_a_trace_takes_about_the_memory_of_its_numbers():
    """Samples kept as a list of small arrays took 7 times their numbers' bytes."""
    import tracemalloc

    hte_sweep.trace(MODEL2, "z", duration=0.1)  # compiled and loaded
    tracemalloc.start()
    try:
        tr = hte_sweep.trace(MODEL2, "z", duration=10.0, every=4)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert tr.sizes["time"] == 9601
    assert peak < 1.5 * tr.nbytes + 0.5e6


def test_the_figure_of_a_long_trace_draws_a_bounded_envelope():
    from hte_sweep.outputs.trace_figure import ENVELOPE_BINS, envelope

    t = np.arange(1_000_003.0)
    y = np.sin(t / 7.0) * (1 + t / 1e6)
    y[123_457] = 5.0
    shown_t, shown_y = envelope(t, y)
    assert len(shown_t) <= 3 * ENVELOPE_BINS + 4 and np.all(np.diff(shown_t) > 0)
    assert shown_y.max() == 5.0 and shown_y.min() == y.min() and shown_t[-1] == t[-1]
    assert len(envelope(t[:1000], y[:1000])[0]) == 1000


# --- the sensitivity sample count ---------------------------------------------------------------

EIGHTEEN = {f"{MODEL1}:{d}:{c}": [0.9, 1.1] for d in "xyz" for c in ("m1", "m2", "k1", "k2", "c1", "c2")}


def sensitivity_config(samples: int, frequency) -> str:
    import yaml

    return yaml.safe_dump(
        {
            "models": [MODEL1],
            "directions": ["x", "y", "z"],
            "frequency": frequency,
            "amplitude": 100.0,
            "tool_mass": 2.0,
            "duration": 1,
            "integrator": "harmonic",
            "sensitivity": {"parameters": EIGHTEEN, "samples": samples},
        }
    )


@pytest.mark.parametrize(
    "samples, frequency, message",
    [
        (
            2**22,
            [20.0],
            (
                "sensitivity.samples: N = 4194304 with 18 parameters gives N (2D + 2) = 159,383,552 "
                "samples; a sweep holds at most 100,000,000 cases"
            ),
        ),
        (
            2**20,
            [20.0, 40.0, 80.0],
            ("grid: 358,612,992 cases or more (39,845,888 samples x 9 grid points); a sweep holds at most 100,000,000"),
        ),
    ],
)
def test_a_sample_count_over_the_case_limit_is_refused_before_the_sample_is_drawn(samples, frequency, message):
    import tracemalloc

    tracemalloc.start()
    try:
        with pytest.raises(ValueError) as caught:
            parse(sensitivity_config(samples, frequency), name="s")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert str(caught.value) == message
    assert peak < 50e6  # the sample itself would take gigabytes


# --- names that become file names ------------------------------------------------------------------

UNSAFE = ["x/../../ESCAPED", "../up", ".hidden", "a\\b", "with space", "", "a" * 65]


def model_file(name: str) -> str:
    import yaml

    chain = {
        "points": [{"mass": 1.0}, {"mass": 0.1}],
        "elements": [{"between": ["ground", 1], "k": 1000, "c": 10}, {"between": [1, 2], "k": 5000, "c": 20}],
        "tool_point": 2,
        "force_point": 2,
    }
    return yaml.safe_dump({"models": {name: {"directions": {"x": chain}}}})


@pytest.mark.parametrize("name", UNSAFE)
def test_a_waveform_name_that_cannot_be_a_file_name_is_refused(name, tmp_path):
    with pytest.raises(ValueError) as caught:
        parse(GRID + f"forcing: {{{name!r}: {{sine: {{}}}}}}\n", name="f", base=tmp_path)
    message = str(caught.value)
    assert message.startswith("forcing: waveform name ") and "\n" not in message
    assert message.endswith(
        "a name holds 1 to 64 letters, digits, _, -, + or . and starts with a letter or digit (it names files)"
    )


@pytest.mark.parametrize("name", UNSAFE)
def test_a_model_name_that_cannot_be_a_file_name_is_refused(name, tmp_path):
    (tmp_path / "models.yaml").write_text(model_file(name))
    text = GRID.replace(f"models: [{MODEL1}]", f"models: [{name!r}]") + "model_files: [models.yaml]\n"
    with pytest.raises(ValueError) as caught:
        parse(text, name="f", base=tmp_path)
    message = str(caught.value)
    assert message.startswith("model_files: ") and ": models: model name " in message and "\n" not in message
    assert message.endswith(
        "a name holds 1 to 64 letters, digits, _, -, + or . and starts with a letter or digit (it names files)"
    )


@pytest.mark.parametrize("name", ["rotary", "my-model.v2", "Tool_1+damper", "9a"])
def test_names_of_letters_digits_and_punctuation_are_accepted(name, tmp_path):
    sweep = parse(GRID + f"forcing: {{{name!r}: {{sine: {{}}}}}}\n", name="f", base=tmp_path)
    assert [f.name for f in sweep.grid.forcings] == [name]
    (tmp_path / "models.yaml").write_text(model_file(name))
    text = GRID.replace(f"models: [{MODEL1}]", f"models: [{name!r}]") + "model_files: [models.yaml]\n"
    assert parse(text, name="f", base=tmp_path).grid.models == (name,)


def test_trace_of_a_waveform_named_as_a_path_writes_nothing_outside_out(tmp_path):
    config = tmp_path / "deep" / "er" / "f.yaml"
    config.parent.mkdir(parents=True)
    config.write_text(
        GRID.replace("duration: 1\nintegrator: harmonic\n", "duration: 0.05\n")
        + "forcing: {'x/../../ESCAPED': {sine: {}}}\n"
    )
    out = tmp_path / "deep" / "er" / "out"
    result = CliRunner().invoke(main, ["trace", str(config), "--case", "forcing=x/../../ESCAPED", "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith("error: forcing: waveform name 'x/../../ESCAPED'")
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["deep", "er", "f.yaml"]


def test_the_envelope_of_a_trace_has_no_long_gap_at_its_end():
    """Runs of equal length cover every sample: a remainder of many samples is no single run (14,001
    samples in 2,048 runs of 6 left 1,713 samples, the last second of an 8 s trace, to three points)."""
    from hte_sweep.outputs.trace_figure import envelope

    t = np.arange(14_001.0)
    shown_t, _ = envelope(t, np.sin(t / 3.0))
    assert np.diff(shown_t).max() <= 2 * -(-len(t) // 2048)
