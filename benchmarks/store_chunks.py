"""A sweep store's chunks: those of the plan (a frequency's amplitudes and tool masses, some hundreds of
bytes) against the store's own, of about 1 MB (``hte_sweep.store.layout.CHUNK_BYTES``).

Lays out the store of a grid of 148,800 cases (2 models x 3 directions x 31 frequencies x 20
amplitudes x 40 tool masses) in each layout, writes every batch of a plan of small batches in
groups, as the runner does, and reads it back: every variable whole, with zarr, and one grid point
of the energies, with xarray. Side by side in one run; prints the times and the ratios.

    python benchmarks/store_chunks.py        # about a minute
"""

import math
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr
import zarr

sys.path.insert(0, str(Path(__file__).parent))
from benchmarks.zarr_write import LARGE_GRID, N_POINT, synthetic_results

from hte_sweep.results.dataset import dataset_attrs, to_dataset
from hte_sweep.results.variables import VARIABLES
from hte_sweep.store import batches as store_batches
from hte_sweep.store import layout as store_layout
from hte_sweep.sweep import plan as batches

BATCH_SIZE = 64  # cases of a batch: a grid of long runs travels in small batches
WRITES = 64  # batches written together, as finished batches are


def cpu() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines() if Path("/proc/cpuinfo").exists() else ():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def one_layout(path: Path, chunk_bytes: int, plan, per_batch) -> dict[str, float]:
    store_layout.CHUNK_BYTES = chunk_bytes
    attrs = dataset_attrs("rk4", 300.0, LARGE_GRID, config_hash="benchmark")

    def write():
        store_layout.layout(path, LARGE_GRID, N_POINT, attrs, plan.chunks, len(plan.batches))
        items = list(zip(plan.batches, per_batch))
        for at in range(0, len(items), WRITES):
            store_batches.write_batches(path, items[at : at + WRITES])

    out = {"write": timed(write)}
    chunks = zarr.open_array(path, path="energy_point", mode="r").chunks
    out["chunk_bytes"] = math.prod(chunks) * 8
    out["read_all"] = timed(lambda: [np.asarray(zarr.open_array(path, path=n, mode="r")[...]) for n in VARIABLES])
    ds = store_layout.open_results(path)
    out["read_point"] = timed(lambda: ds.energy.sel(frequency=ds.frequency[15], amplitude=ds.amplitude[5]).values)
    return out


def main():
    results = synthetic_results(LARGE_GRID, N_POINT)
    dataset = to_dataset(LARGE_GRID, results, dataset_attrs("rk4", 300.0, LARGE_GRID))
    plan = batches.plan(LARGE_GRID, np.ones(LARGE_GRID.shape, dtype=np.int64), BATCH_SIZE, amplitude_scaling=False)
    per_batch = [{n: dataset[n].isel(b.region()).values for n in VARIABLES} for b in plan.batches]
    default = store_layout.CHUNK_BYTES
    tmp = Path(tempfile.mkdtemp())
    try:
        plan_chunks = one_layout(tmp / "plan.zarr", 1, plan, per_batch)
        own = one_layout(tmp / "own.zarr", default, plan, per_batch)
        same = all(
            np.array_equal(
                np.asarray(zarr.open_array(tmp / "plan.zarr", path=n, mode="r")[...]),
                np.asarray(zarr.open_array(tmp / "own.zarr", path=n, mode="r")[...]),
                equal_nan=np.dtype(VARIABLES[n].dtype).kind == "f",
            )
            for n in VARIABLES
        )
        assert same and xr.open_zarr(tmp / "own.zarr").status.min() == 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"CPU: {cpu()}; {LARGE_GRID.size:,} cases in {len(plan.batches):,} batches, written {WRITES} at a time")
    print(f"{'':>24}{'plan chunks':>14}{'1 MB chunks':>14}{'ratio':>8}")
    print(f"{'energy_point chunk [B]':>24}{plan_chunks['chunk_bytes']:>14,.0f}{own['chunk_bytes']:>14,.0f}")
    for key, label in (
        ("write", "layout + writes [s]"),
        ("read_all", "read every array [s]"),
        ("read_point", "read one point [s]"),
    ):
        ratio = plan_chunks[key] / own[key]
        print(f"{label:>24}{plan_chunks[key]:>14.3f}{own[key]:>14.3f}{ratio:>8.2f}")
    print("the two stores hold the same values")


if __name__ == "__main__":
    main()
