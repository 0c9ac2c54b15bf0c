import csv
import io
import json
import subprocess
import sys

import pytest
from click.testing import CliRunner

from hte_sweep.cli import main

from .analysis_stores import mark_not_computed, seed_dataset, write_store
from .conftest import MODEL1, MODEL2

KINDS3 = ["inertia", "dissipation", "elasticity"]


@pytest.fixture(scope="module")
def seed():
    return seed_dataset()


@pytest.fixture(scope="module")
def seed_store(tmp_path_factory, seed):
    return write_store(seed, tmp_path_factory.mktemp("seed") / "seed.zarr")


@pytest.fixture(scope="module")
def sweep_store(tmp_path_factory):
    ds = seed_dataset(frequency=[10.0, 31.6227766], amplitude=[100.0, 200.0])
    return write_store(ds, tmp_path_factory.mktemp("sweep") / "sweep.zarr")


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def store_energy(ds, model, direction, kind):
    return ds.energy.sel(model=model, direction=direction, kind=kind).squeeze().item()


def test_json_energies_are_the_store_values_and_dk_their_ratio(seed_store, seed):
    result = run("report", seed_store, "--format", "json")
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["grid_point"] == {"frequency": 30.0, "amplitude": 200.0, "tool_mass": 5.0}
    assert doc["units"]["energy"] == "J" and doc["units"]["dk"] == "%" and doc["notes"] == []
    assert doc["forcing"] == ["sine"]
    energy = doc["energy"]["sine"]
    for model in (MODEL1, MODEL2):
        for direction in "xyz":
            row = energy[model][direction]
            for kind in KINDS3:
                assert row[kind] == store_energy(seed, model, direction, kind)
            assert row["all"] == pytest.approx(sum(row[k] for k in KINDS3), rel=1e-14)
        for kind in KINDS3 + ["all"]:
            assert energy[model]["total"][kind] == pytest.approx(sum(energy[model][d][kind] for d in "xyz"), rel=1e-14)
    (pair,) = doc["dk"]
    assert (pair["forcing"], pair["numerator"], pair["denominator"]) == ("sine", MODEL2, MODEL1)
    for direction in ["x", "y", "z", "total"]:
        for kind in KINDS3 + ["all"]:
            expected = 100 * energy[MODEL2][direction][kind] / energy[MODEL1][direction][kind]
            assert pair["values"][direction][kind] == pytest.approx(expected, rel=1e-13)
    total = 100 * energy[MODEL2]["total"]["all"] / energy[MODEL1]["total"]["all"]
    assert pair["values"]["total"]["all"] == pytest.approx(total, rel=1e-13)


def table_rows(text, first_cells):
    """Rows of a text table whose first cell is one of ``first_cells``, split on spaces (the article's
    tables, before the vibration measures)."""
    text = text.split("\nVibration measures")[0]
    return [line.split() for line in text.splitlines() if line.split()[:1] and line.split()[0] in first_cells]


def test_text_tables_show_the_store_values(seed_store, seed):
    result = run("report", seed_store)
    assert result.exit_code == 0, result.output
    text = result.stdout
    assert "Grid point: frequency = 30 Hz, amplitude = 200 N, tool_mass = 5 kg" in text
    assert "inertia [J]  dissipation [J]  elasticity [J]  sum of kinds [J]" in text
    # The sum of the three kinds is named so that nobody takes it for input_energy, the integral of |F v|.
    assert (
        "sum of kinds = inertia + dissipation + elasticity, the energy input (kind 'all'; not the variable "
        "input_energy, the integral of |F v| dt)"
    ) in text
    assert f"D_K = E({MODEL2}) / E({MODEL1}) * 100 [%]" in text
    energy_rows = table_rows(text, {MODEL1, MODEL2})
    assert len(energy_rows) == 8
    totals = {}
    for model, direction, *values in energy_rows:
        values = [float(v) for v in values]
        if direction == "total":
            totals[model] = values[3]
            continue
        for kind, value in zip(KINDS3, values):
            assert value == pytest.approx(store_energy(seed, model, direction, kind), abs=0.006)
        assert values[3] == pytest.approx(sum(values[:3]), abs=0.02)
    dk_rows = {row[0]: [float(v) for v in row[1:]] for row in table_rows(text, {"x", "y", "z", "total"})}
    for direction in "xyz":
        for kind, value in zip(KINDS3, dk_rows[direction]):
            expected = 100 * store_energy(seed, MODEL2, direction, kind) / store_energy(seed, MODEL1, direction, kind)
            assert value == pytest.approx(expected, abs=0.006)
    assert dk_rows["total"][3] == pytest.approx(100 * totals[MODEL2] / totals[MODEL1], abs=0.006)


def test_csv_is_tidy_and_markdown_has_both_tables(seed_store, seed):
    result = run("report", seed_store, "--format", "csv")
    assert result.exit_code == 0, result.output
    rows = [r for r in csv.DictReader(io.StringIO(result.stdout)) if r["table"] in ("energy", "dk")]
    assert len(rows) == 2 * 4 * 4 + 4 * 4
    energy = {(r["model"], r["direction"], r["kind"]): float(r["value"]) for r in rows if r["table"] == "energy"}
    assert energy[(MODEL1, "z", "elasticity")] == store_energy(seed, MODEL1, "z", "elasticity")
    dk_total = next(r for r in rows if r["table"] == "dk" and r["direction"] == "total" and r["kind"] == "all")
    assert (dk_total["model"], dk_total["denominator"], dk_total["units"]) == (MODEL2, MODEL1, "%")
    assert float(dk_total["value"]) == pytest.approx(
        100 * energy[(MODEL2, "total", "all")] / energy[(MODEL1, "total", "all")], rel=1e-13
    )
    markdown = run("report", seed_store, "--format", "markdown").stdout
    assert "### Table 1. Energy [J]" in markdown and "### Table 2. D_K" in markdown
    assert "| direction | inertia [%] | dissipation [%] | elasticity [%] | sum of kinds [%] |" in markdown


def test_at_picks_the_nearest_grid_point(sweep_store):
    result = run("report", sweep_store, "--at", "frequency=31.6", "amplitude=100", "--format", "json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["grid_point"] == {"frequency": 31.6227766, "amplitude": 100.0, "tool_mass": 5.0}
    repeated = run("report", sweep_store, "--at", "frequency=31.6", "--at", "amplitude=100", "--format", "json")
    assert json.loads(repeated.stdout)["grid_point"]["amplitude"] == 100.0


def test_a_point_left_open_is_the_one_nearest_the_articles_as_plot_picks_it(sweep_store):
    result = run("report", sweep_store, "--format", "json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["grid_point"] == {"frequency": 31.6227766, "amplitude": 200.0, "tool_mass": 5.0}
    notes = " ".join(json.loads(result.stdout)["notes"])
    assert "tables at the grid point nearest the article's (30 Hz, 200 N, 5 kg): frequency = 31.6228 Hz, " in notes


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ("--at", "frequency=20", "amplitude=100"),
            "error: --at: frequency=20: no such grid value (within 0.5 %); available: 10, 31.6228 Hz",
        ),
        (
            ("--at", "freq=10"),
            "error: --at: unknown key 'freq'; did you mean 'frequency'? "
            "(use frequency, amplitude, tool_mass, glove, realisation or a scale dim (scale_<key>))",
        ),
        (("--at", "frequency=ten"), "error: --at: frequency: expected a number, got 'ten'"),
        (("--at", "frequency=nan", "amplitude=100"), "error: --at: frequency: expected a finite number, got 'nan'"),
        (("--at", "frequency=10", "amplitude=inf"), "error: --at: amplitude: expected a finite number, got 'inf'"),
        (("--at", "frequency=-Infinity"), "error: --at: frequency: expected a finite number, got '-Infinity'"),
        (("--at", "frequency"), "error: --at: expected KEY=VALUE, got 'frequency'"),
        (("--at", "frequency=10", "frequency=10"), "error: --at: frequency given twice"),
        (("--format", "xml"), "error: --format: unknown 'xml'; choose one of text, markdown, csv, json, html"),
    ],
)
def test_bad_options_give_one_line_and_exit_2(sweep_store, args, message):
    result = run("report", sweep_store, *args)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [message]


def test_incomplete_store_lists_missing_cases_and_reports_the_rest(tmp_path, seed):
    store = write_store(mark_not_computed(seed, model=MODEL2, direction="z"), tmp_path / "part.zarr")
    result = run("report", store)
    assert result.exit_code == 0, result.output
    assert (
        f"Note: 1 of 6 cases not computed yet (status -1; an interrupted run?): {MODEL2} z"
        in result.stdout.splitlines()
    )
    rows = {(r[0], r[1]): r[2:] for r in table_rows(result.stdout, {MODEL1, MODEL2})}
    assert rows[(MODEL2, "z")] == ["n/a"] * 4 and rows[(MODEL2, "total")] == ["n/a"] * 4
    assert float(rows[(MODEL2, "x")][0]) == pytest.approx(store_energy(seed, MODEL2, "x", "inertia"), abs=0.006)
    doc = json.loads(run("report", store, "--format", "json").stdout)
    assert doc["dk"][0]["values"]["z"]["inertia"] is None and doc["dk"][0]["values"]["x"]["inertia"] > 0
    assert len(doc["notes"]) == 1
    csv_run = run("report", store, "--format", "csv")
    assert csv_run.stderr.startswith("note: 1 of 6 cases not computed yet")


def test_single_model_store_reports_energies_only(tmp_path):
    store = write_store(seed_dataset(models=MODEL1), tmp_path / "one.zarr")
    result = run("report", store)
    assert result.exit_code == 0, result.output
    assert "Note: D_K needs two models; the store has one" in result.stdout
    assert "Table 2" not in result.stdout and len(table_rows(result.stdout, {MODEL1})) == 4


def test_a_store_path_with_a_nul_byte_gives_one_line_and_exit_2():
    result = run("report", "results/a\0b.zarr")
    assert result.exit_code == 2
    assert result.stderr == "error: STORE: 'results/a\\x00b.zarr' holds a NUL byte, which no file name may hold\n"


def test_not_a_store_gives_one_line_and_exit_2(tmp_path):
    (tmp_path / "plain.txt").write_text("not a store")
    for path, reason in [
        (tmp_path / "absent.zarr", "no such file or directory"),
        (tmp_path / "plain.txt", "not a zarr store"),
        (tmp_path, "not a zarr store"),
    ]:
        result = run("report", path)
        assert result.exit_code == 2
        (line,) = result.stderr.splitlines()
        assert line.startswith(f"error: STORE: {path}: {reason}")


def test_command_line_prints_one_line_without_traceback(tmp_path):
    command = [sys.executable, "-c", "from hte_sweep.cli import main; main()"]
    proc = subprocess.run(command + ["report", str(tmp_path / "absent.zarr")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr == f"error: STORE: {tmp_path / 'absent.zarr'}: no such file or directory\n"
    assert proc.stdout == ""
