"""A scalar argument gives a scalar coordinate, a list a dim: in ``simulate``, ``impedance`` and
``transmissibility``; the analysis takes both and gives the same numbers."""

import warnings

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

import hte_sweep
from hte_sweep.cli import main

from .conftest import MODEL1, MODEL2

GRID = dict(models=[MODEL1, MODEL2], directions=["x", "y", "z"], duration=1.0, integrator="harmonic")


@pytest.fixture(scope="module")
def scalar():
    return hte_sweep.simulate(frequency=30.0, amplitude=200.0, tool_mass=5.0, **GRID)


@pytest.fixture(scope="module")
def listed():
    return hte_sweep.simulate(frequency=[30.0], amplitude=[200.0], tool_mass=[5.0], **GRID)


def test_a_scalar_argument_is_a_scalar_coordinate_and_a_list_a_dim(scalar, listed):
    assert scalar.energy.dims == ("model", "direction", "kind")
    assert listed.energy.dims == ("model", "direction", "frequency", "amplitude", "tool_mass", "kind")
    for name, value in (("forcing", "sine"), ("frequency", 30.0), ("amplitude", 200.0), ("tool_mass", 5.0)):
        assert scalar[name].ndim == 0 and scalar[name].item() == value, name
    assert listed.forcing.ndim == 0  # the default waveform: one definition
    for name in scalar.data_vars:
        np.testing.assert_array_equal(scalar[name].values, listed[name].squeeze().values, err_msg=name)
    one = hte_sweep.simulate(MODEL1, "z", 30.0, duration=0.5, integrator="harmonic")
    assert one.energy.dims == ("kind",) and one.model.item() == MODEL1 and one.direction.item() == "z"


def test_a_named_waveform_and_a_listed_scale_key_are_dims_one_number_a_scalar():
    ds = hte_sweep.simulate(
        MODEL1, "z", 30.0, duration=0.5, integrator="harmonic", forcing={"mine": {"sine": {}}},
        parameters={"k2": 1.3, "c2": [1.0]},
    )  # fmt: skip
    assert ds.energy.dims == ("forcing", "scale_c2", "kind")
    assert ds.scale_k2.ndim == 0 and ds.scale_k2.attrs["unscaled_value"] == 50000.0


def test_the_analysis_gives_the_same_numbers_and_keeps_the_scalars(scalar, listed):
    for function in (hte_sweep.dk, hte_sweep.energy_with_sums):
        got, full = function(scalar), function(listed)
        assert "frequency" not in got.dims and got.frequency.item() == 30.0
        np.testing.assert_array_equal(got.values, full.squeeze(["frequency", "amplitude", "tool_mass"]).values)
    got, full = hte_sweep.exposure(scalar), hte_sweep.exposure(listed)
    assert got.daily_exposure.dims == ("model",) and got.frequency.item() == 30.0
    np.testing.assert_array_equal(got.daily_exposure.values, full.daily_exposure.values.ravel())
    assert hte_sweep.report(scalar, "csv") == hte_sweep.report(listed, "csv")
    assert hte_sweep.compare(scalar, listed).agree
    assert hte_sweep.dk(scalar).sel(direction="total", kind="all").item() > 0  # no [[[[...]]]] to unwrap
    assert scalar.hte.select().energy.dims == ("model", "direction", "kind")


def test_impedance_and_transmissibility_take_scalars_too():
    one = hte_sweep.impedance(MODEL2, "z", 100.0)
    both = hte_sweep.impedance([MODEL2], ["z"], [100.0])
    assert one.impedance.dims == () and both.impedance.dims == ("model", "direction", "frequency")
    assert one.impedance.item() == both.impedance.item()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hte_sweep.ValidityRangeWarning)
        tr = hte_sweep.transmissibility(MODEL2, "z", glove={"stiffness": 1e5, "damping": 100.0})
        tr_listed = hte_sweep.transmissibility([MODEL2], ["z"], glove={"stiffness": 1e5, "damping": 100.0})
    assert tr.tr_m.dims == ("glove",)
    np.testing.assert_array_equal(tr.tr_m.values, tr_listed.tr_m.values.ravel())


def test_a_simulate_result_written_with_to_zarr_is_reported_as_a_store(scalar, listed, tmp_path):
    path = tmp_path / "mine.zarr"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zarr: consolidated metadata is not in the v3 spec
        scalar.to_zarr(path, zarr_format=3)
    assert xr.open_zarr(path).energy.dims == ("model", "direction", "kind")
    result = CliRunner().invoke(main, ["report", str(path), "--format", "csv"])
    assert result.exit_code == 0, result.output
    assert result.stdout == hte_sweep.report(listed, "csv")


def test_one_glove_picked_is_the_default_point_and_a_lone_scalar_is_not_compared():
    glove = {"mid": {"stiffness": 2e5, "damping": 150.0}}
    gloved = hte_sweep.simulate(frequency=[30.0, 60.0], glove=glove, **GRID)
    mid = gloved.sel(glove="mid")
    assert hte_sweep.report(mid, "csv") == hte_sweep.report(gloved, "csv", glove="mid")
    bare = hte_sweep.simulate(frequency=[30.0, 60.0], **GRID)
    assert hte_sweep.compare(gloved.sel(glove="none"), bare).agree  # the bare hand is the run without glove


def test_compare_matches_values_by_their_coordinates_not_their_order(scalar, listed):
    assert hte_sweep.compare(scalar, scalar.transpose(..., "point", "kind")).agree
    changed = listed.copy(deep=True)
    changed["input_energy"] = changed.input_energy * 1.01
    (row,) = hte_sweep.compare(scalar, changed).largest(scalar, changed, n=1)
    assert row["variable"] == "input_energy" and row["b"] == pytest.approx(1.01 * row["a"], rel=1e-12)


def test_a_0d_array_is_one_value_and_transmissibility_takes_one_frequency():
    ds = hte_sweep.simulate(MODEL1, np.array("z"), xr.DataArray(30.0), duration=0.5, integrator="harmonic")
    assert ds.energy.dims == ("kind",) and ds.direction.item() == "z"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hte_sweep.ValidityRangeWarning)
        tr = hte_sweep.transmissibility(MODEL1, "z", 100.0, glove={"stiffness": 2e5, "damping": 150.0})
    assert tr.transmissibility_magnitude.dims == ("glove",) and tr.frequency.item() == 100.0
