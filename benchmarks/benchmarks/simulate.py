"""``hte_sweep.simulate`` on the seed study: both models, x, y, z, 30 Hz, 200 N, 5 kg, 300 s."""

import numpy as np

from hte_sweep import simulate
from hte_sweep.results.compute import compile_kernels
from hte_sweep.study.build import build

from .common import SEED, SEED_DURATION, TIME_STEPPING, require_close

# At the default steps, rk4 and newmark differ from exact by 1.8e-6 and
# 2.3e-6 over the seed study (measured; each is within 4e-6 of the converged
# energies, README "Integrators and step size").
AGREEMENT_WITH_EXACT = 2e-5
# docs/physics.md, section 6: over 300 s the start-up transient adds at most about
# 0.1 % to inertia and dissipation, and a few percent to elasticity (0.6 % to
# 5.4 % in the seed study).
TRANSIENT_SHARE_INERTIA_DISSIPATION = 2e-3
TRANSIENT_SHARE_ELASTICITY = (0.003, 0.1)
BALANCE_RESIDUAL = 1e-6


def check_exact_against_physics(exact):
    """The ``exact`` run against the closed-form steady state and the energy balance."""
    steady = simulate(**SEED, duration=SEED_DURATION, integrator="harmonic")
    require_close(
        "seed study, exact: inertia and dissipation vs closed-form steady state",
        exact.energy.isel(kind=[0, 1]),
        steady.energy.isel(kind=[0, 1]),
        TRANSIENT_SHARE_INERTIA_DISSIPATION,
    )
    share = (exact.energy.isel(kind=2) / steady.energy.isel(kind=2)).values - 1
    low, high = TRANSIENT_SHARE_ELASTICITY
    if not np.all((share > low) & (share < high)):
        raise AssertionError(
            f"seed study, exact: elasticity above the steady state by {share.ravel()}, "
            f"expected between {low:g} and {high:g} (the start-up transient)"
        )
    residual = float(np.abs(exact.balance_residual).max())
    if not residual < BALANCE_RESIDUAL:
        raise AssertionError(f"seed study, exact: energy balance residual {residual:.3g}")


class SeedStudy:
    params = TIME_STEPPING
    param_names = ["integrator"]
    number = 1
    repeat = (1, 3, 60.0)
    warmup_time = 0
    timeout = 180

    def setup_cache(self):
        exact = simulate(**SEED, duration=SEED_DURATION, integrator="exact")
        check_exact_against_physics(exact)
        for integrator in (name for name in TIME_STEPPING if name != "exact"):
            ds = simulate(**SEED, duration=SEED_DURATION, integrator=integrator)
            for name in ("energy_point", "input_energy"):
                require_close(f"seed study, {integrator} vs exact: {name}", ds[name], exact[name], AGREEMENT_WITH_EXACT)

    def setup(self, integrator):
        compile_kernels(build(**SEED, integrator=integrator, duration=SEED_DURATION))

    def time_simulate(self, integrator):
        simulate(**SEED, duration=SEED_DURATION, integrator=integrator)
