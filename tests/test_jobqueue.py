"""Scale-out as README's dask-jobqueue recipe does it: a SLURMCluster's job script, and runs on a remote scheduler."""

import os
import shlex
import signal
import subprocess

import numpy as np
import pytest
import yaml

import hte_sweep
from hte_sweep.study.cases import with_grid_dims

from .test_runs import SMALL

jobqueue = pytest.importorskip("dask_jobqueue")


@pytest.fixture
def slurm_cluster():
    """A SLURMCluster as the recipe makes it; nothing is submitted (that needs sbatch), so only its
    scheduler runs, here."""
    try:
        cluster = jobqueue.SLURMCluster(
            cores=2,
            processes=1,
            memory="4GB",
            walltime="00:10:00",
            scheduler_options={"host": "127.0.0.1", "dashboard_address": "127.0.0.1:0"},
        )
    except Exception as exc:  # a site configuration that needs what this machine lacks
        pytest.skip(f"SLURMCluster cannot be made here: {type(exc).__name__}: {exc}")
    with cluster:
        yield cluster


def worker_command(job_script: str) -> str:
    """The job script's command: what SLURM runs in each job once it starts."""
    return [line for line in job_script.splitlines() if line.strip() and not line.startswith("#")][-1]


def test_the_job_script_starts_a_worker_of_the_clusters_scheduler(slurm_cluster):
    script = slurm_cluster.job_script()
    assert "#SBATCH --cpus-per-task=2" in script and "#SBATCH -t 00:10:00" in script
    words = shlex.split(worker_command(script))
    assert words[1:3] == ["-m", "distributed.cli.dask_worker"]
    assert words[3] == slurm_cluster.scheduler_address
    assert words[words.index("--nthreads") + 1] == "2"


@pytest.mark.slow
def test_a_sweep_runs_on_the_worker_of_the_job_script(slurm_cluster, tmp_path):
    """The job script's command, run here as SLURM would run it in a job, joins the cluster; the sweep
    then runs on the cluster's client, and ``hte-sweep run --scheduler`` on its address."""
    from click.testing import CliRunner
    from distributed import Client

    from hte_sweep.cli import main

    worker = subprocess.Popen(
        worker_command(slurm_cluster.job_script()),
        shell=True,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        with Client(slurm_cluster) as client:
            client.wait_for_workers(1, timeout=120)
            ds = hte_sweep.run(SMALL, tmp_path / "slurm.zarr", client=client, progress=False)
            assert (ds.status.values == 0).all()
            (worker_info,) = client.scheduler_info()["workers"].values()
            assert worker_info["nthreads"] == 2
            assert set(client.run(os.getpid).values()) - {os.getpid()}  # the job's own process
        config = tmp_path / "slurm.yaml"
        config.write_text(yaml.safe_dump(SMALL))
        address = slurm_cluster.scheduler_address
        result = CliRunner().invoke(
            main, ["run", str(config), "--out", str(tmp_path / "cli.zarr"), "--scheduler", address]
        )
        assert result.exit_code == 0, result.output
        assert f"running on a scheduler {address}" in result.output and "done: 8 cases;" in result.output
    finally:
        os.killpg(worker.pid, signal.SIGTERM)
        worker.wait(timeout=60)


@pytest.mark.slow
def test_run_on_a_client_of_a_scheduler_in_other_processes(dask_scheduler, tmp_path):
    """The client of an external scheduler (the shared test cluster: worker processes of their own),
    as ``Client(cluster)`` of a jobqueue cluster is."""
    from distributed import Client

    expected = with_grid_dims(hte_sweep.simulate(**SMALL))  # every grid dim, as a store
    with Client(dask_scheduler) as client:
        ds = hte_sweep.run(SMALL, tmp_path / "remote.zarr", client=client, progress=False)
        np.testing.assert_allclose(ds.energy.values, expected.energy.values, rtol=1e-12, atol=0)
        assert client.status == "running"
