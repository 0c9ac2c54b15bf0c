"""Figures and a CSV table of the driving-point mechanical impedance (DPMI).

Internal: not part of the public API (see :mod:`hte_sweep`); the command `hte-sweep impedance` draws
with it.

Input: the dataset of :func:`hte_sweep.impedance`, dims (model,
direction, frequency). :func:`impedance_figures` draws one figure per
direction, every model on the same axes: |Z| [N s/m] over a logarithmic
frequency axis above, the phase of Z [degrees] below, with ISO 10068's
range of validity (10-500 Hz) left unshaded. |Z| is on a logarithmic axis
when it spans more than a factor of 20, else on a linear one. Figures are drawn on Agg
canvases (no display, no pyplot state). :func:`impedance_csv` gives the
same numbers as a tidy table, one row per (model, direction, frequency).

>>> import tempfile
>>> from hte_sweep.analysis.impedance import impedance
>>> ds = impedance(["iso10068_2012_model1", "iso10068_2012_model2"], ["x", "z"], [10.0, 100.0])
>>> [p.name for p in impedance_figures(ds, tempfile.mkdtemp())]
['dpmi_x.png', 'dpmi_z.png']
>>> print(impedance_csv(ds).splitlines()[1])
iso10068_2012_model1,x,10,23.04105,24.83927,33.88037,47.15083,0.5392229
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, LogLocator, MultipleLocator, NullFormatter

from hte_sweep.analysis.ratios import model_labels
from hte_sweep.errors import InputError
from hte_sweep.outputs.figures import new_figure, save_per_direction
from hte_sweep.study.cases import on_grid_dims

FIGSIZE = (8.0, 6.4)  # inches; 1200 x 960 pixels at DPI
ISO10068_RANGE = (10.0, 500.0)  # Hz: the frequencies the models are stated for
MODEL_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
MODEL_STYLES = ("-", "--", "-.", ":")
OUTSIDE_STYLE: dict[str, Any] = {"color": "0.92", "zorder": 0, "linewidth": 0}
MINOR_LABEL_DECADES = 3.0  # label 2 and 5 of each decade of frequency up to this many decades
PLAIN = FuncFormatter(lambda value, _: f"{value:g}")  # 0.01, 20, 500, 1e+06
LOG_SCALE_SPAN = 20.0  # |Z| on a log axis when it spans more than this factor

CSV_COLUMNS = (
    "model",
    "direction",
    "frequency_Hz",
    "impedance_real_N_s_per_m",
    "impedance_imag_N_s_per_m",
    "impedance_magnitude_N_s_per_m",
    "impedance_phase_deg",
    "apparent_mass_magnitude_kg",
)


def _check(ds):
    import xarray as xr

    if not isinstance(ds, xr.Dataset):
        raise InputError(f"ds: expected the xarray Dataset of measures.impedance, got {type(ds).__name__}")
    if "impedance" not in ds.data_vars:
        raise InputError("ds: no variable 'impedance'; expected the dataset of measures.impedance")
    dims = tuple(ds["impedance"].dims)
    if sorted(dims) != sorted(("model", "direction", "frequency")):
        raise InputError(f"ds: impedance has dims {dims}; expected model, direction, frequency")
    return ds.transpose("model", "direction", "frequency")


def _shade_outside_range(ax, low: float, high: float):
    lo, hi = ISO10068_RANGE
    if low < lo:
        ax.axvspan(low, min(lo, high), **OUTSIDE_STYLE)
    if high > hi:
        ax.axvspan(max(hi, low), high, **OUTSIDE_STYLE)


@on_grid_dims
def impedance_figure(ds, direction: str) -> Figure:
    """The DPMI of every model of ``ds`` in one ``direction``: magnitude and phase panels."""
    ds = _check(ds)
    sub = ds.sel(direction=direction)
    f = sub["frequency"].values
    order = np.argsort(f)
    f = f[order]
    figure = new_figure(FIGSIZE)
    ax_mag, ax_phase = figure.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    labels = model_labels(ds)
    for i, model in enumerate(str(m) for m in sub["model"].values):
        z = sub["impedance"].sel(model=model).values[order]
        style = {
            "color": MODEL_COLORS[i % len(MODEL_COLORS)],
            "linestyle": MODEL_STYLES[(i // len(MODEL_COLORS)) % len(MODEL_STYLES)],
            "linewidth": 1.6,
            "label": labels.get(model, model),
        }
        marker = {"marker": "o", "markersize": 3} if len(f) <= 40 else {}
        ax_mag.plot(f, np.abs(z), **style, **marker)
        ax_phase.plot(f, np.degrees(np.angle(z)), **style, **marker)
    low, high = float(f[0]), float(f[-1])
    few_decades = high / low <= 10.0**MINOR_LABEL_DECADES
    for ax in (ax_mag, ax_phase):
        ax.set_xscale("log")
        if few_decades:  # labels at 2 and 5 of each decade too: 20, 50, 200, 500 Hz read off directly
            ax.xaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
        if high > low:
            ax.set_xlim(low, high)
            _shade_outside_range(ax, low, high)
        ax.grid(which="major", alpha=0.35)
        ax.grid(which="minor", alpha=0.15)
    ax_phase.xaxis.set_major_formatter(PLAIN)  # 10, 100, 1000 Hz rather than powers of ten
    ax_phase.xaxis.set_minor_formatter(PLAIN if few_decades else NullFormatter())
    ax_phase.tick_params(axis="x", which="minor", labelsize="medium")  # as large as the decades
    magnitudes = np.abs(sub["impedance"].values)
    magnitudes = magnitudes[np.isfinite(magnitudes) & (magnitudes > 0)]
    if magnitudes.size and magnitudes.max() / magnitudes.min() > LOG_SCALE_SPAN:
        ax_mag.set_yscale("log")
        ax_mag.yaxis.set_major_formatter(PLAIN)
        ax_mag.yaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
        ax_mag.yaxis.set_minor_formatter(PLAIN)
        ax_mag.tick_params(axis="y", which="minor", labelsize="medium")
    else:  # a narrow range reads better on a linear axis from 0
        ax_mag.set_ylim(0, magnitudes.max() * 1.08 if magnitudes.size else 1.0)
    ax_mag.set_ylabel("|Z| [N s/m]")
    phases = np.degrees(np.angle(sub["impedance"].values))
    if np.all(np.abs(phases[np.isfinite(phases)]) <= 90.0):
        ax_phase.set_ylim(-90, 90)
    ax_phase.yaxis.set_major_locator(MultipleLocator(30))
    ax_phase.set_ylabel("phase of Z [degrees]")
    ax_phase.set_xlabel("frequency [Hz]")
    handles, labels = ax_mag.get_legend_handles_labels()
    lo, hi = ISO10068_RANGE
    if low < lo or high > hi:
        handles.append(Patch(facecolor=OUTSIDE_STYLE["color"], edgecolor="0.7"))
        labels.append(f"outside ISO 10068 range ({lo:g}-{hi:g} Hz)")
    figure.legend(handles, labels, fontsize=8, loc="outside lower center", ncols=min(len(handles), 3))
    figure.suptitle(
        f"Driving-point mechanical impedance Z = F/v, direction {direction}\n"
        "hand-arm chain alone (no tool mass), at the tool point",
        fontsize=10,
    )
    return figure


@on_grid_dims
def impedance_figures(ds, out_dir, formats=("png",)) -> list[Path]:
    """Write ``dpmi_<direction>.<format>`` to ``out_dir`` (created if needed) per direction of ``ds``.

    ``formats``: any of png, svg, pdf. Returns the files written, in order
    of direction, then format.
    """
    return save_per_direction(_check(ds), impedance_figure, out_dir, "dpmi", formats)


@on_grid_dims
def impedance_csv(ds) -> str:
    """The DPMI of ``ds`` as CSV text: a header, then one row per (model, direction, frequency).

    Columns: model, direction, frequency [Hz], real and imaginary part,
    magnitude [N s/m] and phase [degrees] of Z, and |apparent mass| [kg];
    numbers to 7 significant figures.
    """
    ds = _check(ds)
    z = ds["impedance"].values
    f = ds["frequency"].values
    m_app = np.abs(z / (1j * 2.0 * np.pi * f))
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for i, model in enumerate(str(m) for m in ds["model"].values):
        for j, direction in enumerate(str(d) for d in ds["direction"].values):
            for k, freq in enumerate(f):
                v = z[i, j, k]
                writer.writerow(
                    [model, direction]
                    + [f"{x:.7g}" for x in (freq, v.real, v.imag, abs(v), np.degrees(np.angle(v)), m_app[i, j, k])]
                )
    return out.getvalue()
