"""Sweeps of many small batches or of very many cases: a shard is written once for all of its
batches that finished together, not once per batch, and a plan of some 10^5 batches is cut by
compiled code that gives the batches the plain cut gives."""

import time

import numpy as np
import pytest
from zarr.storage import LocalStore

from hte_sweep import simulate
from hte_sweep.study.cases import with_grid_dims
from hte_sweep.study.config import load
from hte_sweep.sweep import plan as plans
from hte_sweep.sweep import runner
from hte_sweep.sweep.runner import make_plan

from .conftest import TINY_SWEEP
from .test_sweep import assert_bitwise


def test_batches_that_finish_during_a_write_are_written_together(write_config, monkeypatch):
    # Writes made slow (as those of batches of a few cases are, beside their compute): the batches
    # that finish during one are written by the next, a shard once for all of them.
    sweep = load(write_config(batch_size=1))
    n_batches = len(make_plan(sweep, amplitude_scaling=False).batches)
    calls, shard_writes = [], []
    write_batches, set_key = runner.write_batches, LocalStore.set

    def slow_write(path, finished, key):
        calls.append(len(finished))
        time.sleep(0.5)
        write_batches(path, finished, key)

    async def counting_set(self, key, value):
        if key.startswith("energy/c/"):
            shard_writes.append(key)
        return await set_key(self, key, value)

    monkeypatch.setattr(runner, "write_batches", slow_write)
    monkeypatch.setattr(runner, "MIN_WRITES", 1)  # a sweep of a few batches: any number together
    monkeypatch.setattr(LocalStore, "set", counting_set)
    runner.run_sweep(sweep, echo=lambda _: None, amplitude_scaling=False)
    assert sum(calls) == n_batches >= 8 and len(calls) <= n_batches // 2
    assert len(shard_writes) == len(calls) * len(set(shard_writes))  # one write of each shard per call
    assert_bitwise(sweep.output, with_grid_dims(simulate(**TINY_SWEEP)))


@pytest.mark.parametrize(
    "shape, high",
    [((7,), 50), ((3, 5), 9), ((2, 3, 4, 5), 1000), ((1, 6, 1, 9, 1, 11), 3), ((4, 4, 4), 1)],  # 1: all ties
)
@pytest.mark.parametrize("share", [0.003, 0.05, 0.3, 2.0])
def test_the_compiled_cut_gives_the_boxes_of_the_plain_cut(shape, high, share, monkeypatch):
    rng = np.random.default_rng(len(shape) * 1000 + high)
    work = rng.integers(1, high + 1, shape).astype(np.int64)
    target = share * work.sum()
    monkeypatch.setattr(plans, "COMPILED_CELLS", 10**9)
    plain = plans._bisect(work, target)
    monkeypatch.setattr(plans, "COMPILED_CELLS", 0)
    compiled = plans._bisect(work, target)
    for a, b in zip(plain, compiled):
        np.testing.assert_array_equal(a, b)
    lo, hi, totals = plain
    cover = np.zeros(shape, dtype=int)
    for first, last, total in zip(lo, hi, totals):  # the boxes tile the grid, each within the target or one cell
        box = tuple(slice(a, b) for a, b in zip(first, last))
        cover[box] += 1
        assert work[box].sum() == total and (total <= target or work[box].size == 1)
    assert (cover == 1).all()
