"""The kinds of failure and how the command line reports them; the hints of error messages."""

import pytest
from click.testing import CliRunner

from hte_sweep import __version__
from hte_sweep.cli import main
from hte_sweep.errors import EnvironmentFailure, InputError, close_match, hint
from hte_sweep.sweep import runner

REPORT_LINE = f"hte-sweep {__version__}: this is a bug; please report it with the command and config that gave it"


@pytest.mark.parametrize(
    "given, choices, expected",
    [
        ("integrater", ["models", "integrator", "dt"], "integrator"),
        ("Z", ["x", "y", "z"], "z"),  # below difflib's cutoff, but only the case differs
        ("RK4", ["rk4", "newmark"], "rk4"),
        ("euler", ["rk4", "newmark", "exact", "harmonic"], None),
        (3, ["3", "4"], None),  # not a name: nothing to misspell
        (None, ["auto", "off"], None),
    ],
)
def test_close_match(given, choices, expected):
    assert close_match(given, choices) == expected


def test_hint_puts_the_listing_in_brackets_after_a_suggestion():
    assert (
        hint("workres", ("workers", "address"), "allowed: workers, address")
        == "; did you mean 'workers'? (allowed: workers, address)"
    )
    assert hint("nodes", ("workers", "address"), "allowed: workers, address") == "; allowed: workers, address"


def test_input_error_is_a_value_error_and_environment_failure_is_not():
    assert issubclass(InputError, ValueError)
    assert not issubclass(EnvironmentFailure, ValueError)


def test_bad_input_is_an_input_error(write_config):
    from hte_sweep.study.config import load

    with pytest.raises(InputError, match=r"^frequncy: unknown key; did you mean 'frequency'\?"):
        load(write_config(frequncy=30))
    with pytest.raises(InputError, match=r"^config: not valid YAML at line 1"):
        from hte_sweep.study.config import parse

        parse("a: b: c\n", name="bad")


def test_bad_config_is_one_line_and_exit_status_2(write_config):
    result = CliRunner().invoke(main, ["run", str(write_config(frequncy=30))])
    assert result.exit_code == 2
    assert result.stderr.startswith("error: frequncy: unknown key; did you mean 'frequency'?")
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr


def test_an_internal_value_error_is_a_bug_with_its_traceback(write_config, monkeypatch):
    def broken(*args, **kwargs):
        raise ValueError("batch sizes disagree")  # a plain ValueError from deep inside: not the user's fault

    monkeypatch.setattr(runner, "make_plan", broken)
    config = write_config()
    result = CliRunner().invoke(main, ["run", str(config)])
    assert result.exit_code == 1
    lines = result.stderr.splitlines()
    assert lines[0] == "Traceback (most recent call last):"
    assert "in broken" in result.stderr
    assert lines[-2] == "ValueError: batch sizes disagree"
    assert lines[-1] == REPORT_LINE
    assert not any(line.startswith("error: ") for line in lines)


def test_an_environment_failure_stays_one_line_and_exit_status_1(write_config, monkeypatch):
    def full(*args, **kwargs):
        raise EnvironmentFailure("output: cannot write batch 0: No space left on device")

    monkeypatch.setattr(runner, "make_plan", full)
    result = CliRunner().invoke(main, ["run", str(write_config())])
    assert result.exit_code == 1
    assert result.stderr == "error: output: cannot write batch 0: No space left on device\n"


def test_an_error_knows_its_key_and_each_front_end_words_it():
    from hte_sweep.cli.base import FLAGS
    from hte_sweep.errors import InputError, argument
    from hte_sweep.sweep.python_api import ARGUMENT_KEYS, ARGUMENTS

    exc = InputError(
        "out",
        f"'r.zarr' holds results of a different config; use {argument('overwrite')} to "
        f"replace it or {argument('out')} for another store",
    )
    assert (exc.key, str(exc)) == (
        "out",
        "out: 'r.zarr' holds results of a different config; use overwrite to replace it or out for another store",
    )
    assert exc.worded(FLAGS) == (
        "--out: 'r.zarr' holds results of a different config; use --overwrite to replace it or --out for another store"
    )
    assert exc.worded(ARGUMENT_KEYS, ARGUMENTS) == (
        "store: 'r.zarr' holds results of a different config; use "
        "overwrite=True to replace it or store= for another store"
    )
    assert InputError("format netcdf: no NetCDF writer").worded(FLAGS) == "--format netcdf: no NetCDF writer"
    # a study key is the config's key on the command line too
    assert InputError("duration: must be a positive number of seconds, got 0").worded(FLAGS).startswith("duration:")


def test_no_message_of_the_library_names_an_option_of_the_command_line():
    """The library names keys and arguments; the command line (hte_sweep/cli/) words them as its options."""
    import ast
    import re
    from pathlib import Path

    package = Path(__file__).resolve().parents[1] / "hte_sweep"
    found = []
    for path in package.rglob("*.py"):
        if path.parent.name == "cli":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) in ("InputError", "EnvironmentFailure"):
                for part in ast.walk(node):
                    if (
                        isinstance(part, ast.Constant)
                        and isinstance(part.value, str)
                        and re.search(r"(^|\s)--[a-z]", part.value)
                    ):
                        found.append(f"{path.relative_to(package)}:{node.lineno}")
    assert found == []


@pytest.mark.parametrize("command", [[], *([name] for name in sorted(main.commands))])
def test_every_command_takes_h_for_its_help(command):
    short, long = (CliRunner().invoke(main, [*command, flag]) for flag in ("-h", "--help"))
    assert short.exit_code == long.exit_code == 0, short.output
    assert short.stdout == long.stdout and short.stdout.startswith("Usage: ")


@pytest.mark.parametrize(
    "args, message",
    [
        (["run"], "error: Missing argument 'CONFIG'."),
        (["run", "c.yaml", "--bogus"], "error: No such option '--bogus'. Did you mean '--out'?"),
        (["nosuch"], "error: No such command 'nosuch'."),
        (["run", "c.yaml", "--out"], "error: Option '--out' requires an argument."),
    ],
)
def test_the_usage_errors_of_the_command_line_begin_as_every_other_error(args, message):
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2
    assert result.stdout == ""
    assert result.stderr.splitlines()[-1].startswith(message), result.stderr
    assert "Error:" not in result.stderr
