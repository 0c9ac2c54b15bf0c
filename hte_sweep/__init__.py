"""hte-sweep: batch parameter sweeps of energy flow in human-tool systems.

The public API is what this package exports (``__all__``): ``simulate``
(a grid in this process), ``run`` (a sweep from a config into its zarr
store, on dask, resumable), ``sensitivity`` (a Sobol study from a config, its
indices), ``trace`` (one case's motion), ``dk`` and the
analysis helpers, the vibration measures ``wh``, ``exposure``,
``daily_exposure`` and ``impedance``, ``fit_impedance`` (a model fitted to
measured impedance), the glove transmissibility ``transmissibility`` (ISO 10819), ``report`` (the
tables of ``hte-sweep report`` as text, markdown, csv, json or HTML), ``compare`` (two
results case by case), ``ensemble`` (means and confidence intervals over the realisations of
random forces), ``plot`` (a figure of ``hte-sweep plot`` as a matplotlib Figure), the accessor
``ds.hte`` of every results dataset (:mod:`hte_sweep.accessor`), the warning categories
``ValidityRangeWarning`` (frequencies outside ISO 10068's 10-500 Hz) and
``PlausibilityWarning`` (a tool mass or duration that hints at a unit mistake), and the
registries that extensions plug into, ``hte_sweep.integrators``,
``hte_sweep.forcing`` and ``hte_sweep.variables``. Every other module is internal.

>>> import hte_sweep
>>> ds = hte_sweep.simulate(integrator="harmonic")  # the seed study, steady state
>>> d_k = hte_sweep.dk(ds).sel(direction="total", kind="all")
>>> round(d_k.item(), 2)
146.85
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hte-sweep")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0"

# Imported on first use: worker processes and the command line start
# faster without loading xarray before they need it.
_LAZY = {
    "simulate": ".inprocess",
    "run": ".sweep.python_api",
    "sensitivity": ".analysis.sensitivity_study",
    "trace": ".tracing",
    "dk": ".analysis.ratios",
    "energy_with_sums": ".analysis.ratios",
    "grid_point": ".analysis.ratios",
    "select_point": ".analysis.ratios",
    "missing_cases": ".analysis.ratios",
    "status_notes": ".analysis.ratios",
    "validate": ".results.variables",
    "wh": ".results.measures",
    "exposure": ".analysis.exposure",
    "daily_exposure": ".analysis.exposure",
    "impedance": ".analysis.impedance",
    "fit_impedance": ".analysis.fit",
    "transmissibility": ".analysis.transmissibility",
    "report": ".outputs.report",
    "compare": ".analysis.compare",
    "ensemble": ".analysis.ensemble",
    "plot": ".outputs.plots",
    "ValidityRangeWarning": ".study.build",
    "PlausibilityWarning": ".study.build",
}
# The registries that extensions plug into (and the helpers of D_K), by their public names.
_SUBMODULES = {
    "analysis": ".analysis",
    "forcing": ".engine.forcing",
    "integrators": ".engine.integrators",
    "variables": ".results.variables",
}

__all__ = [*_LAZY, *_SUBMODULES, "__version__"]


def _register_accessor_with_xarray() -> None:
    """``ds.hte`` (:mod:`hte_sweep.accessor`) as soon as xarray is imported, without importing it here:
    at once if it is, else by a hook that runs once xarray's module has loaded."""
    import sys

    if "xarray" in sys.modules:
        import_module(".accessor", __name__)
        return
    from importlib.abc import MetaPathFinder

    class _AfterXarray(MetaPathFinder):
        def find_spec(self, fullname, path, target=None):
            if fullname != "xarray":
                return None
            sys.meta_path.remove(self)
            from importlib.util import find_spec

            spec = find_spec(fullname)
            if spec is None or spec.loader is None:
                return spec
            loader = spec.loader
            original = loader.exec_module

            def exec_module(module):
                original(module)
                import_module(".accessor", __name__)

            loader.exec_module = exec_module
            return spec

    sys.meta_path.insert(0, _AfterXarray())


_register_accessor_with_xarray()


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name], __name__), name)
    if name in _SUBMODULES:
        return import_module(_SUBMODULES[name], __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
