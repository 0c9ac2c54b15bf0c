"""How many grids of a scan get a store layout that zarr refuses.

Plans each grid of the scan (both models, 1 or 3 directions, 1, 5 or 18 frequencies, 1-100 tool
masses, several batch sizes, with and without amplitude scaling), takes the chunks and shards the
store would have (``hte_sweep.store.layout.variable_blocks``) and creates each result variable's array
with them in a zarr memory store, which validates the sharding; nothing is run or written to disk.
Prints the count of grids zarr refuses and the first few.

    python benchmarks/shard_layout_scan.py        # a few seconds
"""

import itertools

import zarr

from hte_sweep.results.variables import VARIABLES, extra_sizes
from hte_sweep.store.layout import variable_blocks
from hte_sweep.study.config import parse
from hte_sweep.sweep.runner import make_plan

MODELS = "[iso10068_2012_model1, iso10068_2012_model2]"
DIRECTIONS = ("[z]", "[x, y, z]")
FREQUENCIES = ("30", "[10, 50, 100, 200, 500]", "{third_octave: [10, 500]}")
TOOL_MASSES = (1, 2, 3, 5, 7, 8, 13, 20, 50, 100)
BATCH_SIZES = (1, 8, 32, 100, 256)
AMPLITUDES = ("100", "[50, 100, 200]")


def grids():
    for directions, frequency, masses, batch_size, amplitude in itertools.product(
        DIRECTIONS, FREQUENCIES, TOOL_MASSES, BATCH_SIZES, AMPLITUDES
    ):
        mass = "3" if masses == 1 else f"{{start: 1, stop: 8, num: {masses}}}"
        yield (
            f"models: {MODELS}\ndirections: {directions}\nfrequency: {frequency}\namplitude: {amplitude}\n"
            f"tool_mass: {mass}\nduration: 1\nbatch_size: {batch_size}\n"
        )


def refusal(text: str) -> str | None:
    """zarr's error for the layout of the grid of config ``text``, None if it takes it."""
    sweep = parse(text, name="scan")
    plan = make_plan(sweep, amplitude_scaling=True)
    grid = sweep.grid
    blocks = variable_blocks(grid, sweep.n_point, plan.chunks, len(plan.batches))
    sizes = extra_sizes(sweep.n_point)
    for name, var in VARIABLES.items():
        extra = tuple(sizes[d] for d in var.dims)
        try:
            zarr.create_array(
                zarr.storage.MemoryStore(),
                shape=grid.shape + extra,
                dtype=var.dtype,
                chunks=blocks[name]["chunks"],
                shards=blocks[name]["shards"],
            )
        except ValueError as exc:
            return f"{name}: {exc}"
    return None


def main():
    texts = list(grids())
    refused = [(text, why) for text in texts if (why := refusal(text)) is not None]
    print(f"{len(refused)} of {len(texts)} grids get a layout that zarr refuses")
    for text, why in refused[:3]:
        print("---\n" + text + why)


if __name__ == "__main__":
    main()
