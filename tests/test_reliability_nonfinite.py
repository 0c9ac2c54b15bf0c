"""A case that fails is a result, not a crash and never a wrong number marked ok: status 1 and NaN
energies where the state goes non-finite, status 2 where it diverges but stays finite, status 3 where
``harmonic`` has no steady state, and a scaled amplitude beyond float64 computed directly; every other
case as if it had run alone, and the summary says how many failed."""

import numpy as np
import pytest
import xarray as xr
import yaml
from click.testing import CliRunner

from hte_sweep import simulate
from hte_sweep.analysis.ratios import status_notes
from hte_sweep.cli import main
from hte_sweep.results.variables import (
    BALANCE_RESIDUAL_BOUND,
    STATUS_NO_STEADY_STATE,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_RESIDUAL,
)
from hte_sweep.study.cases import with_grid_dims
from hte_sweep.study.config import load

from .conftest import MODEL1, MODEL2

# A light point on a stiff spring to ground: |lambda| about 1e5 /s, so RK4 at dt = 5e-4 s
# (|lambda| dt about 50, far beyond its stability limit of 2.8) blows up within a few steps.
# ISO 10068:2012 model 1 is stable up to dt = 5.6 ms.
STIFF_MODEL = {
    "models": {
        "stiff": {
            "directions": {
                d: {
                    "points": [{"mass": 0.001}, {"mass": 0.1}],
                    "elements": [
                        {"between": ["ground", 1], "k": 10_000_000, "c": 1},
                        {"between": [1, 2], "k": 1000, "c": 10},
                    ],
                    "tool_point": 2,
                    "force_point": 2,
                }
                for d in ("x", "z")
            }
        }
    }
}
GRID = dict(
    directions=["x", "z"], frequency=[20.0, 80.0], amplitude=[200.0], tool_mass=[2.0, 6.0], duration=0.5, dt=5e-4
)
ENERGIES = ("energy", "energy_point", "input_energy", "work", "dissipated", "stored_energy", "balance_residual")


def test_unstable_cases_fail_alone_and_are_counted(tmp_path, dask_scheduler):
    (tmp_path / "stiff.yaml").write_text(yaml.safe_dump(STIFF_MODEL))
    config = tmp_path / "unstable.yaml"
    settings = {
        "models": [MODEL1, "stiff"],
        "model_files": ["stiff.yaml"],
        **GRID,
        "output": str(tmp_path / "unstable.zarr"),
    }
    config.write_text(yaml.safe_dump(settings))
    refused = CliRunner().invoke(main, ["run", str(config), "--scheduler", dask_scheduler])
    assert refused.exit_code == 2
    assert refused.stderr.startswith("error: dt: 0.0005 s is outside the stability region of rk4 for model stiff")

    config.write_text(yaml.safe_dump({**settings, "check_stability": False}))
    result = CliRunner().invoke(main, ["run", str(config), "--scheduler", dask_scheduler])
    assert result.exit_code == 0, result.output
    assert "done: 16 cases, 8 failed (status 1: the state became non-finite, energies NaN); " in result.stdout
    ds = xr.open_zarr(load(config).output, chunks=None).load()
    stiff, stable = ds.sel(model="stiff"), ds.sel(model=MODEL1)
    assert bool((stiff.status == STATUS_NONFINITE).all()) and bool((stable.status == STATUS_OK).all())
    for name in ENERGIES:
        assert bool(stiff[name].isnull().all()), name
    assert np.allclose(stiff.dt, 5e-4)  # the step that was used is still recorded
    alone = simulate(models=[MODEL1], **GRID)
    for name in ENERGIES + ("dt", "status"):
        assert stable[name].values.tobytes() == alone[name].sel(model=MODEL1).values.tobytes(), name

    again = CliRunner().invoke(main, ["run", str(config), "--scheduler", dask_scheduler])
    assert again.exit_code == 0
    assert "done: 16 cases (16 done before this run), 8 failed (status 1:" in again.stdout


# --- wrong numbers are never marked ok --------------------------------------------------

UNDAMPED_MODEL = {
    "models": {
        "undamped": {
            "directions": {
                "z": {
                    "points": [{"mass": 1.0}, {"mass": 0.5}],
                    "elements": [{"between": ["ground", 1], "k": 1000, "c": 0}, {"between": [1, 2], "k": 5000, "c": 0}],
                    "tool_point": 2,
                    "force_point": 2,
                }
            }
        }
    }
}


def run_config(tmp_path, scheduler, name, **settings):
    """``hte-sweep run`` of a config of ``settings`` on ``scheduler``: the result and the store, loaded."""
    config = tmp_path / f"{name}.yaml"
    config.write_text(yaml.safe_dump({**settings, "output": str(tmp_path / f"{name}.zarr")}))
    result = CliRunner().invoke(main, ["run", str(config), "--scheduler", scheduler])
    assert result.exit_code == 0, result.output
    return result, xr.open_zarr(tmp_path / f"{name}.zarr", chunks=None).load()


def test_a_case_that_diverges_but_stays_finite_fails_on_its_energy_balance(tmp_path, dask_scheduler):
    # Model 2 at dt = 2 ms (its stability limit is 1.08 ms in x, beyond 2 ms in y), 0.2 s: x and z
    # reach 1e48 J and more with residuals of 1e28 and more, all finite; y is stable.
    grid = dict(
        models=[MODEL2],
        directions=["x", "y", "z"],
        frequency=[30.0],
        amplitude=[200.0],
        tool_mass=[5.0],
        duration=0.2,
        dt=0.002,
        check_stability=False,
    )
    result, ds = run_config(tmp_path, dask_scheduler, "diverged", **grid)
    assert (
        "done: 3 cases, 2 failed (status 2: energy balance residual above 0.1, the integration diverged); "
        in result.stdout
    )
    assert ds.status.squeeze().values.tolist() == [STATUS_RESIDUAL, STATUS_OK, STATUS_RESIDUAL]
    diverged = ds.sel(model=MODEL2, direction=["x", "z"])
    assert np.isfinite(diverged.energy).all() and (np.abs(diverged.balance_residual) > 1e20).all()
    assert np.abs(ds.balance_residual.sel(direction="y")).item() < BALANCE_RESIDUAL_BOUND
    alone = simulate(**{k: v for k, v in grid.items() if k != "check_stability"} | {"dt": 0.001})
    assert (alone.status == STATUS_OK).all()  # a stable step gives ok everywhere
    notes = status_notes(ds)
    assert notes == [f"2 of 3 cases failed with status 2 (energy balance residual above 0.1: diverged): {MODEL2} x, z"]


@pytest.mark.parametrize(
    "amplitude, ok",
    [
        ([1e-160, 200.0], [True, True]),  # scaling 1e-160 N to 200 N: a factor of 4e324, beyond float64
        ([1.0, 1e200], [True, False]),  # energies of 1e400 J at 1e200 N
        ([200.0, 1e-160, 1e150], [True, True, True]),
    ],
)
def test_scaled_amplitudes_beyond_float64_are_computed_directly_or_failed(tmp_path, dask_scheduler, amplitude, ok):
    grid = dict(
        models=[MODEL1],
        directions=["x", "z"],
        frequency=[30.0],
        amplitude=amplitude,
        tool_mass=[5.0],
        duration=1.0,
        integrator="harmonic",
    )
    _, ds = run_config(tmp_path, dask_scheduler, "extreme", **grid)
    by_amplitude = ds.status.transpose("amplitude", ...).values.reshape(len(amplitude), -1)
    assert [bool(row.all()) for row in (by_amplitude == STATUS_OK)] == ok
    assert [bool(row.all()) for row in (by_amplitude == STATUS_NONFINITE)] == [not k for k in ok]
    for name in ENERGIES:
        values = ds[name].transpose("amplitude", ...).values.reshape(len(amplitude), -1)
        for row, good in zip(values, ok):
            assert np.isfinite(row).all() if good else np.isnan(row).all(), name
    # Against the closed form at each amplitude in turn, computed where it is representable.
    unit = with_grid_dims(simulate(**{**grid, "amplitude": [1.0]}))  # as the store, every grid dim
    for a, good in zip(amplitude, ok):
        if good and a >= 1e-100:
            expected = unit.energy.isel(amplitude=0).values * a * a
            assert np.allclose(ds.energy.sel(amplitude=a).values, expected, rtol=1e-12, atol=0), a


def test_a_harmonic_case_without_a_steady_state_fails_alone(tmp_path, dask_scheduler):
    from hte_sweep.study.models import library

    (tmp_path / "undamped.yaml").write_text(yaml.safe_dump(UNDAMPED_MODEL))
    system = library([tmp_path / "undamped.yaml"]).system("undamped", "z", 5.0)
    resonance = float(np.abs(system.eigenvalues().imag).min() / (2 * np.pi))  # 1.8436... Hz
    # At, within rounding of, and off resonance: an undamped chain never settles at any frequency.
    frequency = [resonance, float(f"{resonance:.12g}"), 3.0]
    grid = dict(
        models=["undamped", MODEL1],
        model_files=["undamped.yaml"],
        directions=["z"],
        frequency=frequency,
        amplitude=[200.0],
        tool_mass=[5.0],
        duration=300,
        integrator="harmonic",
    )
    result, ds = run_config(tmp_path, dask_scheduler, "resonance", **grid)
    assert (
        "done: 6 cases, 3 failed (status 3: no steady state, a mode that never decays, energies NaN); " in result.stdout
    )
    assert ds.status.sel(model="undamped").squeeze().values.tolist() == [STATUS_NO_STEADY_STATE] * 3
    assert (ds.status.sel(model=MODEL1) == STATUS_OK).all()
    assert np.isnan(ds.energy.sel(model="undamped")).all()
    assert np.isfinite(ds.energy.sel(model=MODEL1)).all()
    report = CliRunner().invoke(main, ["report", str(tmp_path / "resonance.zarr"), "--at", "frequency=3"])
    assert report.exit_code == 0, report.output
    assert (
        "3 of 6 cases failed with status 3 (no steady state: a mode that never decays): undamped z at all "
        "3 grid points" in report.stdout
    ), report.stdout


def test_a_force_far_from_1_newton_is_computed_right_or_failed():
    # The kernels' sums over- or underflow for F0 beyond about 1e34 N or below 1e-24 N: such a
    # case runs at 1 N and is scaled, so it is right (1e-40, 1e40, 1e100 N) or, where the
    # energies themselves exceed float64 (1e200 N), failed.
    grid = dict(models=[MODEL1, MODEL2], directions=["x", "z"], frequency=[30.0], tool_mass=[5.0], duration=0.2)
    for integrator in ("rk4", "exact"):
        ds = simulate(amplitude=[1e-40, 1e40, 1e100, 1e200], integrator=integrator, **grid)
        assert (ds.status.sel(amplitude=[1e-40, 1e40, 1e100]) == STATUS_OK).all(), integrator
        assert (ds.status.sel(amplitude=1e200) == STATUS_NONFINITE).all(), integrator
        expected = simulate(amplitude=1.0, integrator=integrator, **grid).energy
        for a in (1e-40, 1e40, 1e100):
            got = ds.energy.sel(amplitude=a) / (a * a)
            np.testing.assert_allclose(got, expected, rtol=1e-12, err_msg=f"{integrator} {a:g}")
