"""``ds.hte``: the package's analysis and outputs as methods of a results dataset.

Importing :mod:`hte_sweep` registers the accessor once xarray is imported
(the package imports xarray only when it is used, so that the command line
starts fast); ``import hte_sweep.accessor`` registers it at once.

>>> import hte_sweep
>>> ds = hte_sweep.simulate(directions="z", integrator="harmonic")
>>> round(float(ds.hte.dk().sel(direction="z", kind="all")), 2)
184.94
>>> ds.hte.plot.dk_input().get_axes()[0].get_ylabel()
'$D_K$ [%]'
>>> print(ds.hte.report("markdown").splitlines()[0])
- **Store:** a dataset in memory (integrator harmonic, duration 300 s)
"""

from __future__ import annotations

import xarray as xr


class _Figures:
    """``ds.hte.plot(kind, **at)``, or ``ds.hte.plot.<kind>(**at)``: a figure of ``hte-sweep plot``."""

    def __init__(self, ds: xr.Dataset):
        self._ds = ds

    def __call__(self, kind: str = "dk_by_kind", **at):
        from hte_sweep.outputs.plots import plot

        return plot(self._ds, kind, **at)

    def __getattr__(self, kind: str):
        from hte_sweep.outputs.plots import KINDS_OF_FIGURES

        if kind not in KINDS_OF_FIGURES:
            raise AttributeError(f"no figure {kind!r}; the figures are {', '.join(KINDS_OF_FIGURES)}")
        return lambda **at: self(kind, **at)

    def __dir__(self):
        from hte_sweep.outputs.plots import KINDS_OF_FIGURES

        return list(KINDS_OF_FIGURES)


class HteAccessor:
    """The analysis of a results dataset (from ``simulate``, ``run`` or a store): ``dk``, ``energy``
    (with the sums over kinds and directions), ``ensemble``, ``select``, ``report`` and ``plot``."""

    def __init__(self, ds: xr.Dataset):
        self._ds = ds

    def dk(self, numerator: str | None = None, denominator: str | None = None) -> xr.DataArray:
        """:func:`hte_sweep.dk` of the dataset."""
        from hte_sweep.analysis.ratios import dk
        from hte_sweep.study.models import DEFAULT_DENOMINATOR, DEFAULT_NUMERATOR

        return dk(self._ds, numerator or DEFAULT_NUMERATOR, denominator or DEFAULT_DENOMINATOR)

    def energy(self) -> xr.DataArray:
        """:func:`hte_sweep.energy_with_sums` of the dataset."""
        from hte_sweep.analysis.ratios import energy_with_sums

        return energy_with_sums(self._ds)

    def ensemble(self, confidence: float = 0.95) -> xr.Dataset:
        """:func:`hte_sweep.ensemble` of the dataset (random forces)."""
        from hte_sweep.analysis.ensemble import ensemble

        return ensemble(self._ds, confidence)

    def select(self, **at):
        """:func:`hte_sweep.select_point` of the dataset."""
        from hte_sweep.analysis.ratios import select_point

        return select_point(self._ds, **at)

    def report(self, format: str = "text", **at) -> str:
        """:func:`hte_sweep.report` of the dataset."""
        from hte_sweep.outputs.report import report

        return report(self._ds, format, **at)

    @property
    def plot(self) -> _Figures:
        """The figures: ``ds.hte.plot("dk_input")`` or ``ds.hte.plot.dk_input()``, keywords picking the grid point."""
        return _Figures(self._ds)


def register() -> None:
    """Register ``ds.hte`` (once)."""
    if not hasattr(xr.Dataset, "hte"):
        xr.register_dataset_accessor("hte")(HteAccessor)


register()
