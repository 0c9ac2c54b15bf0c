"""Accuracy of the integrators at their defaults, against independent references.

Prints, for the seed study (both models, x/y/z, 30 Hz, 200 N, 5 kg, 300 s):
the largest relative error of every energy against the exact discretisation
at dt = 1e-5 s, the energy-balance residuals, the transient's share of each
kind of energy (time domain against the closed-form steady state), and the
measured convergence order of each integrator.

    python benchmarks/accuracy.py        # about a minute on 2 cores
"""

import time

import numpy as np

from hte_sweep.engine import integrators
from hte_sweep.engine.integrators import TimeStepping
from hte_sweep.results.compute import compute
from hte_sweep.study.build import build

MODELS = ("iso10068_2012_model1", "iso10068_2012_model2")
ENERGIES = ("energy_point", "input_energy", "work", "dissipated")
SEED = dict(models=MODELS, directions=["x", "y", "z"], frequency=[30.0], amplitude=[200.0], tool_mass=[5.0])
ONE = dict(models=MODELS[:1], directions=["y"], frequency=[30.0], amplitude=[200.0], tool_mass=[5.0])
TIME_STEPPING = [name for name, m in integrators.INTEGRATORS.items() if isinstance(m, TimeStepping)]


def run(grid, **options):
    return compute(build(**grid, **options))


def max_rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    mask = np.isfinite(b) & (b != 0)
    return float(np.max(np.abs(a[mask] / b[mask] - 1)))


def main():
    start = time.perf_counter()
    ref = run(SEED, integrator="exact", duration=300.0, dt=1e-5)
    print(
        f"reference: exact, dt = 1e-5 s, 300 s ({time.perf_counter() - start:.1f} s); "
        f"balance residual {np.abs(ref['balance_residual']).max():.1e}"
    )
    print("integrator  dt [s]                max rel. error  max |balance residual|")
    for integrator in TIME_STEPPING:
        res = run(SEED, integrator=integrator, duration=300.0)
        err = max(max_rel(res[k], ref[k]) for k in ENERGIES)
        dts = f"{res['dt'].min():.3g}-{res['dt'].max():.3g}"
        print(f"{integrator:<11} {dts:<21} {err:<15.2e} {np.abs(res['balance_residual']).max():.2e}")
    steady = run(SEED, integrator="harmonic", duration=300.0)
    share = ref["energy"] / steady["energy"] - 1
    print("time domain / steady state - 1, range over the six chains:")
    for k, kind in enumerate(("inertia", "dissipation", "elasticity")):
        print(f"  {kind:<12} {share[:, k].min():+.2e} .. {share[:, k].max():+.2e}")
    fine = run(ONE, integrator="exact", duration=0.5, dt=0.5 / 2**19)
    print(
        "convergence order (work, dissipated, input energy; dt = 1/480 s, or the coarsest explicit dt, halved thrice):"
    )
    for integrator in TIME_STEPPING:
        # An explicit dt must give the integrator's fewest steps per period (newmark: 40 at 30 Hz).
        coarsest = 1 / max(480, integrators.get(integrator).min_steps_per_period * 30.0)
        errors = []
        for k in range(4):
            res = run(ONE, integrator=integrator, duration=0.5, dt=coarsest / 2**k)
            errors.append(max(abs(res[key][0] / fine[key][0] - 1) for key in ("work", "dissipated", "input_energy")))
        orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
        print(f"  {integrator:<8} from dt = 1/{1 / coarsest:.0f} s: " + ", ".join(f"{o:.2f}" for o in orders))


if __name__ == "__main__":
    main()
