"""The registry of result variables: every dataset is checked against it, and everything derives from it."""

import numpy as np
import pytest
import xarray as xr

import hte_sweep
from hte_sweep.results.variables import VARIABLES, Variable, empty_results, register, validate
from hte_sweep.study.cases import GRID_DIMS, with_grid_dims
from hte_sweep.sweep.worker import scale_to_amplitudes

from .analysis_stores import seed_dataset, write_store


def test_simulate_and_a_store_hold_exactly_the_registered_variables(tmp_path):
    ds = seed_dataset()
    validate(ds)
    assert set(ds.data_vars) == set(VARIABLES)
    for name, var in VARIABLES.items():
        assert ds[name].attrs == var.attrs()
    validate(xr.open_zarr(write_store(ds, tmp_path / "s.zarr")))


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda ds: ds.drop_vars("work"), r"^work: missing \(signed work of the force on the tool, J\)$"),
        (lambda ds: ds.assign(dt=ds.dt.astype(np.float32)), r"^dt: dtype float32, expected float64$"),
        (lambda ds: ds.assign(energy=ds.energy.transpose("kind", ...)), r"^energy: dims \('kind', 'model'"),
        (lambda ds: ds.assign(work=ds.work.assign_attrs(units="kJ")), r"^work: units 'kJ', expected 'J'$"),
    ],
)
def test_validate_names_what_is_wrong(change, message):
    with pytest.raises(ValueError, match=message):
        validate(change(seed_dataset()))


def test_empty_results_are_not_computed_in_every_variable():
    res = empty_results(4, n_point=3)
    assert set(res) == set(VARIABLES)
    assert res["energy_point"].shape == (4, 3, 3) and res["status"].dtype == np.int8
    assert np.all(res["status"] == -1) and np.all(np.isnan(res["work"]))


def test_amplitude_scaling_follows_each_variables_power():
    ds = with_grid_dims(hte_sweep.simulate(directions="z", amplitude=[100.0], duration=0.5))  # a batch's axes
    results = {name: ds[name].values for name in VARIABLES}
    scaled = scale_to_amplitudes(results, np.array([0.0, 100.0, 300.0]), 100.0)
    for name, var in VARIABLES.items():
        at = [scaled[name].take(k, axis=GRID_DIMS.index("amplitude")) for k in range(3)]
        np.testing.assert_array_equal(at[1], results[name].take(0, axis=GRID_DIMS.index("amplitude")))
        if var.amplitude_power in (1, 2):
            np.testing.assert_allclose(at[2], 3**var.amplitude_power * at[1], rtol=1e-15)
            assert np.all((at[0] == 0) | np.isnan(at[1]))  # NaN: the padding of the point axis
        else:
            np.testing.assert_array_equal(at[2], at[1])
    assert np.all(scaled["balance_residual"].take(0, axis=GRID_DIMS.index("amplitude")) == 0.0)


def test_a_name_is_registered_once():
    with pytest.raises(ValueError, match="'work' is registered already"):
        register(Variable("work", (), np.float64, "J", "again", "again"))


def test_datasets_follow_the_cf_conventions(tmp_path):
    from hte_sweep.results.variables import STATUS_CODES

    ds = seed_dataset(directions="z")
    assert ds.attrs["Conventions"] == "CF-1.10"
    status = ds["status"].attrs
    assert status["flag_values"] == sorted(STATUS_CODES) == [-1, 0, 1, 2, 3]
    assert status["flag_meanings"] == "not_computed ok non_finite diverged no_steady_state"
    for name in VARIABLES:
        attrs = ds[name].attrs
        # A long_name names the quantity; its formula, if any, is in the description.
        assert len(attrs["long_name"]) <= 45 and not any(c in attrs["long_name"] for c in "=|()"), name
        assert attrs["description"] and "\\|" not in attrs["description"] and "`" not in attrs["description"]
    assert "|F v_tool|" in ds["input_energy"].attrs["description"]
    assert "sum of the three kinds" in ds["input_energy"].attrs["description"]
    stored = xr.open_zarr(write_store(ds, tmp_path / "s.zarr"))
    assert stored.attrs["Conventions"] == "CF-1.10"
    assert list(stored["status"].attrs["flag_values"]) == [-1, 0, 1, 2, 3]


def test_case_status_codes_come_from_the_registry():
    from hte_sweep.results.variables import (
        BALANCE_RESIDUAL_BOUND,
        STATUS_CODES,
        STATUS_NO_STEADY_STATE,
        STATUS_NONFINITE,
        STATUS_OK,
        STATUS_RESIDUAL,
        case_status,
    )

    assert sorted(STATUS_CODES) == [-1, 0, 1, 2, 3]
    res = empty_results(4, 2)
    for name in ("work", "dissipated", "stored_energy", "input_energy"):
        res[name][:] = 1.0
    res["energy"][:] = 1.0
    res["balance_residual"][:] = [0.0, 2 * BALANCE_RESIDUAL_BOUND, -1e97, 0.0]
    res["work"][3] = np.inf
    assert case_status(res).tolist() == [STATUS_OK, STATUS_RESIDUAL, STATUS_RESIDUAL, STATUS_NONFINITE]
    res["status"][0] = STATUS_NO_STEADY_STATE  # set by the integrator: it stands
    assert case_status(res).tolist()[0] == STATUS_NO_STEADY_STATE
    ds = hte_sweep.simulate(integrator="harmonic", directions="z")
    for code, meaning in STATUS_CODES.items():
        assert f"{code}: {meaning}" in ds.attrs["status_codes"]


def test_scaling_applies_the_factor_stepwise_where_its_square_would_over_or_underflow():
    from hte_sweep.results.variables import scale_to_amplitude

    work = VARIABLES["work"]
    got = scale_to_amplitude(
        work, np.array([[1e-300], [1e300], [3.0]]), np.array([1e200, 1e-200, 0.5]), np.zeros(3, bool)
    )
    np.testing.assert_allclose(np.diag(got), [1e100, 1e-100, 0.75], rtol=1e-15)
    assert np.isinf(scale_to_amplitude(work, np.array([1.0]), np.array([1e200]), np.zeros(1, bool))).all()
