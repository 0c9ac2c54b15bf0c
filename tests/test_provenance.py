"""Every dataset the package returns or writes carries CF ``Conventions`` and its provenance: a title,
the package version and the time it was made."""

from datetime import datetime

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

import hte_sweep
from hte_sweep.cli import main
from hte_sweep.study.cases import with_grid_dims

from .conftest import MODEL1, MODEL2


def _simulate():
    return hte_sweep.simulate([MODEL1, MODEL2], ["x", "y", "z"], 30.0, 200.0, 5.0, integrator="harmonic")


OUTPUTS = {
    "simulate": _simulate,
    "trace": lambda: hte_sweep.trace(MODEL1, "z", frequency=30.0, amplitude=100.0, tool_mass=5.0, duration=0.2),
    "exposure": lambda: hte_sweep.exposure(_simulate()),
    "impedance": lambda: hte_sweep.impedance([MODEL1], ["z"], [10.0, 100.0]),
    "transmissibility": lambda: hte_sweep.transmissibility(
        [MODEL2], ["z"], [31.5, 100.0], glove={"soft": {"stiffness": 5e4, "damping": 50.0}}
    ),
}


def check_provenance(ds: xr.Dataset) -> None:
    assert ds.attrs["Conventions"] == "CF-1.10"
    assert ds.attrs["title"].startswith("hte-sweep ")
    assert ds.attrs["hte_sweep_version"] == hte_sweep.__version__
    assert datetime.fromisoformat(ds.attrs["created"]).tzinfo is not None


@pytest.mark.parametrize("output", OUTPUTS)
def test_every_returned_dataset_carries_conventions_and_provenance(output):
    check_provenance(OUTPUTS[output]())


@pytest.mark.slow
def test_the_trace_command_writes_them(write_config, tmp_path):
    config = write_config(duration=0.2)
    at = ["--at", f"model={MODEL2}", "direction=z", "frequency=80", "amplitude=250", "tool_mass=6"]
    result = CliRunner().invoke(main, ["trace", str(config), *at, "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    (store,) = tmp_path.glob("*.zarr")
    check_provenance(xr.open_zarr(store))


def _text_coords(ds) -> dict:
    return {name: c.dtype for name, c in ds.coords.items() if c.dtype.kind in "OUT"}


def _derived():
    ds = _simulate()
    return {
        "dk": hte_sweep.dk(ds).to_dataset(name="dk"),
        "energy_with_sums": hte_sweep.energy_with_sums(ds).to_dataset(),
        "compare": hte_sweep.compare(ds, ds).differences,
    }


@pytest.mark.parametrize("output", [*OUTPUTS, "dk", "energy_with_sums", "compare"])
def test_every_text_coordinate_is_of_one_dtype(output):
    ds = OUTPUTS[output]() if output in OUTPUTS else _derived()[output]
    found = _text_coords(ds)
    assert found, "no text coordinate to check"
    assert all(dtype == np.dtypes.StringDType() for dtype in found.values()), found


def test_a_store_reads_back_the_dtype_of_its_dataset(write_config, tmp_path):
    config = write_config(duration=0.2, integrator="harmonic")
    stored = hte_sweep.run(config, progress=False)
    fresh = hte_sweep.simulate(
        list(stored.model.values),
        list(stored.direction.values),
        list(stored.frequency.values),
        list(stored.amplitude.values),
        list(stored.tool_mass.values),
        duration=0.2,
        integrator="harmonic",
    )
    fresh = with_grid_dims(fresh)  # the forcing, one waveform, as the store has it
    assert _text_coords(stored) == _text_coords(fresh)
    for name in _text_coords(fresh):
        assert stored[name].values.tolist() == fresh[name].values.tolist()
