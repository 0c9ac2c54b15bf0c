"""Results: computing a study's cases, the registry of result variables, the labelled dataset.

Internal: not part of the public API (see :mod:`hte_sweep`); the registry
:mod:`hte_sweep.results.variables` is public, as ``hte_sweep.variables``.
"""
