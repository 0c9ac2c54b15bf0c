"""hte-sweep against what a user would pick instead, side by side in one run.

The seed study (both ISO 10068:2012 models, x, y, z; 30 Hz, 200 N, 5 kg)
with scipy's ``solve_ivp`` at the article's MATLAB/Simulink settings (RK45
and LSODA, rtol 1e-3, max_step 1e-4 s, the energy integrals as extra
states), with a plain one-case-at-a-time numba RK4 on the same augmented
equations, and with hte-sweep (``simulate``, rk4 at its default step). scipy
and the numba RK4 run on one core, hte-sweep on all of them.
Accuracy is measured against hte-sweep's ``exact`` method at dt = 1e-5 s
over the same duration; speed as wall time per case and per case-second of
simulated time, and as the ratio to scipy.

scipy needs minutes per 300 s case, so every method runs ``--duration``
seconds (default 1 s) of the study; hte-sweep and the numba RK4 also run
the full 300 s, and hte-sweep a batch of ``--batch`` seed-like cases, where
fixed costs no longer count.

    python benchmarks/peer_comparison.py [--duration 1] [--batch 4096]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import time

import numba
import numpy as np
import scipy
from scipy.integrate import solve_ivp

from hte_sweep import simulate
from hte_sweep.results.compute import compile_kernels, compute
from hte_sweep.study.build import build

SEED = dict(
    models=("iso10068_2012_model1", "iso10068_2012_model2"),
    directions=("x", "y", "z"),
    frequency=30.0,
    amplitude=200.0,
    tool_mass=5.0,
)
SEED_DURATION = 300.0
ARTICLE_SOLVER = dict(rtol=1e-3, max_step=1e-4)  # atol stays at solve_ivp's default, 1e-6
REFERENCE_DT = 1e-5


class Augmented:
    """M u'' + C u' + K u = F0 sin(w t) e_fp with the energy integrals as extra states.

    y = [u (p), v (p), INE (p), DIS (p), ELA (p), input]; the extra states
    integrate |M_ii a_i v_i|, |C_ii v_i^2|, |K_ii u_i v_i| and |F v_fp|.
    """

    def __init__(self, system, frequency, amplitude):
        m = system.mass
        self.p, self.fp = system.n_points, system.force_point
        self.kh = system.stiffness / m[:, None]
        self.ch = system.damping / m[:, None]
        self.m, self.cd, self.kd = m, np.diag(system.damping), np.diag(system.stiffness)
        self.gain = amplitude / m[self.fp]
        self.omega, self.amplitude = 2 * np.pi * frequency, amplitude

    @property
    def size(self) -> int:
        return 5 * self.p + 1

    def rhs(self, t, y):
        p = self.p
        u, v = y[:p], y[p : 2 * p]
        s = math.sin(self.omega * t)
        a = -self.kh @ u - self.ch @ v
        a[self.fp] += self.gain * s
        return np.concatenate(
            (
                v,
                a,
                np.abs(self.m * a * v),
                np.abs(self.cd * v * v),
                np.abs(self.kd * u * v),
                [abs(self.amplitude * s * v[self.fp])],
            )
        )

    def energies(self, y_end):
        """``energy_point [kind, point]`` and ``input_energy`` from the final state."""
        p = self.p
        return y_end[2 * p : 5 * p].reshape(3, p), y_end[5 * p]


@numba.njit
def _augmented_rhs(t, y, out, kh, ch, m, cd, kd, gain, omega, amplitude, fp):
    p = m.size
    s = math.sin(omega * t)
    for i in range(p):
        acc = gain * s if i == fp else 0.0
        for j in range(p):
            acc -= kh[i, j] * y[j] + ch[i, j] * y[p + j]
        v = y[p + i]
        out[i] = v
        out[p + i] = acc
        out[2 * p + i] = abs(m[i] * acc * v)
        out[3 * p + i] = abs(cd[i] * v * v)
        out[4 * p + i] = abs(kd[i] * y[i] * v)
    out[5 * p] = abs(amplitude * s * y[p + fp])


@numba.njit
def plain_rk4(kh, ch, m, cd, kd, gain, omega, amplitude, fp, dt, n_steps):
    """Classical RK4 on the augmented equations, one case, fixed step, from rest."""
    n = 5 * m.size + 1
    y = np.zeros(n)
    k1, k2, k3, k4, tmp = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for step in range(n_steps):
        t = step * dt
        _augmented_rhs(t, y, k1, kh, ch, m, cd, kd, gain, omega, amplitude, fp)
        for i in range(n):
            tmp[i] = y[i] + 0.5 * dt * k1[i]
        _augmented_rhs(t + 0.5 * dt, tmp, k2, kh, ch, m, cd, kd, gain, omega, amplitude, fp)
        for i in range(n):
            tmp[i] = y[i] + 0.5 * dt * k2[i]
        _augmented_rhs(t + 0.5 * dt, tmp, k3, kh, ch, m, cd, kd, gain, omega, amplitude, fp)
        for i in range(n):
            tmp[i] = y[i] + dt * k3[i]
        _augmented_rhs(t + dt, tmp, k4, kh, ch, m, cd, kd, gain, omega, amplitude, fp)
        for i in range(n):
            y[i] += dt / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    return y


def run_scipy(ode_of_case, method, duration):
    energy_point, input_energy = [], []
    start = time.perf_counter()
    for ode in ode_of_case:
        sol = solve_ivp(ode.rhs, (0.0, duration), np.zeros(ode.size), method=method, **ARTICLE_SOLVER)
        if not sol.success:
            raise RuntimeError(f"solve_ivp {method}: {sol.message}")
        e, inp = ode.energies(sol.y[:, -1])
        energy_point.append(e)
        input_energy.append(inp)
    return time.perf_counter() - start, energy_point, input_energy


def run_plain_rk4(ode_of_case, steps, duration):
    energy_point, input_energy = [], []
    start = time.perf_counter()
    for ode, n_steps in zip(ode_of_case, steps):
        y = plain_rk4(
            ode.kh,
            ode.ch,
            ode.m,
            ode.cd,
            ode.kd,
            ode.gain,
            ode.omega,
            ode.amplitude,
            ode.fp,
            duration / n_steps,
            int(n_steps),
        )
        e, inp = ode.energies(y)
        energy_point.append(e)
        input_energy.append(inp)
    return time.perf_counter() - start, energy_point, input_energy


def best_of(n, fn):
    best, result = math.inf, None
    for _ in range(n):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def max_rel_error(energy_point, input_energy, reference) -> float:
    """Largest relative error over every energy of every point, and the energy input."""
    errors = []
    for n, (e, inp) in enumerate(zip(energy_point, input_energy)):
        want = reference["energy_point"][n, :, : e.shape[1]]
        mask = want != 0  # model 1, x: the tool point has no spring, its elasticity is 0
        errors.append(np.max(np.abs(e[mask] - want[mask]) / np.abs(want[mask])))
        errors.append(abs(inp - reference["input_energy"][n]) / abs(reference["input_energy"][n]))
    return float(max(errors))


def machine() -> str:
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        model = next(line.split(":", 1)[1].strip() for line in lscpu.splitlines() if line.startswith("Model name"))
    except (OSError, StopIteration):
        model = platform.processor() or "unknown CPU"
    return (
        f"{model}, {len(os.sched_getaffinity(0))} cores; Python {platform.python_version()}, "
        f"numpy {np.__version__}, scipy {scipy.__version__}, numba {numba.__version__}"
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--duration",
        type=float,
        default=1.0,
        help="simulated seconds per case for every method (default 1; scipy RK45 takes "
        "1-2 s of wall time per case-second here)",
    )
    parser.add_argument(
        "--batch",
        type=int,
        default=4096,
        help="cases of the batched hte-sweep run, rounded up to a multiple of 6 (default 4096)",
    )
    parser.add_argument(
        "--batch-duration",
        type=float,
        default=SEED_DURATION,
        help="simulated seconds per case of the batched run (default 300, the article's)",
    )
    args = parser.parse_args()
    duration = args.duration

    seed = build(**SEED, duration=duration)
    cases, lib = seed.cases(), seed.library
    n_cases = len(cases)
    odes = [
        Augmented(
            lib.system(cases.model[n], cases.direction[n], float(cases.tool_mass[n])),
            float(cases.frequency[n]),
            float(cases.amplitude[n]),
        )
        for n in range(n_cases)
    ]
    compile_kernels(seed)
    compile_kernels(build(**SEED, duration=duration, integrator="exact"))
    plain_rk4(
        odes[0].kh,
        odes[0].ch,
        odes[0].m,
        odes[0].cd,
        odes[0].kd,
        odes[0].gain,
        odes[0].omega,
        odes[0].amplitude,
        odes[0].fp,
        1e-4,
        1,
    )  # compile before timing

    print(f"machine: {machine()}")
    print(f"seed study: {n_cases} cases (models 1 and 2 x directions x, y, z; 30 Hz, 200 N, 5 kg tool)")
    print(
        f"scipy solve_ivp with rtol {ARTICLE_SOLVER['rtol']:g}, max_step {ARTICLE_SOLVER['max_step']:g} s "
        f"(atol default 1e-6) over {duration:g} s per case, not 300 s: its cost grows linearly with the "
        f"duration (max_step bounds every step), so the ratios per case-second carry over"
    )
    print(f"scipy and the numba RK4 run on one core, hte-sweep on all {len(os.sched_getaffinity(0))}")
    print(
        f"accuracy: largest relative error of any energy (inertia, dissipation, elasticity per point, "
        f"energy input) against hte-sweep 'exact' at dt = {REFERENCE_DT:g} s over the same duration\n",
        flush=True,
    )

    durations = sorted({duration, SEED_DURATION})
    reference = {d: compute(build(**SEED, integrator="exact", duration=d, dt=REFERENCE_DT)) for d in durations}

    rows = []  # (method, simulated seconds per case, cases, wall seconds, max rel. error or None)
    for method in ("RK45", "LSODA"):
        wall, e, inp = run_scipy(odes, method, duration)
        rows.append((f"scipy solve_ivp {method}", duration, n_cases, wall, max_rel_error(e, inp, reference[duration])))
        print(f"  done: {rows[-1][0]} in {wall:.1f} s", flush=True)

    for d in durations:
        steps = build(**SEED, duration=d).case_steps()
        wall, (e, inp) = best_of(3, lambda steps=steps, d=d: run_plain_rk4(odes, steps, d)[1:])
        rows.append(("numba RK4, one case at a time", d, n_cases, wall, max_rel_error(e, inp, reference[d])))

    for d in durations:
        wall, ds = best_of(3, lambda d=d: simulate(**SEED, duration=d, integrator="rk4"))
        flat = ds.stack(case=ds.input_energy.dims).transpose("case", ...)  # every grid dim
        e = [flat.energy_point.values[n] for n in range(n_cases)]
        e = [x[:, ~np.isnan(x[0])] for x in e]
        rows.append(
            ("hte-sweep simulate, rk4", d, n_cases, wall, max_rel_error(e, flat.input_energy.values, reference[d]))
        )

    n_mass = -(-args.batch // 6)
    batch = build(**{**SEED, "tool_mass": np.linspace(4.5, 5.5, n_mass)}, duration=args.batch_duration)
    wall, _ = best_of(2, lambda: compute(batch))
    rows.append(("hte-sweep compute, rk4, batch (tool 4.5-5.5 kg)", args.batch_duration, batch.grid.size, wall, None))

    scipy_rate = {r[0]: r[3] / (r[1] * r[2]) for r in rows if r[0].startswith("scipy")}
    header = (
        f"{'method':<48} {'sim. s':>7} {'cases':>6} {'wall/case':>11} {'wall/case-s':>12} "
        f"{'max rel err':>11} {'x RK45':>9} {'x LSODA':>9}"
    )
    print(header)
    print("-" * len(header))
    for name, d, n, wall, err in rows:
        per_case = wall / n
        per_case_second = per_case / d
        ratio = {k: v / per_case_second for k, v in scipy_rate.items()}
        print(
            f"{name:<48} {d:>7g} {n:>6} {per_case:>10.3g}s {per_case_second:>11.3g}s "
            f"{'-' if err is None else f'{err:.1e}':>11} "
            f"{ratio['scipy solve_ivp RK45']:>9.3g} {ratio['scipy solve_ivp LSODA']:>9.3g}"
        )
    print("\nx RK45, x LSODA: wall time per case-second of scipy's run divided by this row's (higher is faster).")


if __name__ == "__main__":
    main()
