"""``hte_sweep.report``: the tables of ``hte-sweep report`` from Python, for a dataset in memory or a store."""

import json

import pytest
import xarray as xr
from click.testing import CliRunner

import hte_sweep
from hte_sweep.cli import main
from hte_sweep.errors import InputError

from .conftest import MODEL1, MODEL2


@pytest.fixture(scope="module")
def ds():
    return hte_sweep.simulate([MODEL1, MODEL2], ["x", "y", "z"], [30.0, 60.0], 200.0, 5.0, integrator="harmonic")


def test_the_json_report_holds_the_energies_of_the_grid_point(ds):
    doc = json.loads(hte_sweep.report(ds, "json", frequency=60))
    assert doc["grid_point"]["frequency"] == 60.0
    text = hte_sweep.report(ds, "text", frequency=60)
    inertia = float(ds.energy.sel(model=MODEL1, direction="z", frequency=60.0, kind="inertia").squeeze())
    line = next(x for x in text.splitlines() if x.startswith(f"{MODEL1}") and " z " in f" {x} ")
    assert f"{inertia:.2f}" in line


@pytest.mark.slow
def test_the_html_report_is_one_page(ds):
    page = hte_sweep.report(ds, "html", frequency=30)
    assert page.lstrip().lower().startswith("<!doctype html") and "</html>" in page


def test_a_store_reports_as_the_command_does(ds, tmp_path):
    store = tmp_path / "r.zarr"
    ds.to_zarr(store)
    cli = CliRunner().invoke(main, ["report", str(store), "--at", "frequency=30", "--format", "markdown"])
    assert cli.exit_code == 0, cli.output
    assert hte_sweep.report(xr.open_zarr(store), "markdown", frequency=30) == cli.stdout


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(format="docx"), "format: unknown 'docx'"),
        (dict(frequency=45.0), "frequency"),
    ],
)
def test_bad_arguments_are_named(ds, kwargs, message):
    with pytest.raises(InputError, match=message):
        hte_sweep.report(ds, **kwargs)
