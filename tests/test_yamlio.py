"""Config and model files as read: YAML 1.2 scalars, and bounded reading whatever a file holds
(size, kind of file, encoding, nesting, aliases), each refused in one line that names the file."""

import os
import threading
import time

import pytest
from click.testing import CliRunner

from hte_sweep.cli import main
from hte_sweep.study import yamlio
from hte_sweep.study.config import load, parse

from .conftest import MODEL1

BASE = f"models: [{MODEL1}]\ndirections: [z]\nfrequency: 30\namplitude: 200\nduration: 1\n"


def cli_error(*args) -> str:
    """stderr of ``hte-sweep ARGS``, which must fail with one line and exit status 2."""
    result = CliRunner().invoke(main, [str(a) for a in args])
    assert result.exit_code == 2, result.output
    assert isinstance(result.exception, SystemExit)
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("error: "), result.stderr
    return result.stderr


# --- YAML 1.2, not 1.1 ---------------------------------------------------------------


@pytest.mark.parametrize(
    "text, value",
    [
        ("030", 30.0),  # YAML 1.1: octal 24
        ("0o30", 24.0),  # YAML 1.2's octal
        ("0x1e", 30.0),
        ("1e1", 10.0),  # YAML 1.1: a string
        ("+7.", 7.0),
        (".5", 0.5),
    ],
)
def test_numbers_are_yaml_1_2(text, value):
    assert parse(BASE + f"tool_mass: {text}\n", name="p").grid.tool_mass.tolist() == [value]


@pytest.mark.parametrize("text", ["1:30", "1_000", "0b11", "2024-01-01"])
def test_yaml_1_1_numbers_are_strings(text):
    # YAML 1.1 reads 1:30 as 90 (sexagesimal), 1_000 as 1000, 0b11 as 3 and 2024-01-01 as a date.
    with pytest.raises(ValueError, match=rf"^tool_mass: expected a number, got '{text}'$"):
        parse(BASE + f"tool_mass: {text}\n", name="p")


def test_yaml_1_1_booleans_are_strings():
    assert parse(BASE + "tool_mass: 5\ncheck_stability: false\n", name="p").config.check_stability is False
    with pytest.raises(ValueError, match=r"^check_stability: expected true or false, got 'no'$"):
        parse(BASE + "tool_mass: 5\ncheck_stability: no\n", name="p")


def test_a_range_of_one_value_needs_equal_limits():
    assert parse(BASE + "tool_mass: {start: 5, stop: 5, num: 1}\n", name="p").grid.tool_mass.tolist() == [5.0]
    with pytest.raises(
        ValueError,
        match=r"^tool_mass.num: 1 value from start 10 to stop 20 would be start "
        r"alone; give num of at least 2, or a single number$",
    ):
        parse(BASE + "tool_mass: {start: 10, stop: 20, num: 1}\n", name="p")


# --- bounded reading -------------------------------------------------------------------


def billion_laughs(levels=9) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def test_aliases_that_expand_without_bound_are_refused_at_once(tmp_path):
    config = tmp_path / "bomb.yaml"
    config.write_text(BASE + "tool_mass: 5\n" + billion_laughs())
    assert len(config.read_bytes()) < 1000
    started = time.monotonic()
    assert cli_error("validate", config).startswith(
        "error: config: aliases expand to more than 100,000 values (at line "
    )
    assert time.monotonic() - started < 5


def test_aliases_within_bounds_are_read():
    data = yamlio.load("x: &chain {points: [1, 2]}\ny: *chain\nz: {<<: *chain, tool_point: 2}\n", "config")
    assert data == {"x": {"points": [1, 2]}, "y": {"points": [1, 2]}, "z": {"points": [1, 2], "tool_point": 2}}


def test_a_recursive_alias_is_refused():
    with pytest.raises(ValueError, match=r"^config: alias \*a at line 1 refers to a node that holds it"):
        yamlio.load("a: &a [1, *a]\n", "config")


@pytest.mark.parametrize("deep", ["[" * 1000 + "]" * 1000, "".join(f"{' ' * k}k{k}:\n" for k in range(1000))])
def test_deep_nesting_is_refused_without_a_recursion_error(tmp_path, deep):
    config = tmp_path / "deep.yaml"
    config.write_text(BASE + "tool_mass: 5\nextra:\n  " + deep.replace("\n", "\n  ") + "\n")
    assert cli_error("validate", config).startswith("error: config: nested deeper than 64 levels (at line ")


def test_a_file_larger_than_the_cap_is_refused_without_reading_it_whole(tmp_path):
    config = tmp_path / "huge.yaml"
    config.write_text(BASE + "tool_mass: [" + ", ".join(["5"] * 400_000) + "]\n")
    assert cli_error("validate", config) == (
        f"error: config: '{config}' is larger than 1,000,000 bytes, the most a config or model file may hold\n"
    )


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_a_device_is_refused():
    assert cli_error("validate", "/dev/zero") == "error: config: cannot read '/dev/zero': not a regular file\n"


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "models.yaml"
    os.mkfifo(fifo)
    config = tmp_path / "study.yaml"
    config.write_text(BASE.replace(MODEL1, "mine") + "tool_mass: 5\nmodel_files: [models.yaml]\n")
    outcome = []
    reader = threading.Thread(
        target=lambda: outcome.append(CliRunner().invoke(main, ["validate", str(config)])), daemon=True
    )
    reader.start()
    reader.join(20)
    if reader.is_alive():  # unblock the reader before failing
        with open(fifo, "w"):
            pass
        pytest.fail("reading a FIFO as a model file waited for a writer")
    (result,) = outcome
    assert result.exit_code == 2
    assert result.stderr == f"error: model_files: cannot read '{fifo}': not a regular file\n"


def test_a_directory_as_the_config_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"^config: cannot read '.*': a directory$"):
        yamlio.read_file(tmp_path, "config")


def test_a_file_not_in_utf8_names_the_file_and_the_encoding(tmp_path):
    config = tmp_path / "latin1.yaml"
    config.write_bytes((BASE + "tool_mass: 5\n# Gewicht in kg f\u00fcr das Werkzeug\n").encode("latin-1"))
    assert cli_error("validate", config) == (
        f"error: config: '{config}' is not UTF-8 text (byte 0xfc at line 7); save it as UTF-8\n"
    )
    models = tmp_path / "models.yaml"
    models.write_bytes(b"models: {caf\xe9: {}}\n")
    config.write_text(BASE.replace(MODEL1, "mine") + "tool_mass: 5\nmodel_files: [models.yaml]\n")
    assert cli_error("validate", config) == (
        f"error: model_files: '{models}' is not UTF-8 text (byte 0xe9 at line 1); save it as UTF-8\n"
    )


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    config = tmp_path / "bom.yaml"
    config.write_bytes(b"\xef\xbb\xbf" + (BASE + "tool_mass: 5\n").encode())
    assert load(config).grid.tool_mass.tolist() == [5.0]


def test_messages_never_quote_a_whole_value():
    long_word = "w" * 100_000
    for text in (
        BASE + f"tool_mass: {long_word}\n",
        BASE + f"tool_mass: 5\ndt: {long_word}\n",
        BASE + f"tool_mass: 5\n{long_word}: 1\n",
        BASE.replace(MODEL1, long_word) + "tool_mass: 5\n",
    ):
        with pytest.raises(ValueError) as exc:
            parse(text, name="p")
        assert len(str(exc.value)) < 300 and "\n" not in str(exc.value), str(exc.value)[:300]


# --- why a file is not YAML ----------------------------------------------------------


@pytest.mark.parametrize(
    "text, expected",
    [
        ("a: 1\nb: c: d\n", "config: not valid YAML at line 2: mapping values are not allowed here"),
        (
            "a: [1, 2\n",
            "config: not valid YAML at line 2: expected ',' or ']', but got '<stream end>' "
            "(in the flow sequence from line 1)",
        ),
        (
            "a: 1\nb: 'text\n",
            "config: not valid YAML at line 3: found unexpected end of stream (in the quoted scalar from line 2)",
        ),
        (
            "a:\n\t- 1\n",
            "config: not valid YAML at line 2: found character '\\t' that cannot start any token "
            "(indent with spaces; YAML does not allow tabs there)",
        ),
        ("a: *nowhere\n", "config: not valid YAML at line 1: found undefined alias 'nowhere'"),
    ],
)
def test_a_yaml_syntax_error_says_where_and_why(text, expected):
    with pytest.raises(ValueError) as exc:
        yamlio.load(text, "config")
    assert str(exc.value) == expected


def test_the_reason_stays_short_and_on_one_line():
    with pytest.raises(ValueError) as exc:
        yamlio.load("a: !!" + "x" * 5000 + " 1\n", "config")
    message = str(exc.value)
    assert message.startswith("config: not valid YAML at line 1: could not determine a constructor for the tag")
    assert "\n" not in message and len(message) < 200


@pytest.mark.slow
def test_the_command_line_gives_the_reason(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(BASE + "tool_mass: 5: 6\n")
    assert cli_error("run", path) == "error: config: not valid YAML at line 6: mapping values are not allowed here\n"
