"""The project's rk4 kernel against a plain batched RK4 of the same system, side by side, and where
the difference goes.

The system is ``iso10068_2012_model2`` in z with a 5 kg tool, 4096 cases at frequencies 10-500 Hz,
F0 = 200 N, dt = 1e-4 s. Every variant runs in a fresh process with an empty kernel cache and
reports the best of five calls of 2^23 case-steps, in ns per case-step on one and on two threads:

- ``plain``: the loop below, written for this system alone. Structure of arrays, cases innermost
  and contiguous, one chunk of cases per thread, the force as an exactly rotated (sin, cos) pair,
  and the three energies summed over the points with the trapezoid rule of |power| (second order).
- ``kernel``: the generated kernel as every sweep runs it: per-case coefficients, the energies per
  point with the fourth-order quadrature of docs/physics.md, the input energy, the signed work and
  the dissipation sums.
- ``kernel, no sums``: the same kernel generated without the energy sums, the integration alone
  (its numbers are not used).
- ``kernel, trapezoid sums``: the same kernel with the plain loop's trapezoid sums per point.

With ``--cpu NAME`` each variant is compiled for another CPU than this one (numba's
``NUMBA_CPU_NAME``, for example ``haswell`` for AVX2 code on an AVX-512 host). The rounds run
twice in turn, so that a ratio is read off one run.

    python benchmarks/kernel_vs_plain.py                   # about 2 min on 2 cores
    python benchmarks/kernel_vs_plain.py --cpu haswell     # the AVX2 code of the same loops
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile

N_CASES = 4096
DT = 1e-4
STEPS = max(1000, 2**23 // N_CASES)

PLAIN = r"""
import sys, time
import numpy as np
import numba as nb
from hte_sweep.study.models import builtin_library

N, DT, STEPS = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
system = builtin_library().system("iso10068_2012_model2", "z", 5.0)
M, C, K = np.diag(system.mass), np.asarray(system.damping), np.asarray(system.stiffness)
assert M.shape == (3, 3) and system.force_point == 2, "the loop is written for three points, force on the third"
Mi = np.linalg.inv(M)
P = tuple(float(x) for x in (*(-Mi @ K).ravel(), *(-Mi @ C).ravel(), Mi[2, 2], *np.diag(M), *np.diag(C), *np.diag(K)))


@nb.njit(fastmath={"contract"}, inline="always")
def chunk(lo, hi, n_steps, h, X, SC, ROT, S, P):
    (K00, K01, K02, K10, K11, K12, K20, K21, K22,
     C00, C01, C02, C10, C11, C12, C20, C21, C22, ml, M0, M1, M2, D0, D1, D2, E0, E1, E2) = P
    h2 = 0.5 * h
    h6 = h / 6.0
    u0a = X[0, lo:hi]; u1a = X[1, lo:hi]; u2a = X[2, lo:hi]
    v0a = X[3, lo:hi]; v1a = X[4, lo:hi]; v2a = X[5, lo:hi]
    sa = SC[0, lo:hi]; ca = SC[1, lo:hi]; cha = ROT[0, lo:hi]; sha = ROT[1, lo:hi]
    ia = S[0, lo:hi]; da = S[1, lo:hi]; ea = S[2, lo:hi]
    for _ in range(n_steps):
        for j in range(hi - lo):
            u0 = u0a[j]; u1 = u1a[j]; u2 = u2a[j]; v0 = v0a[j]; v1 = v1a[j]; v2 = v2a[j]
            s = sa[j]; c = ca[j]; ch = cha[j]; sh = sha[j]
            sm = s * ch + c * sh; cm = c * ch - s * sh
            s1 = sm * ch + cm * sh; c1 = cm * ch - sm * sh
            a0 = K00 * u0 + K01 * u1 + K02 * u2 + C00 * v0 + C01 * v1 + C02 * v2
            a1 = K10 * u0 + K11 * u1 + K12 * u2 + C10 * v0 + C11 * v1 + C12 * v2
            a2 = K20 * u0 + K21 * u1 + K22 * u2 + C20 * v0 + C21 * v1 + C22 * v2 + ml * s
            ia[j] += abs(M0 * a0 * v0) + abs(M1 * a1 * v1) + abs(M2 * a2 * v2)
            da[j] += abs(D0 * v0 * v0) + abs(D1 * v1 * v1) + abs(D2 * v2 * v2)
            ea[j] += abs(E0 * u0 * v0) + abs(E1 * u1 * v1) + abs(E2 * u2 * v2)
            x0 = u0 + h2 * v0; x1 = u1 + h2 * v1; x2 = u2 + h2 * v2
            y0 = v0 + h2 * a0; y1 = v1 + h2 * a1; y2 = v2 + h2 * a2
            b0 = K00 * x0 + K01 * x1 + K02 * x2 + C00 * y0 + C01 * y1 + C02 * y2
            b1 = K10 * x0 + K11 * x1 + K12 * x2 + C10 * y0 + C11 * y1 + C12 * y2
            b2 = K20 * x0 + K21 * x1 + K22 * x2 + C20 * y0 + C21 * y1 + C22 * y2 + ml * sm
            su0 = v0 + 2.0 * y0; su1 = v1 + 2.0 * y1; su2 = v2 + 2.0 * y2
            sv0 = a0 + 2.0 * b0; sv1 = a1 + 2.0 * b1; sv2 = a2 + 2.0 * b2
            x0 = u0 + h2 * y0; x1 = u1 + h2 * y1; x2 = u2 + h2 * y2
            y0 = v0 + h2 * b0; y1 = v1 + h2 * b1; y2 = v2 + h2 * b2
            b0 = K00 * x0 + K01 * x1 + K02 * x2 + C00 * y0 + C01 * y1 + C02 * y2
            b1 = K10 * x0 + K11 * x1 + K12 * x2 + C10 * y0 + C11 * y1 + C12 * y2
            b2 = K20 * x0 + K21 * x1 + K22 * x2 + C20 * y0 + C21 * y1 + C22 * y2 + ml * sm
            su0 += 2.0 * y0; su1 += 2.0 * y1; su2 += 2.0 * y2
            sv0 += 2.0 * b0; sv1 += 2.0 * b1; sv2 += 2.0 * b2
            x0 = u0 + h * y0; x1 = u1 + h * y1; x2 = u2 + h * y2
            y0 = v0 + h * b0; y1 = v1 + h * b1; y2 = v2 + h * b2
            b0 = K00 * x0 + K01 * x1 + K02 * x2 + C00 * y0 + C01 * y1 + C02 * y2
            b1 = K10 * x0 + K11 * x1 + K12 * x2 + C10 * y0 + C11 * y1 + C12 * y2
            b2 = K20 * x0 + K21 * x1 + K22 * x2 + C20 * y0 + C21 * y1 + C22 * y2 + ml * s1
            u0a[j] = u0 + h6 * (su0 + y0); u1a[j] = u1 + h6 * (su1 + y1); u2a[j] = u2 + h6 * (su2 + y2)
            v0a[j] = v0 + h6 * (sv0 + b0); v1a[j] = v1 + h6 * (sv1 + b1); v2a[j] = v2 + h6 * (sv2 + b2)
            sa[j] = s1; ca[j] = c1


@nb.njit(fastmath={"contract"}, parallel=True)
def advance(n_chunks, width, gap, n_steps, h, X, SC, ROT, S, P):
    for k in nb.prange(n_chunks):
        lo = k * (width + gap)
        chunk(lo, lo + width, n_steps, h, X, SC, ROT, S, P)


def aligned(rows, cols):
    buf = np.zeros(rows * cols + 8)
    at = (-buf.ctypes.data % 64) // 8
    return buf[at : at + rows * cols].reshape(rows, cols)


def run(threads, n_steps):
    # One chunk per thread; 64 unused lanes between chunks keep them off each other's cache lines.
    width, gap = N // threads, 64
    cols = threads * (width + gap)
    w = np.zeros(cols)
    for k in range(threads):
        w[k * (width + gap) : k * (width + gap) + width] = 2 * np.pi * np.linspace(10, 500, N)[k * width : (k + 1) * width]
    X, SC, ROT, S = aligned(6, cols), aligned(2, cols), aligned(2, cols), aligned(3, cols)
    SC[1] = 200.0
    ROT[0], ROT[1] = np.cos(0.5 * w * DT), np.sin(0.5 * w * DT)
    nb.set_num_threads(threads)
    t0 = time.perf_counter()
    advance(threads, width, gap, n_steps, DT, X, SC, ROT, S, P)
    return time.perf_counter() - t0, X


run(1, 10)
run(2, 10)
_, X = run(1, 2000)
assert np.all(np.isfinite(X)) and np.abs(X).max() > 0, "the plain loop went wrong"
for threads in (1, 2):
    best = min(run(threads, STEPS)[0] for _ in range(5))
    print(threads, best / (N * STEPS) * 1e9)
"""

KERNEL = r"""
import sys, time
import numpy as np
from hte_sweep.engine import integrators
from hte_sweep.engine.forcing import SINE
from hte_sweep.engine.kernels import energy, lanes
from hte_sweep.study.models import builtin_library

N, DT, STEPS, SUMS = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
if SUMS == "none":
    energy.sum_rows = lambda p: []
    energy.step_lines = lambda p, fp: []
elif SUMS == "trapezoid":
    energy.sum_rows = lambda p: [f"S{k}" for k in range(3)]
    def lines(p, fp):
        out = []
        for i in range(p):
            out.append(f"S0 += abs(v0{i} * a0{i})")
            out.append(f"S1 += abs(v0{i} * v0{i})")
            out.append(f"S2 += abs(u0{i} * v0{i})")
        return out
    energy.step_lines = lines
system = builtin_library().system("iso10068_2012_model2", "z", 5.0)
rk4 = integrators.get("rk4")
par = lanes.pack(rk4, SINE, [system] * N, np.linspace(10, 500, N), np.full(N, 200.0), DT)


def run(threads, n_steps):
    batch = lanes.Lanes(rk4, SINE, system.n_points, system.force_point, par)
    t0 = time.perf_counter()
    batch.run(n_steps, threads)
    return time.perf_counter() - t0, batch


run(1, 10)
_, batch = run(1, 2000)
assert np.all(np.isfinite(batch.buf)), "the kernel went wrong"
for threads in (1, 2):
    best = min(run(threads, STEPS)[0] for _ in range(5))
    print(threads, best / (N * STEPS) * 1e9)
"""

VARIANTS = {
    "plain": (PLAIN, []),
    "kernel": (KERNEL, ["full"]),
    "kernel, no sums": (KERNEL, ["none"]),
    "kernel, trapezoid sums": (KERNEL, ["trapezoid"]),
}


def measure(code: str, args: list[str], cpu: str | None) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "HTE_SWEEP_CACHE_DIR": cache, "NUMBA_CACHE_DIR": cache}
        if cpu:
            env["NUMBA_CPU_NAME"] = cpu
        out = subprocess.run(
            [sys.executable, "-c", code, str(N_CASES), str(DT), str(STEPS), *args],
            env=env,
            capture_output=True,
            text=True,
        )
        if out.returncode:
            raise SystemExit(f"{code.split(chr(10))[1]}... {args}: failed\n{out.stderr}")
        lines = out.stdout.split("\n")
        one, two = (float(line.split()[1]) for line in lines if line.strip())
        return one, two


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            info = f.read()
    except OSError:
        return platform.processor() or platform.machine()
    name = next((ln.split(":", 1)[1].strip() for ln in info.splitlines() if ln.startswith("model name")), "?")
    flags = next((ln.split(":", 1)[1].split() for ln in info.splitlines() if ln.startswith("flags")), [])
    vector = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "no AVX2"
    return f"{name} ({vector}, {os.cpu_count()} cpus)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cpu", help="compile for this CPU (NUMBA_CPU_NAME), e.g. haswell")
    args = parser.parse_args()
    print(f"{cpu_name()}; code for {args.cpu or 'this CPU'}; {N_CASES} cases, {STEPS} steps of {DT} s")
    best: dict[str, list[float]] = {name: [float("inf")] * 2 for name in VARIANTS}
    for _ in range(2):
        for name, (code, extra) in VARIANTS.items():
            for k, value in enumerate(measure(code, extra, args.cpu)):
                best[name][k] = min(best[name][k], value)
    plain = best["plain"]
    print(f"{'variant':<24} {'1 thread':>9} {'2 threads':>10} {'x plain (1, 2)':>16}")
    for name, (one, two) in best.items():
        print(f"{name:<24} {one:9.2f} {two:10.2f} {one / plain[0]:8.2f} {two / plain[1]:7.2f}")


if __name__ == "__main__":
    main()
