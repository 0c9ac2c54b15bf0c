"""``hte-sweep compare`` and ``hte_sweep.compare``: two stores that differ in one case, grids that
overlap, and the failures named."""

import math

import matplotlib.image
import numpy as np
import pytest
from click.testing import CliRunner

import hte_sweep
from hte_sweep.analysis.compare import relative_difference
from hte_sweep.cli import main
from hte_sweep.errors import InputError

from .conftest import MODEL2

ONE_CASE = dict(model=MODEL2, direction="z", frequency=60.0, kind="inertia")


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    """A store of a small harmonic grid, and a copy whose one energy differs by 1e-6."""
    root = tmp_path_factory.mktemp("compare")
    ds = hte_sweep.simulate(directions=["x", "z"], frequency=[30.0, 60.0], integrator="harmonic")
    ds.to_zarr(root / "a.zarr")
    changed = ds.copy(deep=True)
    changed["energy"].loc[ONE_CASE] *= 1 + 1e-6
    changed.to_zarr(root / "b.zarr")
    wider = hte_sweep.simulate(directions=["x", "z"], frequency=[30.0, 60.0, 90.0], integrator="harmonic")
    wider.to_zarr(root / "wider.zarr")
    return root


def test_two_stores_that_differ_in_one_case_name_it(stores, tmp_path):
    result = CliRunner().invoke(
        main, ["compare", str(stores / "a.zarr"), str(stores / "b.zarr"), "--out", str(tmp_path)]
    )
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    energy = next(line for line in lines if line.startswith("energy "))
    assert energy.split()[1:4] == ["24", "1", "1e-06"]
    assert all(line.split()[2] == "0" for line in lines if line.startswith(("energy_point ", "input_energy ")))
    (worst,) = lines[lines.index("The 1 largest differences:") + 2 : lines.index("The 1 largest differences:") + 3]
    assert worst.split()[:8] == [MODEL2, "z", "sine", "60", "200", "5", "inertia", "energy"]
    assert lines[-1] == "A and B differ by more than a relative tolerance of 1e-09"
    image = matplotlib.image.imread(tmp_path / "comparison.png")
    assert np.ptp(image[..., :3]) > 0.5


def test_a_store_agrees_with_itself_and_a_loose_tolerance_lets_the_case_pass(stores):
    same = CliRunner().invoke(main, ["compare", str(stores / "a.zarr"), str(stores / "a.zarr")])
    assert same.stdout.splitlines()[-1] == "A and B agree within a relative tolerance of 1e-09"
    loose = CliRunner().invoke(main, ["compare", str(stores / "a.zarr"), str(stores / "b.zarr"), "--rtol", "1e-5"])
    assert loose.stdout.splitlines()[-1] == "A and B agree within a relative tolerance of 1e-05"


def test_grids_that_overlap_are_compared_where_they_meet(stores):
    result = CliRunner().invoke(main, ["compare", str(stores / "a.zarr"), str(stores / "wider.zarr")])
    assert result.exit_code == 0, result.output
    assert "compared: the 8 cases of both (only in A: 0, only in B: 4)" in result.stdout
    assert result.stdout.splitlines()[-1].startswith("A and B agree")


def test_compare_from_python_gives_the_differences():
    a = hte_sweep.simulate(directions="z", frequency=[30.0, 60.0], integrator="harmonic")
    b = a.copy(deep=True)
    b["status"][:] = 1
    b["input_energy"][...] = np.nan  # failed in b
    comparison = hte_sweep.compare(a, b)
    assert not comparison.agree
    assert np.all(np.isinf(comparison.differences["input_energy"].values))
    assert "status" not in comparison.differences


def test_the_relative_difference_is_symmetric_and_sees_nan():
    a, b = np.array([1.0, -2.0, 0.0, math.inf, np.nan]), np.array([1.5, -2.0, 1e-300, math.inf, np.nan])
    assert relative_difference(a, b).tolist() == relative_difference(b, a).tolist() == [1 / 3, 0.0, 1.0, 0.0, 0.0]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--rtol", "-1"], "error: --rtol: expected a finite number >= 0, got '-1'"),
        (["--rtol", "x"], "error: --rtol: expected a number, got 'x'"),
    ],
)
def test_bad_options_are_one_line(stores, args, message):
    result = CliRunner().invoke(main, ["compare", str(stores / "a.zarr"), str(stores / "b.zarr"), *args])
    assert result.exit_code == 2 and result.stderr == message + "\n"


def test_stores_that_share_no_grid_point_are_refused():
    a = hte_sweep.simulate(directions="z", frequency=30.0, integrator="harmonic")
    b = hte_sweep.simulate(directions="z", frequency=60.0, integrator="harmonic")
    with pytest.raises(InputError, match="share no grid point"):
        hte_sweep.compare(a, b)
