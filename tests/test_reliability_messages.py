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
from .reliability import tree_digest

GRID = f"""\
models: [{MODEL1}]
directions: [x]
frequency: [20.0]
amplitude: [100.0]
tool_mass: [2.0]
duration: 1
"""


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
