"""A case that goes non-finite is a result, not a crash: status 1 and NaN energies for it, every
other case as if it had run alone, and the summary says how many failed."""

import numpy as np
import xarray as xr
import yaml
from click.testing import CliRunner

from hte_sweep import simulate
from hte_sweep.cli import main
from hte_sweep.config import load
from hte_sweep.variables import STATUS_NONFINITE, STATUS_OK

from .conftest import MODEL1

# A light point on a stiff spring to ground: |lambda| about 1e5 /s, so RK4 at dt = 5e-4 s
# (|lambda| dt about 50, far beyond its stability limit of 2.8) blows up within a few steps.
# ISO 10068:2012 model 1 is stable up to dt = 5.6 ms.
STIFF_MODEL = {"models": {"stiff": {"directions": {d: {
    "points": [{"mass": 0.001}, {"mass": 0.1}],
    "elements": [{"between": ["ground", 1], "k": 10_000_000, "c": 1},
                 {"between": [1, 2], "k": 1000, "c": 10}],
    "tool_point": 2, "force_point": 2} for d in ("x", "z")}}}}
GRID = dict(directions=["x", "z"], frequency=[20.0, 80.0], amplitude=[200.0], tool_mass=[2.0, 6.0],
            duration=0.5, dt=5e-4)
ENERGIES = ("energy", "energy_point", "input_energy", "work", "dissipated", "stored_energy", "balance_residual")


def test_unstable_cases_fail_alone_and_are_counted(tmp_path, dask_scheduler):
    (tmp_path / "stiff.yaml").write_text(yaml.safe_dump(STIFF_MODEL))
    config = tmp_path / "unstable.yaml"
    settings = {"models": [MODEL1, "stiff"], "model_files": ["stiff.yaml"], **GRID,
                "output": str(tmp_path / "unstable.zarr")}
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
