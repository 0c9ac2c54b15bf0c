"""The zarr store of a sweep: layout, regions, completion flags, schema as read by xarray."""

import json
import re
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import zarr
from click.testing import CliRunner
from zarr.storage import LocalStore

from hte_sweep.sweep import store
from hte_sweep.cases import GRID_DIMS
from hte_sweep.cli import main
from hte_sweep.config import load, parse
from hte_sweep.variables import KINDS, STATUS_NOT_COMPUTED, STATUS_OK, VARIABLES
from hte_sweep.sweep.runner import make_plan, store_attrs

from .conftest import TINY_SWEEP


def laid_out(config):
    sweep = load(config)
    plan = make_plan(sweep, amplitude_scaling=True)
    store.layout(sweep.output, sweep.grid, sweep.n_point, store_attrs(sweep, True), plan.chunks,
                 len(plan.batches))
    return sweep, plan


def test_layout_reads_as_not_computed_with_batch_aligned_chunks(write_config):
    sweep, plan = laid_out(write_config(batch_size=4))
    ds = xr.open_zarr(sweep.output)
    assert json.loads((sweep.output / "zarr.json").read_text())["zarr_format"] == 3
    assert bool((ds.status == STATUS_NOT_COMPUTED).all())
    for name, var in VARIABLES.items():
        extra, dtype = var.dims, var.dtype
        assert ds[name].dims == GRID_DIMS + extra and ds[name].dtype == dtype
        assert ds[name].attrs["units"] == var.units
        chunks = tuple(plan.chunks[d] for d in GRID_DIMS) + ds[name].shape[len(GRID_DIMS):]
        assert ds[name].encoding["chunks"] == chunks
        if dtype == np.float64:
            assert bool(ds[name].isnull().all())
    flags = zarr.open_array(sweep.output / "sweep" / "batch_done", mode="r")
    assert flags.shape == (len(plan.batches),) and flags.chunks == (1,) and not flags[:].any()
    assert not list(sweep.output.parent.glob(".*partial"))


def test_a_written_batch_fills_its_region_and_its_flag_only(write_config):
    sweep, plan = laid_out(write_config(batch_size=4))
    batch = plan.batches[1]
    results = {}
    for name, var in VARIABLES.items():
        shape = batch.shape + tuple({"kind": 3, "point": sweep.n_point}[d] for d in var.dims)
        results[name] = np.full(shape, STATUS_OK if var.dtype == np.int8 else 1.5, dtype=var.dtype)
    store.write_batch(sweep.output, batch, results)
    ds = xr.open_zarr(sweep.output)
    inside = ds.isel(batch.region())
    assert bool((inside.status == STATUS_OK).all()) and bool((inside.energy == 1.5).all())
    written = np.zeros(sweep.grid.shape, bool)
    written[tuple(batch.region().values())] = True
    assert bool((ds.status.values[~written] == STATUS_NOT_COMPUTED).all())
    assert np.isnan(ds.work.values[~written]).all()
    state = store.read_state(sweep.output)
    assert state.done.tolist() == [b.index == batch.index for b in plan.batches]


def test_a_batch_is_written_results_first_then_status_then_flag(write_config, monkeypatch):
    # A reader of the dataset that finds a case's status set must find its results written,
    # and a resumed run that finds a batch's flag set must find the whole batch.
    sweep, plan = laid_out(write_config(batch_size=4))
    batch = plan.batches[0]
    results = {name: np.ones(batch.shape + tuple({"kind": 3, "point": sweep.n_point}[d] for d in var.dims), var.dtype)
               for name, var in VARIABLES.items()}
    written = []
    set_key = LocalStore.set

    async def recording_set(self, key, value):
        written.append(key.split("/")[0])
        return await set_key(self, key, value)

    monkeypatch.setattr(LocalStore, "set", recording_set)
    store.write_batch(sweep.output, batch, results)
    assert set(written) == set(VARIABLES) | {"sweep"}
    first_status = written.index("status")
    assert set(written[:first_status]) == set(VARIABLES) - {"status"}
    assert set(written[first_status:-1]) == {"status"} and written[-1] == "sweep"


def test_what_read_state_accepts(tmp_path):
    assert store.read_state(tmp_path / "absent.zarr") is None
    (tmp_path / "empty").mkdir()
    assert store.read_state(tmp_path / "empty") is None
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "a.txt").write_text("x")
    with pytest.raises(ValueError, match=r"^output: .* is not an hte-sweep store"):
        store.read_state(tmp_path / "notes")
    zarr.open_group(tmp_path / "plain.zarr", mode="w", zarr_format=3).attrs["title"] = "someone else's"
    with pytest.raises(ValueError, match=r"^output: .* not an hte-sweep store"):
        store.read_state(tmp_path / "plain.zarr")


README = Path(__file__).resolve().parents[1] / "README.md"


def test_store_of_a_run_has_the_schema_and_provenance(write_config, dask_scheduler):
    config = write_config("schema")
    result = CliRunner().invoke(main, ["run", str(config), "--scheduler", dask_scheduler])
    assert result.exit_code == 0, result.output
    assert f"running on a scheduler {dask_scheduler}; dashboard http" in result.stdout
    assert "done: 32 cases; " in result.stdout and "case-steps/s; store " in result.stdout
    sweep = load(config)
    root = json.loads((sweep.output / "zarr.json").read_text())
    assert "consolidated_metadata" in root
    ds = xr.open_zarr(sweep.output, consolidated=True)
    assert set(ds.data_vars) == set(VARIABLES)  # the completion flags stay in their own group
    assert dict(ds.sizes) == {"model": 2, "direction": 2, "forcing": 1, "frequency": 2, "amplitude": 2,
                              "tool_mass": 2, "kind": 3, "point": 3}
    for dim in ("frequency", "amplitude", "tool_mass"):
        assert ds[dim].values.tolist() == TINY_SWEEP[dim]
    assert ds.model.values.tolist() == TINY_SWEEP["models"] and ds.kind.values.tolist() == list(KINDS)
    assert bool((ds.status == STATUS_OK).all())
    attrs = ds.attrs
    assert attrs["config_text"] == config.read_text()
    assert attrs["config_hash"] == sweep.config_hash and attrs["config_name"] == "schema"
    assert attrs["integrator"] == "rk4" and attrs["duration"] == 0.5 and attrs["amplitude_scaling"] == 1
    assert "zarr 3." in attrs["dependency_versions"] and "numba " in attrs["dependency_versions"]
    assert attrs["hte_sweep_version"]
    datetime.fromisoformat(attrs["created"])
    assert zarr.open_array(sweep.output / "sweep" / "batch_done", mode="r")[:].all()


def test_readme_sweep_section_examples(write_config, dask_scheduler, tmp_path, monkeypatch, capsys):
    section = re.search(r"<!-- section: sweep -->(.*?)<!-- end section: sweep -->", README.read_text(), re.S)[1]
    (example_config,) = re.findall(r"```yaml\n(.*?)```", section, re.S)
    assert parse(example_config, name="grid").grid.shape == (2, 3, 1, 18, 4, 8)
    monkeypatch.chdir(tmp_path)
    config = write_config("grid", output="results/grid.zarr")
    assert CliRunner().invoke(main, ["run", str(config), "--scheduler", dask_scheduler]).exit_code == 0
    (code,) = re.findall(r"```python\n(.*?)```", section, re.S)
    exec(compile(code, "README.md (sweep)", "exec"), {})
    assert "duration: 0.5" in capsys.readouterr().out


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs a procfs, where nothing can be created")
def test_a_store_that_cannot_be_created_is_a_one_line_error():
    from hte_sweep.cases import Grid

    grid = Grid(["iso10068_2012_model1"], ["x"], [30.0], [1.0], [1.0])
    with pytest.raises(ValueError, match=r"^output: cannot create '/proc/hte-sweep-test.zarr': "):
        store.layout(Path("/proc/hte-sweep-test.zarr"), grid, 2, {}, dict.fromkeys(GRID_DIMS, 1), 1)
