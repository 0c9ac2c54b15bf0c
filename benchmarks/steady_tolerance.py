"""What the periodic steady state's tolerance costs in accuracy and saves in steps.

For tolerances around the default (``hte_sweep.engine.periodic.STEADY_TOLERANCE``),
runs both models, x/y/z, 10-500 Hz, 1 and 8 kg tools, 300 s (rk4, dt auto)
with the steady state on and prints the largest relative difference of any
energy from the same grid with ``steady_state="off"``, per frequency, and
the mean simulated time.

A lane stops once its per-period increments agree to the tolerance, but an
increment still carries what is left of the decaying transient, which every
extrapolated period then repeats: the error of the whole duration can reach
the tolerance over sigma * T (the slowest decay over one period), so it
grows with the frequency. Measured, it is 10-40 times the tolerance from
100 Hz up, which is why the default is 1e-10 for a promise of 1e-7.

    python benchmarks/steady_tolerance.py        # about 10 s on 2 cores
"""

import time

import numpy as np

from hte_sweep import simulate
from hte_sweep.engine import periodic

KEYS = ("energy_point", "input_energy", "work", "dissipated", "stored_energy")
FREQUENCIES = (10.0, 30.0, 100.0, 250.0, 500.0)
GRID = dict(
    models=["iso10068_2012_model1", "iso10068_2012_model2"],
    directions=["x", "y", "z"],
    frequency=list(FREQUENCIES),
    amplitude=200.0,
    tool_mass=[1.0, 8.0],
    duration=300.0,
)


def max_rel(got, want) -> float:
    got, want = np.asarray(got, float), np.asarray(want, float)
    mask = np.isfinite(want) & (want != 0)
    return float(np.max(np.abs(got[mask] / want[mask] - 1), initial=0.0))


def main():
    start = time.perf_counter()
    off = simulate(**GRID, steady_state="off")
    print(f"reference: steady_state='off' ({time.perf_counter() - start:.1f} s)")
    print(
        "tolerance  largest difference  per frequency "
        + " ".join(f"{f:>7g}" for f in FREQUENCIES)
        + "  mean simulated [s]"
    )
    default = periodic.STEADY_TOLERANCE
    try:
        for tolerance in (default / 10, default, default * 10, default * 100):
            periodic.STEADY_TOLERANCE = tolerance  # the module's check reads its own name
            auto = simulate(**GRID)
            worst = max(max_rel(auto[k], off[k]) for k in KEYS)
            per_f = [max(max_rel(auto[k].sel(frequency=f), off[k].sel(frequency=f)) for k in KEYS) for f in FREQUENCIES]
            print(
                f"{tolerance:<10.0e} {worst:<19.1e} {'':14}"
                + " ".join(f"{e:>7.0e}" for e in per_f)
                + f"  {float(auto.simulated_time.mean()):.2f}"
            )
    finally:
        periodic.STEADY_TOLERANCE = default


if __name__ == "__main__":
    main()
