import numpy as np
import pytest

from hte_sweep.study.cases import Grid
from hte_sweep.study.models import builtin_library

MODEL1 = "iso10068_2012_model1"
MODEL2 = "iso10068_2012_model2"
SEED = dict(models=(MODEL1, MODEL2), directions=("x", "y", "z"), frequency=[30.0], amplitude=[200.0], tool_mass=[5.0])


@pytest.fixture(scope="session")
def lib():
    return builtin_library()


@pytest.fixture(scope="session")
def seed_cases():
    return Grid(**SEED).cases()


def max_rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    mask = np.isfinite(b) & (b != 0)
    return float(np.max(np.abs(a[mask] - b[mask]) / np.abs(b[mask])))


@pytest.fixture(scope="session")
def dask_scheduler():
    """Address of one local dask cluster (2 worker processes) shared by the sweep tests."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0") as cluster:
        yield cluster.scheduler_address


TINY_SWEEP = dict(
    models=[MODEL1, MODEL2],
    directions=["x", "z"],
    frequency=[20.0, 80.0],
    amplitude=[100.0, 250.0],
    tool_mass=[2.0, 6.0],
    duration=0.5,
)


@pytest.fixture
def write_config(tmp_path):
    """``write_config(name="tiny", **keys)``: a sweep config file (TINY_SWEEP with ``keys``) in tmp_path;
    a key given as None is left out."""
    import yaml

    def write(name="tiny", **keys):
        data = {
            k: v for k, v in {**TINY_SWEEP, "output": str(tmp_path / f"{name}.zarr"), **keys}.items() if v is not None
        }
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        return path

    return write


@pytest.fixture(scope="session")
def killable_reference(tmp_path_factory):
    """The store of an uninterrupted ``hte-sweep run`` of the reliability tests' sweep on the
    default local cluster: what every interrupted, resumed or differently run one must equal."""
    from .reliability import KILLABLE_NAME, run_sweep, write_killable_config

    directory = tmp_path_factory.mktemp("reference")
    store = directory / f"{KILLABLE_NAME}.zarr"
    code, out, err = run_sweep("run", write_killable_config(directory), "--out", store)
    assert code == 0 and "done: 48 cases;" in out, (out, err)
    return store
