"""The numerical engine: integrators, forcing kinds, generated kernels and the periodic steady state.

Internal: not part of the public API (see :mod:`hte_sweep`); the registries
:mod:`hte_sweep.engine.integrators` and :mod:`hte_sweep.engine.forcing` are
public, as ``hte_sweep.integrators`` and ``hte_sweep.forcing``.

The engine works on arrays and assembled systems; it knows nothing of
configs, studies or stores, so every later stage may use it.
"""
