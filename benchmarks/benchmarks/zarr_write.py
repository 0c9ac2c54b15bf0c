"""Writing a large result to zarr: a whole dataset at once, and batch by batch as a sweep does."""

import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np
import xarray as xr
import zarr
from zarr.errors import UnstableSpecificationWarning

from hte_sweep.results.dataset import dataset_attrs, to_dataset
from hte_sweep.results.variables import VARIABLES
from hte_sweep.study.cases import Grid

from .end_to_end import sweep_engine

# 2 models x 3 directions x 31 frequencies (log-spaced, 1 Hz - 1 kHz) x 20
# amplitudes x 40 tool masses = 148,800 cases, about 22 MB of results.
LARGE_GRID = Grid(
    ("iso10068_2012_model1", "iso10068_2012_model2"),
    ("x", "y", "z"),
    np.geomspace(1.0, 1000.0, 31),
    np.linspace(10, 400, 20),
    np.linspace(0.5, 20, 40),
)
N_POINT = 3
# Cases per batch of the batch-by-batch write: a large grid is run with large batches.
BATCH_SIZE = 4096


def synthetic_results(grid: Grid, n_point: int) -> dict[str, np.ndarray]:
    """Reproducible random results in the schema's shapes, with full 53-bit mantissas as
    computed energies have (so they compress about as little)."""
    rng = np.random.default_rng(10068)
    n = grid.size
    res = {name: rng.lognormal(0.0, 3.0, n) for name in ("input_energy", "work", "dissipated")}
    res["stored_energy"] = rng.lognormal(-3.0, 2.0, n)
    res["balance_residual"] = rng.normal(0.0, 1e-8, n)
    res["dt"] = 1.0 / (128 * grid.cases().frequency)
    res["simulated_time"] = np.minimum(300.0, rng.uniform(3.0, 25.0, n))
    res["energy_point"] = rng.lognormal(0.0, 3.0, (n, 3, n_point))
    res["energy_point"][grid.cases().model == grid.models[0], :, 2:] = np.nan  # model 1 has two points
    res["energy"] = np.nansum(res["energy_point"], axis=-1)
    res["status"] = np.zeros(n, dtype=np.int8)
    for name, var in VARIABLES.items():  # the other per-case measures, whatever the registry holds
        if name not in res and not var.dims:
            res[name] = rng.lognormal(0.0, 2.0, n).astype(var.dtype)
    return res


def require_stored(path: Path, expected: xr.Dataset) -> None:
    """Every variable read back with zarr itself equals what was written, bit for bit."""
    root = zarr.open_group(path, mode="r")
    for name in VARIABLES:
        got = np.asarray(root[name][...])
        if not np.array_equal(got, expected[name].values, equal_nan=got.dtype.kind == "f"):
            raise AssertionError(f"zarr write: {name} read back differs from what was written")


class LargeResultToZarr:
    number = 1
    repeat = (1, 5, 30.0)
    warmup_time = 0

    def setup(self):
        self.dataset = to_dataset(
            LARGE_GRID, synthetic_results(LARGE_GRID, N_POINT), dataset_attrs("rk4", 300.0, LARGE_GRID)
        )
        self.tmp = Path(tempfile.mkdtemp())
        self.write(self.tmp / "checked.zarr")
        require_stored(self.tmp / "checked.zarr", self.dataset)
        self.n = 0

    def teardown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def write(self, path: Path):
        with warnings.catch_warnings():
            # zarr's notes that fixed-length strings (the labels) and consolidated
            # metadata are not in the format 3 specification yet.
            warnings.simplefilter("ignore", UnstableSpecificationWarning)
            warnings.filterwarnings("ignore", message="Consolidated metadata is currently not part")
            self.dataset.to_zarr(path, mode="w", zarr_format=3, consolidated=True)

    def time_to_zarr(self):
        self.n += 1
        self.write(self.tmp / f"run{self.n}.zarr")


class LargeResultSweepStore:
    """The sweep store of the same grid: layout, then every batch written to its region."""

    number = 1
    repeat = (1, 3, 60.0)
    warmup_time = 0
    tmp = None

    def setup(self):
        sweep_engine()
        from hte_sweep.store import batches as store_batches
        from hte_sweep.store import layout as store_layout
        from hte_sweep.sweep import plan as batches

        self.store_layout, self.store_batches = store_layout, store_batches
        results = synthetic_results(LARGE_GRID, N_POINT)
        self.dataset = to_dataset(LARGE_GRID, results, dataset_attrs("rk4", 300.0, LARGE_GRID))
        # Every case the same work: the plan cuts batches of at most BATCH_SIZE cases.
        steps = np.ones(LARGE_GRID.shape, dtype=np.int64)
        self.plan = batches.plan(LARGE_GRID, steps, BATCH_SIZE, amplitude_scaling=False)
        self.batch_results = [
            {name: self.dataset[name].isel(batch.region()).values for name in VARIABLES} for batch in self.plan.batches
        ]
        self.attrs = dataset_attrs("rk4", 300.0, LARGE_GRID, config_hash="benchmark")
        self.tmp = Path(tempfile.mkdtemp())
        self.write(self.tmp / "checked.zarr")
        require_stored(self.tmp / "checked.zarr", self.dataset)
        done = np.asarray(zarr.open_group(self.tmp / "checked.zarr", mode="r")[store_layout.BATCH_DONE][...])
        if not np.all(done == 1):
            raise AssertionError("sweep store: not every batch is recorded as done")
        self.n = 0

    def teardown(self):
        if self.tmp is not None:  # asv tears down a skipped benchmark too
            shutil.rmtree(self.tmp, ignore_errors=True)

    def write(self, path: Path):
        self.store_layout.layout(path, LARGE_GRID, N_POINT, self.attrs, self.plan.chunks, len(self.plan.batches))
        for batch, results in zip(self.plan.batches, self.batch_results):
            self.store_batches.write_batch(path, batch, results)
        self.store_layout.consolidate(path)

    def time_layout_and_write_batches(self):
        self.n += 1
        self.write(self.tmp / f"run{self.n}.zarr")
