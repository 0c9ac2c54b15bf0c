"""Figures and tables of glove transmissibility (ISO 10819:2013).

Internal: not part of the public API (see :mod:`hte_sweep`); the command ``hte-sweep glove`` draws with it.

Input: the dataset of :func:`hte_sweep.transmissibility`. :func:`glove_figures`
draws one figure per direction, one panel per model, every glove a curve of
|TR| over a logarithmic frequency axis with its band values marked, the
ranges of TR_M and TR_H and their limits, and the frequencies outside ISO
10068's range of validity shaded. :func:`glove_csv` gives |TR| per band and
the band means as a tidy table.

>>> import tempfile, warnings
>>> from hte_sweep.analysis.transmissibility import transmissibility
>>> with warnings.catch_warnings():
...     warnings.simplefilter("ignore")
...     ds = transmissibility("iso10068_2012_model1", "z", glove={"stiffness": 1e5, "damping": 100.0})
>>> [p.name for p in glove_figures(ds, tempfile.mkdtemp())]
['glove_tr_z.png']
>>> print(glove_csv(ds).splitlines()[-1])
glove,iso10068_2012_model1,z,TR_H,0.3390,yes
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator

from hte_sweep.analysis.transmissibility import TR_H_LIMIT, TR_M_LIMIT
from hte_sweep.errors import InputError
from hte_sweep.outputs.figures import new_figure, save_per_direction
from hte_sweep.study.cases import on_grid_dims

PANEL_SIZE = (6.0, 4.2)  # inches per model
ISO10068_HIGH = 500.0  # Hz: above it the hand-arm models are not validated
M_RANGE, H_RANGE = (25.0, 200.0), (200.0, 1250.0)  # Hz, nominal
COLORS = ("0.3", "tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink")
PLAIN = FuncFormatter(lambda value, _: f"{value:g}")
CSV_COLUMNS = ("glove", "model", "direction", "band_Hz", "transmissibility", "meets_iso10819")


def _check(ds):
    import xarray as xr

    if not isinstance(ds, xr.Dataset) or "band_transmissibility" not in ds.data_vars:
        raise InputError("ds: expected the dataset of hte_sweep.transmissibility")
    return ds.transpose("glove", "model", "direction", ...)


@on_grid_dims
def glove_figure(ds, direction: str) -> Figure:
    """|TR| of every glove of ``ds`` in one ``direction``, a panel per model."""
    ds = _check(ds)
    sub = ds.sel(direction=direction)
    models = [str(m) for m in sub["model"].values]
    figure = new_figure((PANEL_SIZE[0], PANEL_SIZE[1] * len(models) + 0.8))
    axes = np.atleast_1d(figure.subplots(len(models), 1, sharex=True, squeeze=False)[:, 0])
    f = sub["frequency"].values
    order = np.argsort(f)
    bands = sub["band"].values
    for ax, model in zip(axes, models):
        for g, glove in enumerate(str(v) for v in sub["glove"].values):
            one = sub.sel(model=model, glove=glove)
            color = COLORS[g % len(COLORS)]
            label = f"{glove}: TR_M {float(one.tr_m):.2f}, TR_H {float(one.tr_h):.2f}" + (
                " (meets ISO 10819)" if bool(one.meets_iso10819) else ""
            )
            if len(f) > 1:
                ax.plot(f[order], one["transmissibility_magnitude"].values[order], color=color, linewidth=1.4)
            ax.plot(bands, one["band_transmissibility"].values, "o", color=color, markersize=3, label=label)
        ax.hlines(TR_M_LIMIT, *M_RANGE, color="k", linestyle="--", linewidth=0.9)
        ax.hlines(TR_H_LIMIT, *H_RANGE, color="k", linestyle=":", linewidth=0.9)
        high = max(float(np.max(f)), float(bands.max())) * 1.05
        ax.axvspan(ISO10068_HIGH, high, color="0.92", zorder=0, linewidth=0)
        ax.set_xscale("log")
        ax.set_xlim(min(float(np.min(f)), float(bands.min())) / 1.05, high)
        ax.xaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
        ax.xaxis.set_major_formatter(PLAIN)
        ax.xaxis.set_minor_formatter(PLAIN)
        ax.grid(which="both", alpha=0.25)
        ax.set_ylim(bottom=0)
        ax.set_ylabel("|TR| = |a_palm / a_handle|")
        ax.set_title(f"{model}, direction {direction}", fontsize=9)
        ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("frequency [Hz]")
    figure.suptitle(
        f"Glove transmissibility to the palm ({ds.attrs.get('contact', 'single')} contact)\n"
        f"ISO 10819 limits: TR_M {TR_M_LIMIT:g} (25-200 Hz, dashed), TR_H {TR_H_LIMIT:g} (200-1250 Hz, dotted)\n"
        f"shaded: above {ISO10068_HIGH:g} Hz, outside the hand-arm models' validity",
        fontsize=8,
    )
    return figure


@on_grid_dims
def glove_figures(ds, out_dir, formats=("png",)) -> list[Path]:
    """Write ``glove_tr_<direction>.<format>`` to ``out_dir`` (created if needed) per direction of ``ds``."""
    return save_per_direction(_check(ds), glove_figure, out_dir, "glove_tr", formats)


@on_grid_dims
def glove_csv(ds) -> str:
    """|TR| per (glove, model, direction, band), then rows ``TR_M`` and ``TR_H`` in the band column;
    the last column says whether the glove meets ISO 10819 (on every row of that glove and chain)."""
    ds = _check(ds)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for glove in ds["glove"].values:
        for model in ds["model"].values:
            for direction in ds["direction"].values:
                one = ds.sel(glove=glove, model=model, direction=direction)
                meets = "yes" if bool(one.meets_iso10819) else "no"
                rows = [(f"{b:.4g}", v) for b, v in zip(ds["band"].values, one["band_transmissibility"].values)]
                rows += [("TR_M", float(one.tr_m)), ("TR_H", float(one.tr_h))]
                for band, value in rows:
                    writer.writerow([glove, model, direction, band, f"{value:.4f}", meets])
    return out.getvalue()
