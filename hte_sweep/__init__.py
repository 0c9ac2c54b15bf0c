"""hte-sweep: batch parameter sweeps of energy flow in human-tool systems."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hte-sweep")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0"

from .api import simulate  # noqa: E402
from .analysis import dk  # noqa: E402

__all__ = ["simulate", "dk", "__version__"]
