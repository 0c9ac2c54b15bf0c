"""The public plotting API and the accessor ds.hte."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import hte_sweep
from hte_sweep.errors import InputError


@pytest.fixture(scope="module")
def ds():
    return hte_sweep.simulate(
        directions=["x", "z"], frequency=[20.0, 40.0], tool_mass=[2.0, 5.0], integrator="harmonic"
    )


def test_the_accessor_is_the_functions(ds):
    assert ds.hte.dk().equals(hte_sweep.dk(ds))
    assert ds.hte.energy().equals(hte_sweep.energy_with_sums(ds))
    assert ds.hte.report("csv", frequency=20, tool_mass=2) == hte_sweep.report(ds, "csv", frequency=20, tool_mass=2)
    assert ds.hte.select(frequency=40, tool_mass=5).energy.dims == ("model", "direction", "kind")


@pytest.mark.parametrize("kind", ["dk_by_kind", "dk_input", "dk_vs_frequency", "dk_vs_tool_mass", "dk_map"])
def test_every_figure_of_the_plot_command_is_a_figure_in_python(ds, kind):
    figure = hte_sweep.plot(ds, kind, frequency=20, tool_mass=2)
    also = getattr(ds.hte.plot, kind)(frequency=20, tool_mass=2)
    assert figure.axes and len(figure.axes) == len(also.axes)
    assert [a.get_title() for a in figure.axes] == [a.get_title() for a in also.axes]


def test_a_figure_a_dataset_has_not_is_refused_naming_what_it_has():
    one = hte_sweep.simulate(directions="z", integrator="harmonic")
    with pytest.raises(InputError, match=r"kind: this dataset has no figure 'dk_map'; it has dk_by_kind, dk_input"):
        hte_sweep.plot(one, "dk_map")
    with pytest.raises(InputError, match="kind: unknown figure 'dk_maps'; did you mean 'dk_map'"):
        hte_sweep.plot(one, "dk_maps")
    with pytest.raises(AttributeError, match="no figure 'nothing'"):
        one.hte.plot.nothing  # noqa: B018


def test_random_datasets_have_their_ensemble_in_the_accessor():
    ds = hte_sweep.simulate(
        models="iso10068_2012_model2",
        directions="z",
        duration=1.0,
        forcing={"random": {"band": [25, 200], "realisations": 3}},
    )
    e = ds.hte.ensemble()
    np.testing.assert_allclose(e.energy.values, ds.energy.mean("realisation").values, rtol=1e-14)
    assert ds.hte.plot.energy_ensemble().axes


def test_importing_the_package_registers_the_accessor_when_xarray_comes_later():
    code = (
        "import sys, hte_sweep\n"
        "assert 'xarray' not in sys.modules\n"
        "import xarray as xr\n"
        "assert hasattr(xr.Dataset, 'hte')\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
