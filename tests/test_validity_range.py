"""Frequencies outside ISO 10068's 10-500 Hz range of validity: a warning, from simulate() and configs alike,
and one ``warning:`` line on the command line; never an error."""

import warnings

import pytest
from click.testing import CliRunner

import hte_sweep
from hte_sweep.cli import main
from hte_sweep.study.build import ValidityRangeWarning, validity_warning
from hte_sweep.study.config import parse

from .conftest import MODEL1, MODEL2


def test_the_category_is_public_and_a_user_warning():
    assert hte_sweep.ValidityRangeWarning is ValidityRangeWarning and "ValidityRangeWarning" in hte_sweep.__all__
    assert issubclass(ValidityRangeWarning, UserWarning)


def test_simulate_warns_and_still_computes():
    with pytest.warns(
        ValidityRangeWarning,
        match=r"^frequencies outside 10-500 Hz, ISO 10068:2012's range of "
        r"validity: frequency 5, 800 Hz\. The models \(" + MODEL1,
    ):
        ds = hte_sweep.simulate(models=MODEL1, directions="z", frequency=[5.0, 30.0, 800.0], integrator="harmonic")
    assert (ds.status == 0).all()


def test_a_config_warns_too_and_names_harmonics_above_the_range():
    text = (
        f"models: [{MODEL2}]\ndirections: [z]\nfrequency: [100, 300]\namplitude: 100\ntool_mass: 5\n"
        "duration: 1\nforcing:\n  rotary: {components: [{ratio: 1}, {ratio: 2, amplitude: 0.5}]}\n"
    )
    with pytest.warns(ValidityRangeWarning, match=r"forcing\.rotary components at 600 Hz\."):
        parse(text, name="w")


def test_inside_the_range_or_without_an_iso_model_there_is_no_warning(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hte_sweep.simulate(directions="z", frequency=[10.0, 500.0], integrator="harmonic")
    from hte_sweep.study.cases import Grid

    assert validity_warning(Grid(["my_model"], ["z"], [1.0, 5000.0], [1.0], [1.0])) is None


@pytest.mark.slow
def test_the_command_line_prints_one_warning_line_and_goes_on(write_config):
    config = write_config(frequency=[5.0, 20.0], duration=1.0)  # 5 periods of 5 Hz: no warning of a short run
    result = CliRunner().invoke(main, ["validate", str(config)])
    assert result.exit_code == 0, result.output
    (line,) = [line for line in result.stderr.splitlines() if line.startswith("warning:")]
    assert line == (
        f"warning: frequencies outside 10-500 Hz, ISO 10068:2012's range of validity: frequency 5 Hz. "
        f"The models ({MODEL1}, {MODEL2}) run there, but are not validated"
    )
    assert "ValidityRangeWarning" not in result.stderr and f"{config}: valid" in result.stdout
    # Again in the same process: the warning is not swallowed as a repeat.
    again = CliRunner().invoke(main, ["validate", str(config)])
    assert again.stderr.count("warning: ") == 1
