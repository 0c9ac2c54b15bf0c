"""Numbers that are wrong must not be marked ok: each case here once came back with status 0 and
energies far from an independent reference (tests/naive.py, a closed form)."""

from __future__ import annotations

import numpy as np
import pytest

from hte_sweep import simulate
from hte_sweep.engine import integrators
from hte_sweep.engine.integrators import TimeStepping
from hte_sweep.results.variables import STATUS_OK

from . import naive as nv
from .conftest import MODEL2

# What the coarsest explicit dt keeps every energy within (docs/integrators.md).
TOLERANCE = 0.01
TIME_STEPPING = [name for name, m in integrators.INTEGRATORS.items() if isinstance(m, TimeStepping)]


def flat(ds):
    """The per-point energies and the input energy of a one-case dataset, as naive.py orders them."""
    return np.concatenate([ds.energy_point.values.ravel(), ds.input_energy.values.ravel()])


@pytest.fixture(scope="module")
def model2_z_100hz():
    """Model 2 z, 100 Hz, 200 N, 5 kg, 1 s from rest, by naive.py (exact state, Richardson quadrature)."""
    e = nv.case_energies(MODEL2, "z", 100.0, 200.0, 5.0, 1.0, samples_per_period=2048)
    return np.concatenate([np.ravel(e["energy_point"]), [e["input_energy"]]])


def test_newmark_at_8_steps_per_period_is_refused_or_right(model2_z_100hz):
    """newmark at dt = 1/800 s on a 100 Hz force came back 15 % off with status 0."""
    try:
        ds = simulate([MODEL2], "z", 100.0, 200.0, 5.0, duration=1.0, integrator="newmark", dt=1 / 800)
    except ValueError as exc:
        assert str(exc).startswith("dt: 0.00125 s gives 8 steps per period at 100 Hz"), exc
        return
    assert (np.abs(flat(ds) - model2_z_100hz) / np.abs(model2_z_100hz)).max() < TOLERANCE


@pytest.mark.parametrize("name", TIME_STEPPING)
def test_the_coarsest_explicit_dt_keeps_the_energies_within_the_stated_tolerance(name, model2_z_100hz):
    """At ``min_steps_per_period`` every energy is within TOLERANCE of the converged one;
    a step 1 % coarser is refused. (newmark at 8 steps per period was 15 % off, with status 0.)"""
    fewest = integrators.get(name).min_steps_per_period
    assert fewest >= 8  # the energy sums resolve a sign change of a power per step
    case = ([MODEL2], "z", 100.0, 200.0, 5.0)
    ds = simulate(*case, duration=1.0, integrator=name, dt=1.0 / (100.0 * fewest))
    assert int(ds.status.item()) == STATUS_OK
    err = np.abs(flat(ds) - model2_z_100hz) / np.abs(model2_z_100hz)
    assert err.max() < TOLERANCE, (name, err)
    with pytest.raises(ValueError, match=f"an explicit dt must give at least {fewest} for {name} "):
        simulate(*case, duration=1.0, integrator=name, dt=1.01 / (100.0 * fewest))


def test_the_fewest_steps_per_period_are_in_the_integrators_table():
    for row in integrators.table().splitlines()[2:]:
        name = row.split("`")[1]
        method = integrators.get(name)
        fewest = str(method.min_steps_per_period) if isinstance(method, TimeStepping) else "-"
        assert row.rstrip(" |").rsplit("| ", 1)[1] == fewest, row
