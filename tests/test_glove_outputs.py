"""A store with a glove dim through the analysis commands: report, plot and export pick a glove as a
grid point (``--at glove=NAME``) and show the store's values of that glove."""

import csv
import json

import pytest
from click.testing import CliRunner

from hte_sweep.cli import main

from .analysis_stores import seed_dataset, write_store
from .conftest import MODEL1, MODEL2

GLOVES = {"soft": {"stiffness": 5e4, "damping": 50.0}, "mid": {"stiffness": 2e5, "damping": 150.0, "mass": 0.02}}
KINDS3 = ["inertia", "dissipation", "elasticity"]


@pytest.fixture(scope="module")
def gloved():
    return seed_dataset(directions=["y", "z"], frequency=[16.0, 31.5], glove=GLOVES)


@pytest.fixture(scope="module")
def gloved_store(tmp_path_factory, gloved):
    return write_store(gloved, tmp_path_factory.mktemp("gloved") / "gloved.zarr")


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.mark.parametrize("glove", ["none", "soft", "mid"])
def test_report_at_a_glove_gives_that_gloves_energies_and_their_dk(gloved_store, gloved, glove):
    result = run("report", gloved_store, "--format", "json", "--at", f"frequency=31.5 glove={glove}")
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["grid_point"] == {"frequency": 31.5, "amplitude": 200.0, "tool_mass": 5.0, "glove": glove}
    energy = doc["energy"]["sine"]
    here = gloved.energy.sel(glove=glove, frequency=31.5).squeeze()
    for model in (MODEL1, MODEL2):
        for direction in "yz":
            for kind in KINDS3:
                assert energy[model][direction][kind] == here.sel(model=model, direction=direction, kind=kind).item()
    (pair,) = doc["dk"]
    for kind in KINDS3:
        expected = 100 * energy[MODEL2]["z"][kind] / energy[MODEL1]["z"][kind]
        assert pair["values"]["z"][kind] == pytest.approx(expected, rel=1e-13)


def test_the_gloves_give_different_energies(gloved):
    # Guards the test above: a report of the wrong glove would not pass it.
    at = gloved.energy.sel(frequency=31.5, model=MODEL2, direction="z", kind="elasticity").squeeze()
    values = [at.sel(glove=g).item() for g in ("none", "soft", "mid")]
    assert len({round(v, 6) for v in values}) == 3


def test_report_of_several_gloves_is_the_bare_hands_unless_one_is_chosen(gloved_store):
    result = run("report", gloved_store, "--at", "frequency=31.5", "--format", "json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["grid_point"]["glove"] == "none"
    notes = " ".join(json.loads(result.stdout)["notes"])
    assert "(30 Hz, 200 N, 5 kg; the bare hand): glove = none; choose another with --at" in notes


@pytest.mark.parametrize("name", ["hard", "1"])
def test_an_unknown_glove_gives_one_line_naming_the_gloves(gloved_store, name):
    result = run("report", gloved_store, "--at", f"frequency=31.5 glove={name}")
    assert result.exit_code != 0
    (line,) = result.output.strip().splitlines()
    assert f"glove={name}: no such glove" in line and "none, soft, mid" in line


@pytest.mark.slow
def test_plot_defaults_to_the_bare_hand_and_tags_files_by_glove(gloved_store, tmp_path):
    result = run("plot", gloved_store, "--out", tmp_path / "bare")
    assert result.exit_code == 0, result.output
    assert "glove = none" in result.output and "5 kg; the bare hand)" in result.output
    bare = sorted(p.name for p in (tmp_path / "bare").iterdir())
    assert bare and all("_glove-none" in name for name in bare)
    result = run("plot", gloved_store, "--at", "glove=soft", "--out", tmp_path / "soft")
    assert result.exit_code == 0, result.output
    soft = sorted(p.name for p in (tmp_path / "soft").iterdir())
    assert soft == [name.replace("glove-none", "glove-soft") for name in bare]


def test_export_has_a_glove_column_with_every_gloves_rows(gloved_store, gloved, tmp_path):
    out = tmp_path / "gloved.csv"
    result = run("export", gloved_store, "--format", "csv", "--out", out)
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == gloved.status.size
    for glove in ("none", "soft", "mid"):
        row = next(
            r
            for r in rows
            if r["glove"] == glove and r["model"] == MODEL2 and r["direction"] == "z" and float(r["frequency_Hz"]) == 16
        )
        expected = gloved.energy.sel(glove=glove, model=MODEL2, direction="z", frequency=16.0, kind="dissipation")
        assert float(row["energy_dissipation_J"]) == pytest.approx(expected.squeeze().item(), rel=1e-15)


def test_model1_x_with_a_glove_settles_at_an_offset_its_springs_see():
    # Model 1 x has k2 = 0: bare, point 2's offset is seen by no spring (K_22 = 0); with a glove
    # K_22 = k_g, so the steady state does not give the energies of the motion from rest.
    ds = seed_dataset(models="iso10068_2012_model1", directions="x", glove=GLOVES)
    assert ds.status.squeeze().to_series().to_dict() == {"none": 0, "soft": 3, "mid": 3}
