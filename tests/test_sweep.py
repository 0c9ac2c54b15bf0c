"""Sweeps on dask: batch plans, bitwise equality with simulate, amplitude scaling, resume, refusal."""

import signal
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import zarr
from click.testing import CliRunner

from hte_sweep import simulate
from hte_sweep.cli import main
from hte_sweep.results.variables import STATUS_NOT_COMPUTED, VARIABLES
from hte_sweep.study.cases import GRID_DIMS, Grid, with_grid_dims
from hte_sweep.study.config import load
from hte_sweep.sweep import runner as sweeps
from hte_sweep.sweep.plan import plan

from .conftest import TINY_SWEEP
from .reliability import HTE_SWEEP, StopAfter, batches_done, run_sweep, started, values_of_batches, wait_until

REPO = Path(__file__).resolve().parents[1]
ENERGIES = ("energy", "energy_point", "input_energy", "work", "dissipated", "stored_energy")


def quiet(_message):
    pass


def run(config, scheduler, **options):
    return sweeps.run_sweep(load(config), scheduler=scheduler, echo=quiet, **options)


def reference(**keys) -> xr.Dataset:
    """``simulate`` of TINY_SWEEP with ``keys``: the in-process result a sweep must reproduce."""
    return with_grid_dims(simulate(**{**TINY_SWEEP, **keys}))  # every grid dim, as a store


def assert_bitwise(store_path, expected: xr.Dataset):
    got = xr.open_zarr(store_path)
    for dim in GRID_DIMS:
        np.testing.assert_array_equal(got[dim].values, expected[dim].values)
    for name in VARIABLES:
        a, b = got[name].values, expected[name].values
        assert got[name].dims == expected[name].dims and a.dtype == b.dtype
        assert a.tobytes() == b.tobytes(), f"{name} differs"


def files(path: Path) -> dict[str, tuple[int, int]]:
    """Relative path -> (mtime_ns, size) of every file under ``path``."""
    return {str(f.relative_to(path)): (f.stat().st_mtime_ns, f.stat().st_size) for f in path.rglob("*") if f.is_file()}


# --- plans -------------------------------------------------------------------------


@pytest.mark.parametrize("batch_size", [1, 40, 256, 10**6])
def test_batches_tile_the_grid_in_chunk_aligned_boxes_of_bounded_work(batch_size):
    sweep = load(REPO / "configs" / "grid.yaml")
    grid, steps = sweep.grid, sweep.steps
    p = plan(grid, steps, batch_size, amplitude_scaling=True)
    target = steps.sum() * batch_size / grid.size
    cover = np.zeros(grid.shape, dtype=int)
    for n, b in enumerate(p.batches):
        assert b.index == n
        region = tuple(b.region().values())
        cover[region] += 1
        for dim, lo, hi, size in zip(GRID_DIMS, b.start, b.stop, grid.shape):
            assert lo % p.chunks[dim] == 0 and (hi % p.chunks[dim] == 0 or hi == size)
        one_chunk = all(hi - lo <= p.chunks[d] for d, lo, hi in zip(GRID_DIMS, b.start, b.stop))
        assert steps[region].sum() <= target or one_chunk
        assert b.work * grid.shape[GRID_DIMS.index("amplitude")] == steps[region].sum()  # one amplitude of four runs
    assert (cover == 1).all()
    unscaled = plan(grid, steps, batch_size, amplitude_scaling=False)
    assert [(b.start, b.stop) for b in unscaled.batches] == [(b.start, b.stop) for b in p.batches]
    assert unscaled.work == steps.sum() == 4 * p.work


def test_many_tool_masses_are_split_into_chunks():
    grid = Grid(["m"], ["z"], [100.0], [1.0], np.arange(1.0, 65.0))
    p = plan(grid, np.full(grid.shape, 1000), batch_size=8, amplitude_scaling=False)
    assert p.chunks["tool_mass"] == 8
    assert [(b.start[-1], b.stop[-1]) for b in p.batches] == [(k, k + 8) for k in range(0, 64, 8)]


# --- runs on the shared cluster -----------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("batch_size", [1, 1000])
def test_sweep_equals_simulate_bitwise(write_config, dask_scheduler, batch_size):
    config = write_config(batch_size=batch_size)
    summary = run(config, dask_scheduler, amplitude_scaling=False)
    assert not summary.interrupted and summary.cases_done == 32
    assert_bitwise(load(config).output, reference())


@pytest.mark.slow
def test_amplitude_scaling_agrees_with_running_every_amplitude(write_config, dask_scheduler):
    amplitudes = [0.0, 100.0, 250.0, 400.0]
    scaled = run(write_config("scaled", amplitude=amplitudes), dask_scheduler)
    full = run(write_config("full", amplitude=amplitudes), dask_scheduler, amplitude_scaling=False)
    assert 4 * scaled.work == full.work
    a, b = xr.open_zarr(scaled.output).load(), xr.open_zarr(full.output).load()
    for name in ENERGIES:
        x, y = a[name].values, b[name].values
        # No force, no energy (NaN pads model 1's missing third point in both).
        x, y = x.squeeze(2), y.squeeze(2)  # the one forcing
        assert np.nanmax(np.abs(x[:, :, :, 0])) == 0 and np.array_equal(x[:, :, :, 0], y[:, :, :, 0], equal_nan=True)
        assert x[:, :, :, 1].tobytes() == y[:, :, :, 1].tobytes()  # the reference amplitude is run as is
        finite = np.isfinite(y) & (y != 0)
        assert np.array_equal(np.isfinite(x), np.isfinite(y))
        assert np.max(np.abs(x[finite] - y[finite]) / np.abs(y[finite])) < 1e-12, name
    assert a.dt.values.tobytes() == b.dt.values.tobytes()
    assert a.status.values.tobytes() == b.status.values.tobytes()
    np.testing.assert_allclose(a.balance_residual.values, b.balance_residual.values, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_resume_after_interrupt_equals_an_uninterrupted_run(write_config, dask_scheduler):
    whole = run(write_config("whole", batch_size=2), dask_scheduler)
    config = write_config("resumed", batch_size=2)
    sweep = load(config)
    sweep_plan = sweeps.make_plan(sweep, True)
    n_batches = len(sweep_plan.batches)
    stopped = run(config, dask_scheduler, progress=StopAfter(2))
    assert stopped.interrupted and 0 < stopped.cases_done < 32
    done = zarr.open_array(sweep.output / "sweep" / "batch_done", mode="r")[:]
    assert done.sum() == 2 and len(done) == n_batches
    part = xr.open_zarr(sweep.output)
    assert int((part.status != STATUS_NOT_COMPUTED).sum()) == stopped.cases_done
    assert bool(part.energy.where(part.status == STATUS_NOT_COMPUTED).isnull().all())
    chunks_before = values_of_batches(sweep.output, sweep_plan, np.flatnonzero(done))
    assert chunks_before

    resumed = run(config, dask_scheduler)
    assert not resumed.interrupted and resumed.cases_done == 32
    assert resumed.cases_before == stopped.cases_done
    assert resumed.work + stopped.work == whole.work  # nothing done twice
    # Finished work is kept byte for byte (its shards are rewritten with the other batches).
    assert values_of_batches(sweep.output, sweep_plan, np.flatnonzero(done)) == chunks_before
    after = files(sweep.output)
    assert_bitwise(sweep.output, xr.open_zarr(whole.output).load())
    again = run(config, dask_scheduler)
    assert again.work == 0 and again.cases_done == 32 and files(sweep.output) == after


@pytest.mark.slow
def test_store_of_another_config_is_refused_and_kept(write_config, dask_scheduler):
    first = run(write_config("study"), dask_scheduler)
    before = files(first.output)
    other = write_config("other", duration=1.0, output=str(first.output))
    with pytest.raises(
        ValueError,
        match=r"^output: .* holds results of a different config "
        r"\(differs in: duration\); use overwrite to replace it or out for "
        r"another store$",
    ):
        run(other, dask_scheduler)
    result = CliRunner().invoke(main, ["run", str(other), "--scheduler", dask_scheduler])
    assert result.exit_code == 2
    assert result.stderr.startswith("error: output: ") and result.stderr.count("\n") == 1
    assert result.stderr.endswith("; use --overwrite to replace it or --out for another store\n")
    # where it runs is not what it computes: the store of "study" resumes with other workers
    assert run(write_config("study", cluster={"workers": 1}), dask_scheduler).work == 0
    validated = CliRunner().invoke(main, ["validate", str(other)])
    assert validated.exit_code == 0, validated.output
    assert (
        f"output: {first.output} (holds results of a different config (differs in: duration): run refuses "
        "it without --overwrite)" in validated.stdout
    )
    with pytest.raises(ValueError, match=r"^output: .* was made with amplitude scaling"):
        run(write_config("study"), dask_scheduler, amplitude_scaling=False)
    assert files(first.output) == before

    replaced = run(other, dask_scheduler, overwrite=True, amplitude_scaling=False)
    assert replaced.cases_before == 0 and replaced.cases_done == 32
    assert_bitwise(replaced.output, reference(duration=1.0))


def test_foreign_directory_is_never_replaced(write_config, dask_scheduler, tmp_path):
    foreign = tmp_path / "notes"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("mine")
    config = write_config(output=str(foreign))
    for overwrite in (False, True):
        with pytest.raises(ValueError, match=r"^output: .* is not an hte-sweep store"):
            run(config, dask_scheduler, overwrite=overwrite)
    assert (foreign / "keep.txt").read_text() == "mine"


# --- the command line with its own local cluster -------------------------------------


@pytest.mark.slow
def test_ctrl_c_stops_the_run_and_the_same_command_resumes(write_config, tmp_path):
    # Long enough (a few seconds on one worker, in several batches) to press Ctrl-C in the middle.
    config = write_config(
        "cli", frequency=[20.0, 80.0, 160.0], amplitude=[200.0], duration=10.0, batch_size=3, cluster={"workers": 1}
    )
    sweep = load(config)
    sweep_plan = sweeps.make_plan(sweep, True)
    n_batches = len(sweep_plan.batches)
    with started(HTE_SWEEP + ("run", config), sigint_default=True) as run:
        wait_until(lambda: batches_done(sweep.output).sum() >= 1, run, what="the first batch")
        pressed = time.monotonic()
        run.signal_group(signal.SIGINT)  # as a shell's Ctrl-C: to the whole process group
        code, out, err = run.finish(60)
        stopped_in = time.monotonic() - pressed
    assert code == 130, err
    assert "dashboard http" in out
    assert "Traceback" not in err
    assert stopped_in < 15
    done = np.flatnonzero(batches_done(sweep.output))
    assert 1 <= done.size < n_batches
    # It says how many cases are done: those of the batches recorded, all of them in the store.
    n_cases = sum(sweep_plan.batches[i].n_cases for i in done)
    assert f"interrupted: {n_cases} of 24 cases; " in err and "run the same command again to resume" in err
    assert int((xr.open_zarr(sweep.output).status != STATUS_NOT_COMPUTED).sum()) == n_cases  # no batch half written
    finished_chunks = values_of_batches(sweep.output, sweep_plan, done)

    code, out, err = run_sweep("run", config)
    assert code == 0, err
    assert f"resuming: {done.size} of {n_batches} batches ({n_cases} cases) already done" in out
    assert f"done: 24 cases ({n_cases} done before this run); " in out
    assert values_of_batches(sweep.output, sweep_plan, done) == finished_chunks
    assert_bitwise(sweep.output, reference(frequency=[20.0, 80.0, 160.0], amplitude=[200.0], duration=10.0))


# --- nothing is touched before everything that can fail has been done ------------------


@pytest.mark.slow
def test_overwrite_touches_the_old_store_only_once_kernels_and_the_cluster_are_ready(
    write_config, dask_scheduler, monkeypatch
):
    from hte_sweep.engine.kernels import codegen
    from hte_sweep.engine.kernels.codegen import KernelSourceError

    first = run(write_config("study"), dask_scheduler)
    before = files(first.output)
    other = write_config("other", duration=1.0, output=str(first.output))

    def broken(*args, **kwargs):
        raise KernelSourceError("integrator rk4: 'u9' in line 'u10 = u9' is neither a row, ...")

    monkeypatch.setattr(codegen, "source", broken)  # as a kernel that fails to generate would
    with pytest.raises(KernelSourceError):
        run(other, dask_scheduler, overwrite=True)
    assert files(first.output) == before
    monkeypatch.undo()
    monkeypatch.setattr(sweeps, "CONNECT_SECONDS", 3)
    with pytest.raises(ValueError, match=r"^scheduler: cannot connect to a dask scheduler at 'tcp://127.0.0.1:9'"):
        run(other, "tcp://127.0.0.1:9", overwrite=True)  # nothing listens on port 9 (discard)
    assert files(first.output) == before
    assert not list(first.output.parent.glob(".*"))  # no lock or layout left beside it


def test_overwrite_through_a_symbolic_link_replaces_the_store_it_points_to(write_config, dask_scheduler, tmp_path):
    real = run(write_config("study"), dask_scheduler).output
    link = tmp_path / "link.zarr"
    link.symlink_to(real.name)
    other = write_config("other", duration=1.0, output=str(link))
    result = CliRunner().invoke(
        main, ["run", str(other), "--scheduler", dask_scheduler, "--overwrite", "--no-amplitude-scaling"]
    )
    assert result.exit_code == 0, result.output
    assert link.is_symlink() and link.resolve() == real.resolve()
    assert_bitwise(real, reference(duration=1.0))
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


@pytest.mark.slow
def test_sigterm_stops_the_run_as_ctrl_c_does(write_config):
    config = write_config(
        "term", frequency=[20.0, 80.0, 160.0], amplitude=[200.0], duration=10.0, batch_size=3, cluster={"workers": 1}
    )
    sweep = load(config)
    sweep_plan = sweeps.make_plan(sweep, True)
    with started(HTE_SWEEP + ("run", config)) as run:
        wait_until(lambda: batches_done(sweep.output).sum() >= 1, run, what="the first batch")
        run.signal_group(signal.SIGTERM)  # as a batch system ends a job: to the whole process group
        code, out, err = run.finish(60)
    assert code == 143, err
    assert "Traceback" not in err and "leaked" not in err, err
    done = np.flatnonzero(batches_done(sweep.output))
    n_cases = sum(sweep_plan.batches[i].n_cases for i in done)
    assert f"terminated (SIGTERM): {n_cases} of 24 cases; " in err and "run the same command again to resume" in err
    code, out, err = run_sweep("run", config)
    assert code == 0, err
    assert f"done: 24 cases ({n_cases} done before this run); " in out
    assert_bitwise(sweep.output, reference(frequency=[20.0, 80.0, 160.0], amplitude=[200.0], duration=10.0))


# --- the local cluster a run starts ------------------------------------------------------


@pytest.mark.slow
def test_a_small_sweep_runs_on_threads_in_process_and_gives_the_same_store(write_config):
    small = write_config("small")
    code, out, err = run_sweep("run", small)
    assert code == 0, err
    assert "running on a local in-process cluster of 1 worker x 2 threads; dashboard http://127.0.0.1:" in out
    sized = write_config("sized", cluster={"workers": 2})
    code, out, err = run_sweep("run", sized)
    assert code == 0, err
    assert "running on a local cluster of 2 workers x 1 thread; dashboard http://127.0.0.1:" in out
    a, b = (xr.open_zarr(p, chunks=None).load() for p in (load(small).output, load(sized).output))
    for name in VARIABLES:
        np.testing.assert_array_equal(a[name].values, b[name].values)


@pytest.mark.slow
def test_the_cluster_follows_the_expected_work_and_the_config(write_config):
    sweep = load(write_config())
    assert sweeps.local_cluster_shape(sweep, sweeps.IN_PROCESS_WORK) == (1, 2, False)
    assert sweeps.local_cluster_shape(sweep, sweeps.IN_PROCESS_WORK + 1) == (2, 1, True)
    sized = load(write_config("sized", cluster={"threads_per_worker": 1}))
    assert sweeps.local_cluster_shape(sized, 1) == (2, 1, True)
