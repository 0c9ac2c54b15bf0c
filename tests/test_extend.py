"""Stores that grow: a config that only adds axis values extends its store, computing the new cases only."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import hte_sweep
from hte_sweep.errors import InputError

from .conftest import MODEL1, MODEL2

BASE = {
    "models": [MODEL1, MODEL2],
    "directions": ["x", "z"],
    "frequency": [20, 40],
    "amplitude": [100, 200],
    "tool_mass": [2, 5],
    "duration": 0.5,
    "cluster": {"workers": 1, "threads_per_worker": 1},
}


def run(config, store, **kw):
    return hte_sweep.run(dict(config), store, progress=False, **kw)


def same_bits(a: xr.Dataset, b: xr.Dataset) -> None:
    assert dict(a.sizes) == dict(b.sizes)
    for name in b.data_vars:
        assert a[name].values.tobytes() == b[name].values.tobytes(), name
    for name in b.coords:
        assert np.array_equal(a[name].values, b[name].values), name


@pytest.mark.parametrize(
    "grown",
    [
        {"frequency": [20, 40, 80]},
        pytest.param({"frequency": [10, 20, 40]}, marks=pytest.mark.slow),  # before the old values
        pytest.param({"tool_mass": [2, 5, 8]}, marks=pytest.mark.slow),
        pytest.param({"amplitude": [100, 200, 400]}, marks=pytest.mark.slow),
        pytest.param({"models": [MODEL1, MODEL2], "directions": ["x", "y", "z"]}, marks=pytest.mark.slow),
        pytest.param({"frequency": [20, 30, 40], "tool_mass": [1, 2, 5]}, marks=pytest.mark.slow),  # two axes
    ],
)
def test_an_extended_store_is_a_fresh_run_bit_for_bit_and_only_new_cases_run(tmp_path, grown, capsys):
    old_store = tmp_path / "grow.zarr"
    run(BASE, old_store)
    before = xr.open_zarr(old_store).load()
    config = {**BASE, **grown}
    extended = run(config, old_store, verbose=True).load()
    out = capsys.readouterr().out
    assert "extending" in out, out
    fresh = run(config, tmp_path / "fresh.zarr").load()
    same_bits(extended, fresh)
    # Every old case is the old store's own value; only batches holding new cases were run.
    old_values = extended.sel(
        {d: before.indexes[d] for d in ("model", "direction", "frequency", "amplitude", "tool_mass")}
    )
    same_bits(old_values, before)
    done_before = int(out.split("(")[-1].split(" done before this run")[0]) if "done before" in out else 0
    assert done_before == before.status.size, out


def test_an_extension_runs_only_the_new_cases(tmp_path):
    from hte_sweep.cli.base import SilentProgress
    from hte_sweep.study.config import parse
    from hte_sweep.sweep.runner import run_sweep

    store = tmp_path / "g.zarr"
    run(BASE, store)
    text = "\n".join(f"{k}: {v}" for k, v in {**BASE, "frequency": [20, 40, 80]}.items()) + "\n"
    quiet = dict(echo=lambda *a: None, progress=SilentProgress)
    summary = run_sweep(parse(text, name="g", out=store), **quiet)
    only_new = "\n".join(f"{k}: {v}" for k, v in {**BASE, "frequency": [80]}.items()) + "\n"
    alone = run_sweep(parse(only_new, name="n", out=tmp_path / "n.zarr"), **quiet)
    assert summary.cases_before == 32 and summary.work == alone.work  # the work of the 80 Hz cases alone


@pytest.mark.slow
def test_a_config_that_changes_more_than_axis_values_is_refused_as_before(tmp_path):
    store = tmp_path / "g.zarr"
    run(BASE, store)
    with pytest.raises(InputError, match="holds results of a different config"):
        run({**BASE, "frequency": [20, 40, 80], "duration": 1.0}, store)
    with pytest.raises(InputError, match="holds results of a different config"):
        run({**BASE, "frequency": [20]}, store)  # a value taken away
    # The reference amplitude of scaling would change (0.5 N is nearer 1 N than 100 N).
    with pytest.raises(InputError, match="holds results of a different config"):
        run({**BASE, "amplitude": [0.5, 100, 200]}, store)


@pytest.mark.slow
def test_an_extended_store_resumes_with_its_own_plan(tmp_path):
    """A batch of an extended store found not done is computed again in the batches of the plan that
    kept the old cases apart, not those of a fresh run's plan."""
    from hte_sweep.store.batches import read_state, reset_batches

    store = tmp_path / "g.zarr"
    run(BASE, store)
    config = {**BASE, "frequency": [20, 40, 80], "tool_mass": [2, 5, 8]}
    run(config, store)
    flags = read_state(store).done
    reset_batches(store, [len(flags) - 1, 0])
    resumed = run(config, store).load()
    assert read_state(store).done.all() and len(read_state(store).done) == len(flags)
    same_bits(resumed, run(config, tmp_path / "fresh.zarr").load())


@pytest.mark.slow
def test_a_release_of_the_same_numbers_resumes_and_records_itself(tmp_path, monkeypatch):
    """The config hash covers the numerics version, not the release: a store of another release of the
    same numbers resumes, and its batches say which release wrote them."""
    from hte_sweep.store.batches import batch_versions, read_state, reset_batches

    store = tmp_path / "g.zarr"
    run(BASE, store)
    n, release = len(read_state(store).done), hte_sweep.__version__
    reset_batches(store, [0])
    monkeypatch.setattr(hte_sweep, "__version__", "9.8.7")
    run(BASE, store)
    assert read_state(store).done.all()
    assert batch_versions(store) == {"9.8.7": 1} | ({release: n - 1} if n > 1 else {})
