import warnings

import dask.array
import numpy as np
import pytest
import xarray as xr

import hte_sweep
from hte_sweep.analysis.ratios import (
    describe_cases,
    dk,
    energy_with_sums,
    grid_point,
    match_coordinate,
    missing_cases,
    model_pairs,
    select_point,
    status_notes,
)

from .analysis_stores import mark_not_computed, seed_dataset, write_store
from .conftest import MODEL1, MODEL2

KINDS3 = ["inertia", "dissipation", "elasticity"]


@pytest.fixture(scope="module")
def seed():
    return seed_dataset()


def test_dk_is_exported_and_labelled(seed):
    assert hte_sweep.dk is dk and "dk" in hte_sweep.__all__
    d = dk(seed)
    assert d.name == "dk" and d.attrs["units"] == "%"
    assert MODEL2 in d.attrs["long_name"] and MODEL1 in d.attrs["long_name"]
    assert d.dims == ("direction", "forcing", "frequency", "amplitude", "tool_mass", "kind")
    assert d.direction.values.tolist() == ["x", "y", "z", "total"]
    assert d.kind.values.tolist() == KINDS3 + ["all"]


def test_dk_is_the_ratio_of_the_energies(seed):
    d = dk(seed).squeeze()
    e1 = seed.energy.sel(model=MODEL1).squeeze()
    e2 = seed.energy.sel(model=MODEL2).squeeze()
    for direction in "xyz":
        for kind in KINDS3:
            expected = 100 * e2.sel(direction=direction, kind=kind) / e1.sel(direction=direction, kind=kind)
            assert d.sel(direction=direction, kind=kind).item() == pytest.approx(expected.item(), rel=1e-12)
        expected_all = 100 * e2.sel(direction=direction).sum().item() / e1.sel(direction=direction).sum().item()
        assert d.sel(direction=direction, kind="all").item() == pytest.approx(expected_all, rel=1e-12)
    for kind in KINDS3:
        expected = 100 * e2.sel(kind=kind).sum().item() / e1.sel(kind=kind).sum().item()
        assert d.sel(direction="total", kind=kind).item() == pytest.approx(expected, rel=1e-12)
    total = 100 * e2.sum().item() / e1.sum().item()
    assert d.sel(direction="total", kind="all").item() == pytest.approx(total, rel=1e-12)


def test_dk_stays_lazy_on_a_store_and_matches_memory(tmp_path, seed):
    ds = xr.open_zarr(write_store(seed_dataset(frequency=[20.0, 30.0]), tmp_path / "s.zarr"))
    d = dk(ds)
    assert isinstance(d.data, dask.array.Array)
    assert isinstance(energy_with_sums(ds).data, dask.array.Array)
    at_30 = select_point(d, frequency=30)
    assert isinstance(at_30.data, dask.array.Array)
    np.testing.assert_allclose(at_30.squeeze().values, dk(seed).squeeze().values, rtol=1e-14)


def test_dk_is_nan_without_warning_where_the_denominator_is_zero():
    d = dk(seed_dataset(directions="z", amplitude=[0.0, 200.0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        values = d.sel(amplitude=0.0).values
    assert np.isnan(values).all()
    assert np.isfinite(d.sel(amplitude=200.0).values).all()


def test_dk_names_an_unknown_model(seed):
    with pytest.raises(ValueError, match="numerator: model 'nope' is not in the dataset; models: "):
        dk(seed, numerator="nope")
    with pytest.raises(ValueError, match="denominator: model 'nope'"):
        dk(seed, denominator="nope")


def test_missing_cases_stay_out_of_every_sum(seed):
    ds = mark_not_computed(seed, model=MODEL2, direction="z")
    missing = missing_cases(ds)
    assert missing.to_dict("records") == [
        {"model": MODEL2, "direction": "z", "forcing": "sine", "frequency": 30.0, "amplitude": 200.0, "tool_mass": 5.0}
    ]
    e = energy_with_sums(ds).squeeze()
    assert np.isnan(e.sel(model=MODEL2, direction="z")).all()
    assert np.isnan(e.sel(model=MODEL2, direction="total")).all()
    assert np.isfinite(e.sel(model=MODEL1)).all()
    d = dk(ds).squeeze()
    assert np.isnan(d.sel(direction=["z", "total"])).all()
    np.testing.assert_allclose(d.sel(direction=["x", "y"]), dk(seed).squeeze().sel(direction=["x", "y"]))


def test_a_case_with_status_not_ok_is_masked_even_if_its_energies_were_written(seed):
    ds = seed.copy(deep=True)
    ds["status"].loc[{"model": MODEL1, "direction": "x"}] = -1
    assert np.isnan(dk(ds).sel(direction="x")).all()


def test_status_notes_count_and_list_missing_cases():
    ds = mark_not_computed(seed_dataset(frequency=[10.0, 30.0]), model=MODEL2, direction=["y", "z"])
    ds = mark_not_computed(ds, model=MODEL1, direction="x", frequency=30.0)
    (note,) = status_notes(ds)
    assert note.startswith("5 of 12 cases not computed yet")
    assert note.endswith(f"{MODEL1} x at 30 Hz/200 N/5 kg; {MODEL2} y, z at all 2 grid points")


def test_describe_cases_shortens_a_long_list():
    ds = mark_not_computed(
        seed_dataset(directions=["x", "y"], frequency=np.arange(1.0, 11.0)), frequency=np.arange(1.0, 10.0)
    )
    text = describe_cases(ds, missing_cases(ds))
    assert text == (
        f"{MODEL1} x at 1 Hz/200 N/5 kg, 2 Hz/200 N/5 kg, 3 Hz/200 N/5 kg, 4 Hz/200 N/5 kg, "
        f"5 Hz/200 N/5 kg, 6 Hz/200 N/5 kg and 3 more; {MODEL1} y at 9 grid points; "
        f"{MODEL2} x at 9 grid points; {MODEL2} y at 9 grid points"
    )


def test_grid_point_defaults_matches_nearest_and_lists_choices():
    ds = seed_dataset(directions="z", frequency=[10.0, 31.6227766], amplitude=[100.0, 200.0])
    assert grid_point(ds, frequency=31.6, amplitude=100) == {
        "frequency": 31.6227766,
        "amplitude": 100.0,
        "tool_mass": 5.0,
    }
    assert match_coordinate(ds, "amplitude", 200.9) == 200.0
    with pytest.raises(
        ValueError,
        match=r"^several grid points; choose frequency from 10, 31.6228 Hz "
        r"and amplitude from 100, 200 N \(e.g. frequency=10 amplitude=100\)$",
    ):
        grid_point(ds)
    with pytest.raises(
        ValueError,
        match=r"^amplitude=150: no such grid value \(within 0.5 %\); "
        r"available: 100, 200 N$",
    ):
        grid_point(ds, frequency=10, amplitude=150)
    with pytest.raises(ValueError, match=r"^mass: not a grid dimension here"):
        grid_point(ds, mass=5)
    sub = select_point(ds, frequency=10, amplitude=200)
    assert sub.energy.dims == ("model", "direction", "forcing", "kind") and float(sub.frequency) == 10.0


def test_model_pairs_put_model2_over_model1_whatever_the_order():
    ds = seed_dataset(models=[MODEL2, MODEL1], directions="z")
    assert model_pairs(ds) == [(MODEL2, MODEL1)]
    assert model_pairs(seed_dataset(models=MODEL1, directions="z")) == []


def test_status_notes_name_every_failure_status_and_dk_leaves_them_out():
    ds = seed_dataset(frequency=[10.0, 30.0]).copy(deep=True)
    ds["status"].loc[{"model": MODEL2, "direction": "x", "frequency": 10.0}] = 2
    ds["status"].loc[{"model": MODEL1, "direction": "z"}] = 3
    ds["status"].loc[{"model": MODEL1, "direction": "y", "frequency": 30.0}] = 1
    assert status_notes(ds) == [
        f"1 of 12 cases failed with status 1 (non-finite: unstable model or step): {MODEL1} y at 30 Hz/200 N/5 kg",
        f"1 of 12 cases failed with status 2 (energy balance residual above 0.1: diverged): "
        f"{MODEL2} x at 10 Hz/200 N/5 kg",
        f"2 of 12 cases failed with status 3 (no steady state: a mode that never decays): {MODEL1} z at all "
        "2 grid points",
    ]
    d = dk(ds)
    assert np.isnan(d.sel(direction="x", frequency=10.0)).all() and np.isnan(d.sel(direction="z")).all()
    assert np.isfinite(d.sel(direction="x", frequency=30.0)).all()
