"""Random vibration on model 2 in z: the spectral expected values beside an rk4 ensemble, and its cost.

A 5 kg tool, a flat one-sided force PSD over 25-200 Hz, amplitude 200 N (the default rms F0 / sqrt(2),
141.4 N), as the seed study's sine has. Printed:

- the ``spectral`` rates [W]: INE, DIS, ELA (sums over the points), the input E|F v| and the
  absorbed power P, and a_hw [m/s^2];
- an rk4 ensemble of 16 realisations of 32 s each (after ``--settle`` seconds of start-up, 10 by
  default, not counted): the means over the realisations with the half-widths of their 95 %
  Student-t intervals, as rates (energy / 32 s), and their distance from the spectral rates in
  intervals;
- the cost of one realisation: the wall time of the ensemble (one process, both cores) per
  realisation, its case-steps and ns per case-step, and the same for one sine case of 32 s stepped
  whole (``steady_state: off``) beside it.

    python benchmarks/random_ensemble.py              # about 30 s on 2 cores, kernels cached
    python benchmarks/random_ensemble.py --settle 0   # the start-up transient counted
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from kernel_vs_plain import cpu_name

import hte_sweep

MODEL = "iso10068_2012_model2"
REALISATIONS = 16
DURATION = 32.0
KW = dict(models=MODEL, directions="z", amplitude=200.0, tool_mass=5.0, duration=DURATION)
NOISE = {"noise": {"random": {"band": [25, 200], "realisations": REALISATIONS, "seed": 1}}}


def rates(ds) -> dict[str, float]:
    e = ds["energy"].squeeze()
    return {
        "INE": float(e.sel(kind="inertia")) / DURATION,
        "DIS": float(e.sel(kind="dissipation")) / DURATION,
        "ELA": float(e.sel(kind="elasticity")) / DURATION,
        "input |F v|": float(ds["input_energy"].squeeze()) / DURATION,
        "work F v": float(ds["work"].squeeze()) / DURATION,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--settle", type=float, default=10.0, help="start-up seconds not counted")
    args = parser.parse_args()
    print(f"{cpu_name()}; {MODEL} z, 5 kg, flat 25-200 Hz, F0 200 N (141.4 N rms)")
    spectral = hte_sweep.simulate(integrator="spectral", forcing=NOISE, **KW)
    expected = rates(spectral)
    hte_sweep.simulate(settle=0.0, **{**KW, "duration": 0.1}, forcing=NOISE)  # compile or load the kernel
    started = time.perf_counter()
    runs = hte_sweep.simulate(settle=args.settle, forcing=NOISE, **KW)
    seconds = time.perf_counter() - started
    ens = hte_sweep.ensemble(runs)
    per = {name: values / DURATION for name, values in rates_by_realisation(runs).items()}
    print(f"\nspectral rates and rk4 ensemble means over {REALISATIONS} x {DURATION:g} s (settle {args.settle:g} s)")
    print(f"{'':14s}{'spectral':>12s}{'rk4 mean':>12s}{'+- 95 %':>10s}{'off [CI]':>10s}")
    for name, value in expected.items():
        values = per[name]
        mean = values.mean()
        half = float(ens_half(values))
        print(f"{name:14s}{value:12.4f}{mean:12.4f}{half:10.4f}{(mean - value) / half:10.2f}")
    a_ref = float(spectral["weighted_acceleration"].squeeze())
    a_mean = float(ens["weighted_acceleration"].squeeze())
    a_half = float(ens["weighted_acceleration_ci"].squeeze())
    print(f"{'a_hw [m/s^2]':14s}{a_ref:12.4f}{a_mean:12.4f}{a_half:10.4f}{(a_mean - a_ref) / a_half:10.2f}")
    print(f"{'P [W]':14s}{float(spectral['absorbed_power'].squeeze()):12.4f}")
    steps = round(float(runs["simulated_time"].max()) / float(runs["dt"].max()))
    print(
        f"\ncost: {seconds:.2f} s wall for {REALISATIONS} realisations on both cores, {seconds / REALISATIONS:.3f} s "
        f"each; {steps:,} steps of {float(runs['dt'].max()):.3g} s per realisation, "
        f"{seconds * 1e9 / (steps * REALISATIONS):.1f} ns per case-step (wall, both cores)"
    )
    sine = dict(KW, duration=DURATION + args.settle, steady_state="off", dt=float(runs["dt"].max()))
    hte_sweep.simulate(**{**sine, "duration": 0.1})
    started = time.perf_counter()
    hte_sweep.simulate(**{**sine, "amplitude": np.linspace(100, 200, REALISATIONS).tolist()})
    sine_seconds = time.perf_counter() - started
    print(
        f"beside it, {REALISATIONS} sine cases of the same steps (amplitudes 100-200 N, run as they are): "
        f"{sine_seconds:.2f} s wall, {sine_seconds * 1e9 / (steps * REALISATIONS):.1f} ns per case-step"
    )


def rates_by_realisation(ds) -> dict[str, np.ndarray]:
    e = ds["energy"].squeeze()
    return {
        "INE": e.sel(kind="inertia").values,
        "DIS": e.sel(kind="dissipation").values,
        "ELA": e.sel(kind="elasticity").values,
        "input |F v|": ds["input_energy"].squeeze().values,
        "work F v": ds["work"].squeeze().values,
    }


def ens_half(values: np.ndarray) -> float:
    from scipy import stats

    n = len(values)
    return stats.t.ppf(0.975, n - 1) * values.std(ddof=1) / np.sqrt(n)


if __name__ == "__main__":
    main()
