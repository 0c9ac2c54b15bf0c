"""Values that hint at a unit mistake (a tool mass in grams, a duration in milliseconds): a warning naming the
key, from simulate(), trace() and configs alike, and one ``warning:`` line on the command line; never an error."""

import warnings

import pytest
from click.testing import CliRunner

import hte_sweep
from hte_sweep.cli import main
from hte_sweep.study.build import PlausibilityWarning

from .conftest import MODEL1

HEAVY = (
    r"^tool_mass: 5000 kg is above 50 kg, more than a hand-held tool weighs; a mass in grams is 1000 times too large$"
)
SHORT = r"^duration: 0\.02 s is under 3 periods of the lowest frequency, 30 Hz \(0\.1 s\)"


def test_the_category_is_public_and_a_user_warning():
    assert hte_sweep.PlausibilityWarning is PlausibilityWarning and "PlausibilityWarning" in hte_sweep.__all__
    assert issubclass(PlausibilityWarning, UserWarning)


def test_a_tool_mass_in_grams_warns_and_still_computes():
    with pytest.warns(PlausibilityWarning, match=HEAVY):
        ds = hte_sweep.simulate(MODEL1, "z", 30.0, 100.0, [5.0, 5000.0], duration=1.0, integrator="harmonic")
    assert (ds.status == 0).all()


def test_a_duration_in_milliseconds_warns_in_simulate_and_trace():
    with pytest.warns(PlausibilityWarning, match=SHORT):
        hte_sweep.simulate(MODEL1, "z", 30.0, 100.0, 5.0, duration=0.02)
    with pytest.warns(PlausibilityWarning, match=SHORT):
        hte_sweep.trace(MODEL1, "z", frequency=30.0, amplitude=100.0, tool_mass=5.0, duration=0.02)


def test_ordinary_values_give_no_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hte_sweep.simulate(MODEL1, "z", [10.0, 30.0], 100.0, [0.5, 50.0], duration=0.3, integrator="harmonic")


def test_the_command_line_prints_one_warning_line_and_goes_on(write_config):
    config = write_config(tool_mass=[2.0, 5000.0])
    result = CliRunner().invoke(main, ["validate", str(config)])
    assert result.exit_code == 0, result.output
    (line,) = [line for line in result.stderr.splitlines() if line.startswith("warning:")]
    assert line.startswith("warning: tool_mass: 5000 kg is above 50 kg")
    assert "PlausibilityWarning" not in result.stderr and f"{config}: valid" in result.stdout
