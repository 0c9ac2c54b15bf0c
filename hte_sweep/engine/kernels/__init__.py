"""The generated batch kernels of the time-stepping integrators.

Internal: not part of the public API (see :mod:`hte_sweep`).

:mod:`.codegen` composes a kernel's source from the lines of a forcing
(:mod:`hte_sweep.engine.forcing`), an integrator (:mod:`hte_sweep.engine.integrators`)
and the energy sums (:mod:`.energy`, which owns the whole quadrature),
checks it and compiles it; :mod:`.terms` is the system's part of those
lines; :mod:`.lanes` packs cases into lanes and runs the kernels on threads;
:mod:`.intrinsics` holds the LLVM helpers the kernels call.
"""
