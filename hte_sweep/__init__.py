"""hte-sweep: batch parameter sweeps of energy flow in human-tool systems.

>>> import hte_sweep
>>> ds = hte_sweep.simulate(integrator="harmonic")  # the seed study, steady state
>>> d_k = hte_sweep.dk(ds).sel(direction="total", kind="all")
>>> round(d_k.squeeze().item(), 2)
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
_LAZY = {"simulate": ".api", "dk": ".analysis"}

__all__ = ["simulate", "dk", "__version__"]


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
