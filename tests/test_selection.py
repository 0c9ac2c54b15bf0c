"""One way to pick a case: ``--at KEY=VALUE ...`` in report, plot, trace and export, pairs after one
``--at`` or several, separated by spaces or commas."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from hte_sweep.cli import main

from .conftest import MODEL1, MODEL2

CONFIG = (
    f"models: [{MODEL1}, {MODEL2}]\ndirections: [x, z]\nfrequency: [20, 40]\namplitude: [100, 200]\n"
    "tool_mass: [2, 5]\nduration: 0.2\n"
)
FORMS = [
    ("--at", "frequency=40 amplitude=100 tool_mass=2"),
    pytest.param(("--at", "frequency=40,amplitude=100,tool_mass=2"), marks=pytest.mark.slow),
    pytest.param(("--at", "frequency=40", "--at", "amplitude=100", "--at", "tool_mass=2"), marks=pytest.mark.slow),
    pytest.param(("frequency=40", "amplitude=100", "tool_mass=2"), marks=pytest.mark.slow),  # after the store
]


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    directory = tmp_path_factory.mktemp("selection")
    (directory / "c.yaml").write_text(CONFIG)
    result = run("-q", "run", directory / "c.yaml", "--out", directory / "c.zarr")
    assert result.exit_code == 0, result.output
    return directory


@pytest.mark.parametrize("form", FORMS)
def test_every_command_takes_the_same_selection(store, form, tmp_path):
    point = {"frequency": 40.0, "amplitude": 100.0, "tool_mass": 2.0}
    report = run("report", store / "c.zarr", "--format", "json", *form)
    assert report.exit_code == 0, report.output
    assert json.loads(report.stdout)["grid_point"] == point
    plot = run("-q", "plot", store / "c.zarr", "--out", tmp_path / "figs", *form)
    assert plot.exit_code == 0, plot.output
    assert (tmp_path / "figs" / "dk_by_kind_f40Hz_m2kg.png").exists()
    export = run("-q", "export", store / "c.zarr", "--out", tmp_path / "t.csv", *form)
    assert export.exit_code == 0, export.output
    rows = (tmp_path / "t.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 2  # header, 2 models x 2 directions
    trace = run("-q", "trace", store / "c.yaml", "--out", tmp_path / "tr", *form, f"model={MODEL2}", "direction=z")
    assert trace.exit_code == 0, trace.output
    assert (tmp_path / "tr" / f"trace_{MODEL2}_z_sine_f40Hz_F100N_m2kg.zarr").exists()
