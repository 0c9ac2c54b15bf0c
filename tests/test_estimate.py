"""What ``hte-sweep validate`` prints: a run time estimated from a calibration on this machine, and
planning that holds one value per case in memory nowhere, so that huge grids validate quickly."""

import time
import tracemalloc

import numpy as np
import pytest
from click.testing import CliRunner

from hte_sweep.cli import main
from hte_sweep.results.compute import compute
from hte_sweep.study.config import parse
from hte_sweep.sweep.estimate import (
    CLUSTER_START_SECONDS,
    IN_PROCESS_START_SECONDS,
    Calibration,
    batch_seconds,
    calibrate,
    estimate,
)
from hte_sweep.sweep.runner import make_plan

from .conftest import MODEL1, MODEL2

# Two cases of many fine steps, of two kernels (2 and 3 points): each runs alone in a tile of 8.
FINE = f"""
models: [{MODEL1}, {MODEL2}]
directions: [z]
frequency: 30
amplitude: 200
tool_mass: 5
duration: 2
dt: 1.0e-5
integrator: exact
"""


@pytest.mark.slow
def test_the_estimate_is_calibrated_against_the_kernels_as_they_run(tmp_path):
    sweep = parse(FINE + f"output: {tmp_path / 'fine.zarr'}\n", name="fine")
    sweep_plan = make_plan(sweep, True)
    calibration = calibrate(sweep, sweep_plan)
    assert set(calibration.tile_step_seconds) == {(2, 1, "sines1"), (3, 2, "sines1")}
    estimated = float(batch_seconds(sweep, sweep_plan, calibration).sum())
    compute(sweep.study, threads=1)  # warm
    started = time.perf_counter()
    compute(sweep.study, threads=1)
    measured = time.perf_counter() - started
    # A per-case-step figure (7 ns per point) would give a sixth of it: a lone case pays for 8 lanes.
    assert measured / 2.5 < estimated < measured * 2.5, (estimated, measured)


@pytest.mark.slow
def test_validate_says_how_the_estimate_was_made(tmp_path):
    config = tmp_path / "fine.yaml"
    config.write_text(FINE + f"output: {tmp_path / 'fine.zarr'}\n")
    result = CliRunner().invoke(main, ["validate", str(config)])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[3].startswith("  kernels: 2 kernels ") and " in " in lines[3]
    assert lines[4].startswith("  estimated from a calibration run on this machine: ")
    assert (
        "ns per case-step (2 points)" in lines[4] and "ns per case-step (3 points) in full tiles of 8 cases" in lines[4]
    )
    assert "per batch written" in lines[4]
    assert not (tmp_path / "fine.zarr").exists()


def test_the_estimate_counts_tiles_not_cases_and_the_largest_batch():
    sweep = parse(FINE, name="fine")
    sweep_plan = make_plan(sweep, True)
    one = Calibration(
        tile_step_seconds={(2, 1, "sines1"): 1e-7, (3, 2, "sines1"): 1e-7}, case_seconds=0.0, batch_write_seconds=0.0
    )
    steps = sweep.study.steps.ravel()
    assert np.allclose(batch_seconds(sweep, sweep_plan, one).sum(), 1e-7 * steps.sum())  # two tiles of one case
    e = estimate(sweep, sweep_plan, one)
    assert e.largest_batch == e.compute  # one batch: the second worker idles
    # A sweep this small runs on the in-process cluster, which starts faster than worker processes.
    assert np.isclose(e.wall - IN_PROCESS_START_SECONDS, e.compute)
    sized = parse(FINE + "cluster: {workers: 2}\n", name="fine")
    assert np.isclose(estimate(sized, sweep_plan, one).wall - CLUSTER_START_SECONDS, e.compute)


@pytest.mark.slow
def test_planning_a_huge_grid_holds_no_value_per_case():
    # 3 million cases; one int64 per case would be 24 MB.
    sweep = parse(
        f"""
models: [{MODEL1}, {MODEL2}]
directions: [x, y, z]
frequency: {{start: 10, stop: 500, num: 250}}
amplitude: {{start: 1, stop: 400, num: 1000}}
tool_mass: [2, 6]
duration: 300
""",
        name="huge",
    )
    assert sweep.grid.size == 3_000_000
    calibration = Calibration(
        tile_step_seconds={(2, 1, "sines1"): 1e-7, (3, 2, "sines1"): 1e-7}, case_seconds=1e-5, batch_write_seconds=0.03
    )
    tracemalloc.start()
    try:
        sweep_plan = make_plan(sweep, True)
        e = estimate(sweep, sweep_plan, calibration)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert e.wall > 0 and len(sweep_plan.batches) > 1000
    assert peak < 8e6, f"{peak / 1e6:.0f} MB"


@pytest.mark.parametrize("directions", [["z"], ["x", "z"]])
def test_the_index_stage_counts_every_analysis_the_indices_make(directions):
    """The estimate's count of Sobol analyses is that of the outputs the analysis forms, per direction
    (with their total) and grid point."""
    from hte_sweep.analysis.sobol import outputs
    from hte_sweep.results.dataset import template
    from hte_sweep.sweep.estimate import index_stage_cost

    text = (
        f"models: [{MODEL1}, {MODEL2}]\ndirections: [{', '.join(directions)}]\nfrequency: [30, 40]\n"
        "amplitude: 200\ntool_mass: 5\nduration: 1\nintegrator: harmonic\n"
        f"sensitivity: {{samples: 16, parameters: {{{MODEL1}:z:k2: [0.8, 1.2], {MODEL2}:z:k4: [0.8, 1.2]}}}}\n"
    )
    sweep = parse(text, name="s")
    count, seconds = index_stage_cost(sweep)
    found = outputs(template(sweep.grid, sweep.n_point, {}, chunks={}), sweep.sensitivity)
    assert count == sum(int(np.prod(v.shape[:-1])) for v, _, _ in found.values()) and seconds > 0
