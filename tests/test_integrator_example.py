"""An integrator added from outside the package: one class and one registry line.

The explicit midpoint rule (RK2) exists for this test only. Registered, it
runs through ``simulate`` like the built-in integrators, and its energies
converge at its order; integrators whose lines are wrong are refused when
their kernel is generated, with the integrator and the name at fault.
"""

import numpy as np
import pytest

import hte_sweep
from hte_sweep.engine import integrators
from hte_sweep.engine.forcing import SINE
from hte_sweep.engine.integrators import TimeStepping
from hte_sweep.engine.integrators.rk4 import RK4
from hte_sweep.engine.kernels import codegen
from hte_sweep.engine.kernels.codegen import KernelSourceError
from hte_sweep.engine.kernels.terms import accel

from .test_kernels import convergence_order


class Midpoint(TimeStepping):
    """u'' = M^-1 (F - C u' - K u) by the explicit midpoint rule: second order, explicit."""

    name = "midpoint"
    order = 2
    summary = "explicit midpoint rule (RK2)"
    steps_per_period = 1024
    ns_per_case_step_per_point = 4.0

    def max_stable_dt(self, eigenvalues):
        # |1 + z + z^2 / 2| <= 1 holds up to |z| = 2 on the negative real axis, less off it.
        return 1.0 / np.abs(eigenvalues).max()

    def step_constants(self, dt):
        return {"h": dt, "h2": 0.5 * dt}

    def step_lines(self, p, fp, forcing):
        lines = []
        for i in range(p):
            lines += [f"um{i} = fma(h2, v0{i}, u0{i})", f"vm{i} = fma(h2, a0{i}, v0{i})"]
        lines += accel("am", "um", "vm", "forcem", p, fp)
        for i in range(p):
            lines += [f"u1{i} = fma(h, vm{i}, u0{i})", f"v1{i} = fma(h, am{i}, v0{i})"]
        return lines + accel("a1", "u1", "v1", "force1", p, fp)


@pytest.fixture(scope="module")
def midpoint():
    integrators.register(Midpoint())
    yield "midpoint"
    del integrators.INTEGRATORS["midpoint"]  # the other modules' parametrisations stay as they were


@pytest.mark.slow
def test_a_registered_integrator_runs_through_simulate(midpoint):
    ds = hte_sweep.simulate(directions="z", duration=1.0, integrator=midpoint)
    exact = hte_sweep.simulate(directions="z", duration=1.0, integrator="exact")
    assert ds.attrs["integrator"] == "midpoint" and bool((ds.status == 0).all())
    np.testing.assert_allclose(ds.energy, exact.energy, rtol=1e-4)
    assert float(np.abs(ds.balance_residual).max()) < 1e-5


def test_a_registered_integrator_converges_at_its_order(midpoint):
    observed = convergence_order(midpoint)
    assert np.all(np.abs(observed - 2) < 0.3), observed


class Misspelt(RK4):
    name = "misspelt"

    def step_lines(self, p, fp, forcing):
        return [
            line.replace("kb0", "kbb0") if line.startswith("v1") else line
            for line in super().step_lines(p, fp, forcing)
        ]


class Incomplete(RK4):
    name = "incomplete"

    def step_lines(self, p, fp, forcing):
        return [line for line in super().step_lines(p, fp, forcing) if not line.startswith("a1")]


class Clobbering(RK4):
    name = "clobbering"

    def step_lines(self, p, fp, forcing):
        return ["gf = 0.0"] + super().step_lines(p, fp, forcing)


@pytest.mark.parametrize(
    "method, message",
    [
        (
            Misspelt(),
            r"^integrator misspelt: 'kbb0' in line 'v10 = .*' is neither a row, a step constant nor "
            r"defined by an earlier line$",
        ),
        (Incomplete(), r"^integrator incomplete: its lines do not define 'a10'$"),
        (Clobbering(), r"^integrator clobbering: line 'gf = 0.0' assigns 'gf', which it may only read$"),
    ],
)
def test_wrong_lines_fail_at_generation_naming_the_integrator(method, message):
    with pytest.raises(KernelSourceError, match=message):
        codegen.source(method, SINE, 2, 1)
