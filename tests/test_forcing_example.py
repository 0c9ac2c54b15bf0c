"""A forcing kind added from outside the package: one class and one registry line.

The kind ``square`` exists for this test only: a square wave of height F0 by
its first N odd harmonics, (4 / pi) sum_k sin((2k - 1) 2 pi f t) / (2k - 1)
for k = 1..N, its Fourier series. Registered, a config or ``simulate`` names
it like a built-in kind, a steady-state and a time-stepping integrator run
it, and its energies are those of the naive reference (tests/naive.py) for
the same harmonics, written out here from the series.
"""

import math

import numpy as np
import pytest

import hte_sweep
from hte_sweep.engine import forcing
from hte_sweep.engine.forcing import MAX_COMPONENTS, Component, ForcingKind, Sinusoids
from hte_sweep.errors import InputError
from hte_sweep.study.config import parse

from . import naive as nv
from .conftest import MODEL1, MODEL2


class Square(ForcingKind):
    """``{square: {terms: N}}``: a square wave of height F0 by its first N odd harmonics."""

    name = "square"
    keys = ("terms",)
    summary = "a square wave of height F0 by its first `terms` odd harmonics"

    def parse(self, name, value, where, base_dir):
        section = self.section(value, where)
        if "terms" not in section:
            raise InputError(f"{where}: give terms, the number of odd harmonics")
        n = section["terms"]
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_COMPONENTS:
            raise InputError(f"{where}.terms: expected a whole number from 1 to {MAX_COMPONENTS}, got {n!r}")
        # Floats, as a config's numbers are: the recorded definition (and the config hash) is then the same.
        return Sinusoids(
            name,
            tuple(Component(ratio=float(2 * k - 1), amplitude=4 / (math.pi * (2 * k - 1))) for k in range(1, n + 1)),
        )


@pytest.fixture(scope="module")
def square():
    forcing.register(Square())
    yield "square"
    del forcing.FORCING_KINDS["square"]  # the other modules see the built-in kinds alone


def square_components(terms, frequency, amplitude):
    """The series as the naive reference's components (F_k [N], f_k [Hz], phi_k [rad])."""
    return [(amplitude * 4 / (math.pi * n), n * frequency, 0.0) for n in range(1, 2 * terms, 2)]


def max_rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    mask = np.isfinite(b) & (b != 0)
    return float(np.max(np.abs(a[mask] - b[mask]) / np.abs(b[mask]), initial=0.0))


def test_harmonic_runs_a_registered_kind_against_the_naive_steady_state(square):
    ds = hte_sweep.simulate(
        models=[MODEL1, MODEL2],
        directions="z",
        frequency=30.0,
        amplitude=200.0,
        tool_mass=5.0,
        duration=10.0,
        integrator="harmonic",
        forcing={"sq": {"square": {"terms": 3}}},
    )
    assert ds.forcing.values.tolist() == ["sq"] and bool((ds.status == 0).all())
    for model in (MODEL1, MODEL2):
        M, C, K, fi = nv.system(model, "z", 5.0)
        ref = nv.steady_state_energies(M, C, K, fi, square_components(3, 30.0, 200.0), 10.0)
        case = ds.sel(model=model).squeeze()
        n = ref["energy_point"].shape[1]
        assert max_rel(case.energy_point.values[:, :n], ref["energy_point"]) < 1e-9, model
        for name in ("input_energy", "work", "dissipated"):
            assert float(case[name]) == pytest.approx(ref[name], rel=1e-9), (model, name)


def test_a_time_stepping_integrator_runs_it_from_rest_against_the_naive_trajectory(square):
    ds = hte_sweep.simulate(
        models=MODEL2,
        directions="x",
        frequency=40.0,
        amplitude=150.0,
        tool_mass=5.0,
        duration=0.5,
        integrator="rk4",
        steady_state="off",
        forcing={"square": {"terms": 2}},
    ).squeeze()  # one definition: named custom
    assert str(ds.forcing.values) == "custom" and int(ds.status) == 0
    M, C, K, fi = nv.system(MODEL2, "x", 5.0)
    ref = nv.energies(M, C, K, fi, square_components(2, 40.0, 150.0), 0.5, samples_per_period=512)
    n = ref["energy_point"].shape[1]
    assert max_rel(ds.energy_point.values[:, :n], ref["energy_point"]) < 1e-7
    for name in ("input_energy", "work", "dissipated", "stored_energy"):
        assert float(ds[name]) == pytest.approx(ref[name], rel=1e-7), name


def test_a_config_names_it_and_records_its_components(square):
    head = f"models: [{MODEL2}]\ndirections: [z]\nfrequency: 30\namplitude: 100\ntool_mass: 5\nduration: 1\n"
    sweep = parse(head + "forcing: {sq: {square: {terms: 2}}}\n", name="w")
    written_out = parse(
        head + f"forcing: {{sq: {{components: [{{ratio: 1, amplitude: {4 / math.pi!r}}}, "
        f"{{ratio: 3, amplitude: {4 / (3 * math.pi)!r}}}]}}}}\n",
        name="w",
    )
    assert sweep.grid.forcings == written_out.grid.forcings
    assert sweep.config_hash == written_out.config_hash  # the same numbers: the same results


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"w": {"square": {"term": 3}}}, "forcing.w.square.term: unknown key; did you mean 'terms'? (allowed: terms)"),
        ({"w": {"square": {}}}, "forcing.w.square: give terms, the number of odd harmonics"),
        (
            {"w": {"square": {"terms": 0}}},
            f"forcing.w.square.terms: expected a whole number from 1 to {MAX_COMPONENTS}, got 0",
        ),
        ({"w": {"squar": {"terms": 3}}}, "forcing.w.squar: unknown key; did you mean 'square'? (allowed: KINDS)"),
    ],
)
def test_its_errors_name_the_key_and_the_registry_lists_it(square, spec, message):
    with pytest.raises(ValueError) as err:
        hte_sweep.simulate(directions="z", duration=0.5, forcing=spec)
    assert str(err.value) == message.replace("KINDS", ", ".join(forcing.names()))
    assert forcing.names()[-1] == "square"
    assert forcing.get("square").name == "square" and "| `square` |" in forcing.table()


def test_a_kind_is_registered_once(square):
    with pytest.raises(ValueError, match=r"^forcing kind 'square' is registered already$"):
        forcing.register(Square())
