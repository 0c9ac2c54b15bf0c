"""Analysis of results: D_K and the energy ratios, exposure, impedance, Sobol indices.

``hte_sweep.analysis.dk`` and the other helpers of D_K
(:mod:`hte_sweep.analysis.ratios`) are public, as are ``hte_sweep.exposure``,
``hte_sweep.daily_exposure`` and ``hte_sweep.impedance``; the modules
themselves are internal.
"""


def __getattr__(name):
    # ``hte_sweep.analysis.dk`` and the other helpers of D_K, as before the package was split.
    from importlib import import_module

    try:
        return getattr(import_module("hte_sweep.analysis.ratios"), name)
    except AttributeError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
