"""``hte-sweep export``: the tidy CSV table (one row per case) and the NetCDF file."""

import csv

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

from hte_sweep.cli import main
from hte_sweep.outputs import export

from .analysis_stores import mark_not_computed, seed_dataset, write_store
from .conftest import MODEL1, MODEL2


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def dataset():
    ds = seed_dataset(directions=["x", "z"], frequency=[10.0, 30.0], amplitude=[100.0, 200.0])
    return mark_not_computed(ds, model=MODEL2, direction="z", frequency=10.0)


@pytest.fixture(scope="module")
def store(tmp_path_factory, dataset):
    return write_store(dataset, tmp_path_factory.mktemp("export") / "sweep.zarr")


def test_csv_has_one_row_per_case_and_every_value_of_the_store(store, dataset, tmp_path):
    out = tmp_path / "cases.csv"
    result = run("export", store, "--format", "csv", "--out", out)
    assert result.exit_code == 0, result.output
    assert result.stdout == f"wrote {out} (16 rows)\n"
    with open(out, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == dataset.status.size == 16
    assert list(rows[0])[:10] == [
        "model",
        "model_label",
        "direction",
        "forcing",
        "frequency_Hz",
        "amplitude_N",
        "tool_mass_kg",
        "energy_inertia_J",
        "energy_dissipation_J",
        "energy_elasticity_J",
    ]
    assert "energy_point_elasticity_3_J" in rows[0] and "weighted_acceleration_m_per_s2" in rows[0]
    assert "status" in rows[0] and "balance_residual" in rows[0]
    row = next(
        r
        for r in rows
        if (r["model"], r["direction"], r["frequency_Hz"], r["amplitude_N"]) == (MODEL2, "x", "30.0", "200.0")
    )
    assert row["model_label"] == "ISO 10068:2012 model 2"
    case = dataset.sel(model=MODEL2, direction="x", frequency=30.0, amplitude=200.0).squeeze()
    assert float(row["energy_elasticity_J"]) == case.energy.sel(kind="elasticity").item()  # every digit
    assert float(row["energy_point_dissipation_3_J"]) == case.energy_point.sel(kind="dissipation", point=3).item()
    assert float(row["input_energy_J"]) == case.input_energy.item() and row["status"] == "0"
    one = next(r for r in rows if r["model"] == MODEL1 and r["direction"] == "x")
    assert one["energy_point_inertia_3_J"] == ""  # model 1 has two points
    missing = next(r for r in rows if (r["model"], r["direction"], r["frequency_Hz"]) == (MODEL2, "z", "10.0"))
    assert missing["status"] == "-1" and missing["energy_inertia_J"] == ""


def test_csv_is_the_default_format(store, tmp_path):
    chosen, default = tmp_path / "chosen.csv", tmp_path / "default.csv"
    assert run("export", store, "--format", "csv", "--out", chosen).exit_code == 0
    result = run("export", store, "--out", default)
    assert result.exit_code == 0, result.output
    assert default.read_bytes() == chosen.read_bytes()


def test_csv_is_written_in_blocks_the_same(dataset, tmp_path, monkeypatch):
    whole = export.write_csv(dataset, tmp_path / "whole.csv").read_text()
    monkeypatch.setattr(export, "CELLS_PER_BLOCK", 50)
    assert len(export._blocks(dataset)) > 4
    assert export.write_csv(dataset, tmp_path / "blocks.csv").read_text() == whole


def test_netcdf_holds_the_dataset(store, dataset, tmp_path):
    result = run("export", store, "--format", "netcdf")
    default = store.removesuffix(".zarr") + ".nc"
    engine, _ = export.netcdf_engine()
    assert result.exit_code == 0, result.output
    assert result.stdout == f"wrote {default} (NetCDF, {engine} engine)\n"
    back = xr.open_dataset(default, engine=engine).load()
    assert back.attrs["Conventions"] == "CF-1.10"
    assert [str(m) for m in back.model.values] == [MODEL1, MODEL2]
    assert back.status.dtype == np.int8 and back.status.attrs["flag_values"].dtype == np.int8
    assert back.status.attrs["flag_meanings"] == "not_computed ok non_finite diverged no_steady_state"
    for name in dataset.data_vars:
        np.testing.assert_array_equal(back[name].values, dataset[name].values)


@pytest.mark.parametrize(
    "args, message",
    [
        (("--format", "xlsx"), "error: --format: unknown 'xlsx'; choose one of csv, parquet, netcdf"),
        (("--format", "csv", "--out", "/no/such/dir/x.csv"), "error: --out: /no/such/dir/x.csv: no such directory"),
    ],
)
def test_bad_options_give_one_line_and_exit_2(store, args, message):
    result = run("export", store, *args)
    assert result.exit_code == 2
    (line,) = result.stderr.splitlines()
    assert line.startswith(message)


def test_scale_dims_are_columns_and_netcdf_holds_the_sample_coordinates(tmp_path):
    import yaml

    from hte_sweep.results.compute import compute
    from hte_sweep.results.dataset import dataset_attrs, to_dataset
    from hte_sweep.study.config import load

    path = tmp_path / "study.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "models": [MODEL1, MODEL2],
                "directions": ["z"],
                "frequency": 30,
                "amplitude": 200,
                "tool_mass": 5,
                "duration": 300,
                "integrator": "harmonic",
                "parameters": {"c1": [1.0, 2.0]},
                "sensitivity": {"parameters": {"k1": [0.5, 2.0], f"{MODEL2}:c2": [0.8, 1.2]}, "samples": 16},
            },
            sort_keys=False,
        )
    )
    spec = load(path).study
    ds = to_dataset(spec.grid, compute(spec), dataset_attrs(spec.integrator.name, spec.duration, spec.grid))
    frame = export.tidy_frame(ds)
    assert len(frame) == ds.status.size == 2 * 2 * ds.sizes["sample"]
    assert list(frame.columns[7:11]) == ["scale_c1", "sample", "scale_k1", f"scale_{MODEL2}__c2"]
    row = frame[(frame.model == MODEL2) & (frame.scale_c1 == 2.0) & (frame["sample"] == 3)].iloc[0]
    case = ds.sel(model=MODEL2, scale_c1=2.0, sample=3).squeeze()
    assert row["scale_k1"] == ds.sample_scale.sel(sample=3, parameter="k1").item()
    assert row["energy_dissipation_J"] == case.energy.sel(kind="dissipation").item()
    out, _ = export.write_netcdf(ds, tmp_path / "study.nc")
    back = xr.open_dataset(out).load()
    assert [str(p) for p in back.parameter.values] == ["k1", f"{MODEL2}:c2"]
    np.testing.assert_array_equal(back.sample_scale.values, ds.sample_scale.values)
    np.testing.assert_array_equal(back.energy.values, ds.energy.values)


def test_the_table_holds_the_energy_input_and_dk_and_parquet_holds_the_csv(dataset, tmp_path, monkeypatch):
    frame = export.tidy_frame(dataset)
    kinds = frame[["energy_inertia_J", "energy_dissipation_J", "energy_elasticity_J"]].sum(axis=1)
    ok = frame.status == 0  # a case that failed or is not computed has none
    assert not ok.all() and frame.loc[~ok, "energy_input_J"].isna().all()
    np.testing.assert_allclose(frame.loc[ok, "energy_input_J"], kinds[ok], rtol=1e-15)
    upper = frame[frame.model == MODEL2].reset_index(drop=True)
    lower = frame[frame.model == MODEL1].reset_index(drop=True)
    np.testing.assert_allclose(upper["dk_input_percent"], 100 * upper["energy_input_J"] / lower["energy_input_J"])
    np.testing.assert_allclose(
        upper["dk_elasticity_percent"], 100 * upper["energy_elasticity_J"] / lower["energy_elasticity_J"]
    )
    np.testing.assert_allclose(lower.loc[lower.status == 0, "dk_inertia_percent"], 100.0, rtol=1e-15)
    monkeypatch.setattr(export, "CELLS_PER_BLOCK", 50)
    assert len(export._blocks(dataset)) > 4
    import pandas as pd

    back = pd.read_parquet(export.write_parquet(dataset, tmp_path / "t.parquet"))
    pd.testing.assert_frame_equal(back, frame)
    result = run("export", str(tmp_path / "missing.zarr"), "--format", "parquet")
    assert result.exit_code == 2
