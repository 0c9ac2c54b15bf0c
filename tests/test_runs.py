"""``hte_sweep.run``: a sweep from a config path, text or mapping, on a given client or a scheduler, resumed."""

import numpy as np
import pytest
import xarray as xr
import yaml

import hte_sweep
from hte_sweep.study.cases import with_grid_dims
from hte_sweep.sweep import runner

from .conftest import MODEL1, MODEL2

SMALL = dict(
    models=[MODEL1, MODEL2],
    directions=["z"],
    frequency=[80.0],
    amplitude=[100.0, 250.0],
    tool_mass=[2.0, 6.0],
    duration=0.5,
    integrator="rk4",
)


@pytest.fixture(scope="module")
def client():
    """A dask client whose scheduler and worker run in this process: no process to start."""
    from distributed import Client

    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address="127.0.0.1:0") as c:
        yield c


@pytest.fixture(scope="module")
def expected():
    return hte_sweep.simulate(**SMALL)


def files(path):
    return {str(f.relative_to(path)): (f.stat().st_mtime_ns, f.stat().st_size) for f in path.rglob("*") if f.is_file()}


def assert_same_energies(ds, expected):
    assert isinstance(ds, xr.Dataset) and ds.energy.chunks is not None  # opened lazily
    assert (ds.status.values == 0).all()
    # The sweep runs one amplitude and scales it by F0^2 to the other (README, "Amplitude scaling").
    expected = with_grid_dims(expected)  # a store keeps every grid dim
    np.testing.assert_allclose(ds.energy.values, expected.energy.values, rtol=1e-12, atol=0)


def test_a_config_file_runs_on_the_given_client_which_stays_usable(tmp_path, client, expected, capsys):
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(SMALL))
    ds = hte_sweep.run(path, tmp_path / "small.zarr", client=client, progress=False)
    assert_same_energies(ds, expected)
    assert ds.attrs["config_name"] == "small"
    assert client.status == "running" and client.submit(sum, [1, 2]).result() == 3
    assert capsys.readouterr().out == ""  # quiet unless asked


def test_a_str_path_gives_the_default_store_beside_the_working_directory(tmp_path, client, expected, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "small.yaml").write_text(yaml.safe_dump(SMALL))
    ds = hte_sweep.run("configs/small.yaml", client=client, progress=False)
    assert_same_energies(ds, expected)
    assert (tmp_path / "results" / "small.zarr").is_dir()


def test_yaml_text_and_a_mapping_give_the_same_store(tmp_path, client, expected, monkeypatch, capsys):
    text = yaml.safe_dump(SMALL)
    from_text = hte_sweep.run(text, tmp_path / "text.zarr", client=client, progress=False)
    assert_same_energies(from_text, expected)
    mapping = {**SMALL, "tool_mass": (np.float64(2.0), 6)}  # tuples and numpy numbers are taken too
    from_dict = hte_sweep.run(mapping, tmp_path / "dict.zarr", client=client, verbose=True)
    assert_same_energies(from_dict, expected)
    assert from_text.attrs["config_hash"] == from_dict.attrs["config_hash"]
    out = capsys.readouterr().out
    assert "sweep: 8 cases in" in out and out.splitlines()[-1].startswith("done: 8 cases;")
    monkeypatch.chdir(tmp_path)  # a mapping's default store is results/sweep.zarr here
    hte_sweep.run(SMALL, client=client, progress=False)
    assert (tmp_path / "results" / "sweep.zarr").is_dir()


def test_a_second_call_resumes_and_computes_nothing(tmp_path, client, monkeypatch):
    store = tmp_path / "resume.zarr"
    first = hte_sweep.run(SMALL, store, client=client, progress=False)
    before = files(store)

    def no_cluster(*args, **kwargs):
        raise AssertionError("a complete store needs no cluster")

    monkeypatch.setattr(runner, "connect", no_cluster)
    again = hte_sweep.run(SMALL, store, client=client, progress=False)
    assert files(store) == before
    np.testing.assert_array_equal(again.energy.values, first.energy.values)


def test_another_config_on_the_store_is_refused_in_the_functions_words(tmp_path, client):
    store = tmp_path / "study.zarr"
    hte_sweep.run(SMALL, store, client=client, progress=False)
    with pytest.raises(
        ValueError,
        match=r"^store: .* holds results of a different config .*use overwrite=True "
        r"to replace it or store= for another store$",
    ):
        hte_sweep.run({**SMALL, "duration": 0.25}, store, client=client, progress=False)
    replaced = hte_sweep.run({**SMALL, "duration": 0.25}, store, client=client, progress=False, overwrite=True)
    assert replaced.attrs["duration"] == 0.25


@pytest.mark.parametrize(
    "config, message",
    [
        ({**SMALL, "frequency": {"start": 10, "stop": 20, "num": 0}}, "frequency.num: must be at least 1, got 0"),
        ({**SMALL, "integrator": "rk5"}, "integrator: unknown 'rk5'"),
        ({**SMALL, "dt": 0.01}, "dt: 0.01 s gives"),
        ({**SMALL, "cluster": {"nodes": 3}}, "cluster.nodes: unknown key"),
        ({**SMALL, "duration": float("nan")}, "duration: must be finite"),
        ("models: [iso10068_2012_model1]\n", "directions: missing"),
        (
            "models: [iso10068_2012_model1]",
            r"config: cannot read 'models: \[iso10068_2012_model1\]'.* YAML text needs a newline",
        ),
        (3, "config: expected the path of a config file, YAML text or a mapping, got int"),
    ],
)
def test_a_bad_config_raises_naming_the_key_and_writes_nothing(tmp_path, monkeypatch, config, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=message):
        hte_sweep.run(config, tmp_path / "out" / "bad.zarr")
    assert list(tmp_path.iterdir()) == []


def test_a_closed_client_is_refused_before_anything_is_written(tmp_path):
    from distributed import Client

    closed = Client(processes=False, n_workers=1, dashboard_address="127.0.0.1:0")
    closed.close()
    with pytest.raises(ValueError, match=r"^client: the dask client is closed"):
        hte_sweep.run(SMALL, tmp_path / "x.zarr", client=closed)
    assert list(tmp_path.iterdir()) == []


def test_the_readme_example_runs(tmp_path, monkeypatch):
    import shutil

    from .docs_text import ROOT, python_blocks, section

    (code,) = [block for block in python_blocks(section("python-api")) if "hte_sweep.run(" in block]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "configs").mkdir()
    shutil.copy(ROOT / "configs" / "seed.yaml", tmp_path / "configs")
    namespace = {}
    exec(compile(code, "docs (python-api)", "exec"), namespace)
    try:
        assert (namespace["ds"].status.values == 0).all() and (tmp_path / "results" / "seed.zarr").is_dir()
    finally:
        namespace["client"].close()
