"""Figures of D_K and energies from a results dataset, as PNG and SVG.

Internal: not part of the public API (see :mod:`hte_sweep`).

Figures are drawn on Agg canvases (no display, no pyplot state):

1. ``dk_by_kind_*``: D_K per kind and direction at one grid point, grouped
   bars with the 100 % line (the article's Figure 3);
2. ``dk_input_*``: D_K of the energy input of each direction and of the total
   (the article's Figure 4);
3. ``dk_vs_frequency_*``: D_K versus frequency, a panel per direction, a line
   per kind, one figure per (amplitude, tool mass);
4. ``energy_vs_frequency_*``: energy per kind versus frequency, one figure per
   model and (amplitude, tool mass);
5. ``dk_input_by_forcing_*`` (with several waveforms): D_K of the energy input
   per direction and of the total, grouped bars per waveform;
6. ``measures_vs_frequency_*``: the W_h-weighted acceleration a_hw (with the
   unweighted rms) and the absorbed power versus frequency, a panel per
   direction and one for x, y and z together (a_hv and the summed power),
   a line per model, one figure per (amplitude, tool mass).

With several waveforms every figure of 1-4 and 6 comes once per waveform, its
file name tagged with the waveform's name.

A value axis is logarithmic when the values span more than a factor of
:data:`LOG_SCALE_SPAN` (D_K of elasticity can be 90 times that of inertia),
else linear. Cases not computed leave gaps (lines) or "n/a" (bars).

>>> import tempfile, hte_sweep
>>> ds = hte_sweep.simulate(integrator="harmonic")
>>> files, notes = write_figures(ds, tempfile.mkdtemp())
>>> sorted(f.name for f in files)[:2]
['dk_by_kind_f30Hz_F200N_m5kg.png', 'dk_by_kind_f30Hz_F200N_m5kg.svg']
>>> notes
['figures versus frequency skipped: the store has a single frequency (30 Hz)']
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter, LogLocator, ScalarFormatter

from .analysis import (ALL_KINDS, TOTAL_DIRECTION, UNITS, dk, energy_with_sums, grid_point,
                       match_point, model_pairs, point_dims, point_label, status_notes)
from .cases import SCALE_PREFIX
from .measures import ACTION_VALUE, LIMIT_VALUE, MEASURES
from .models import DIRECTIONS
from .variables import KINDS, STATUS_NOT_COMPUTED

DPI = 150
BAR_FIGSIZE = (8.0, 4.8)         # inches; 1200 x 720 pixels at DPI
FREQUENCY_FIGSIZE = (10.0, 7.5)  # 1500 x 1125 pixels
FORMATS = ("png", "svg")
LOG_SCALE_SPAN = 20.0

KIND_STYLE = {
    "inertia": {"color": "tab:blue", "label": "inertia"},
    "dissipation": {"color": "tab:orange", "label": "dissipation"},
    "elasticity": {"color": "tab:green", "label": "elasticity"},
    ALL_KINDS: {"color": "black", "linestyle": "--", "label": "input (all kinds)"},
}
DIRECTION_COLORS = {"x": "tab:red", "y": "tab:purple", "z": "tab:cyan", TOTAL_DIRECTION: "0.45"}
REFERENCE_STYLE = {"color": "0.3", "linewidth": 1.0, "linestyle": ":", "zorder": 0}
MODEL_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
UNWEIGHTED_STYLE = {"linestyle": "--", "linewidth": 1.0, "alpha": 0.8}
EXPOSURE_VALUE_STYLES = {ACTION_VALUE: {"color": "tab:olive", "linestyle": "-.", "linewidth": 1.0},
                         LIMIT_VALUE: {"color": "tab:red", "linestyle": "-.", "linewidth": 1.0}}
DK_LABEL = r"$D_K$ [%]"
PLAIN = FuncFormatter(lambda value, _: f"{value:g}")   # 0.001, 0.2, 5, 10


def figure_pixels(figsize: tuple[float, float]) -> tuple[int, int]:
    """(height, width) in pixels of a saved PNG, as ``matplotlib.image.imread`` gives them.

    >>> figure_pixels(BAR_FIGSIZE)
    (720, 1200)
    """
    return round(figsize[1] * DPI), round(figsize[0] * DPI)


def _new_figure(figsize) -> Figure:
    figure = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _wide_range(values) -> bool:
    positive = np.asarray(values, dtype=float)
    positive = positive[np.isfinite(positive) & (positive > 0)]
    return positive.size > 1 and positive.max() / positive.min() > LOG_SCALE_SPAN


def _has_data(values) -> bool:
    return bool(np.isfinite(np.asarray(values, dtype=float)).any())


def _scale_key(dim: str) -> str:
    return dim[len(SCALE_PREFIX):].replace("__", ":")


def _point_text(point: dict[str, float]) -> str:
    symbols = {"frequency": "$f$", "amplitude": "$F_0$", "tool_mass": "$m_N$"}
    return ", ".join(f"{symbols[d]} = {v:g} {UNITS[d]}" if d in symbols else f"{_scale_key(d)} $\\times$ {v:g}"
                     for d, v in point.items())


def _point_tag(point: dict[str, float]) -> str:
    letters = {"frequency": "f", "amplitude": "F", "tool_mass": "m"}
    return "_".join(f"{letters[d]}{v:g}{UNITS[d]}" if d in letters else f"{d[len(SCALE_PREFIX):]}x{v:g}"
                    for d, v in point.items())


def _bars(ax, positions, values, width, **style):
    """Bars with their values printed above; "n/a" at the foot of a missing one."""
    values = np.asarray(values, dtype=float)
    ax.bar(positions, values, width, **style)
    for x, v in zip(positions, values):
        if np.isfinite(v):
            ax.annotate(f"{v:.0f}", (x, v), xytext=(0, 2), textcoords="offset points",
                        ha="center", va="bottom", fontsize=7)
        else:
            ax.annotate("n/a", (x, 0.01), xycoords=("data", "axes fraction"), ha="center",
                        va="bottom", fontsize=7)


def _log_value_axis(ax):
    ax.set_yscale("log")
    # Minor ticks at 2 and 5 of each decade read as well as all eight and draw in half the time.
    ax.yaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))


def _finish_value_axis(ax, values, label: str, reference: float | None = None):
    if _wide_range(values):
        _log_value_axis(ax)
        low, high = ax.get_ylim()
        ax.set_ylim(low, high * 2.0)  # room for the value labels
    else:
        finite = np.asarray(values, dtype=float)
        finite = finite[np.isfinite(finite)]
        top = max(finite.max() if finite.size else 0.0, reference or 0.0)
        ax.set_ylim(0, top * 1.15 if top > 0 else 1.0)
    if reference is not None:
        ax.axhline(reference, **REFERENCE_STYLE)
    ax.set_ylabel(label)
    ax.grid(axis="y", alpha=0.3)


def dk_by_kind_figure(dk_point: xr.DataArray, subtitle: str) -> Figure:
    """Figure 1: grouped bars of D_K [%] per direction (groups) and kind (bars).

    ``dk_point`` is :func:`~hte_sweep.analysis.dk` at one grid point, dims (direction, kind).
    """
    directions = [d for d in dk_point.direction.values if d != TOTAL_DIRECTION]
    values = dk_point.sel(direction=directions, kind=list(KINDS))
    figure = _new_figure(BAR_FIGSIZE)
    ax = figure.add_subplot()
    width = 0.8 / len(KINDS)
    centers = np.arange(len(directions))
    for i, kind in enumerate(KINDS):
        _bars(ax, centers + (i - (len(KINDS) - 1) / 2) * width, values.sel(kind=kind).values, width,
              color=KIND_STYLE[kind]["color"], label=KIND_STYLE[kind]["label"])
    _finish_value_axis(ax, values.values, DK_LABEL, reference=100.0)
    ax.set_xticks(centers, directions)
    ax.set_xlabel("direction of vibration")
    ax.legend(handles=ax.get_legend_handles_labels()[0] + [Line2D([], [], **REFERENCE_STYLE)],
              labels=[KIND_STYLE[k]["label"] for k in KINDS] + ["100 % (equal energy)"],
              fontsize=8, loc="upper left")
    ax.set_title(f"$D_K$ per kind of energy and direction\n{subtitle}", fontsize=10)
    return figure


def dk_input_figure(dk_point: xr.DataArray, subtitle: str) -> Figure:
    """Figure 2: bars of D_K [%] of the energy input per direction and of the total."""
    values = dk_point.sel(kind=ALL_KINDS)
    directions = [str(d) for d in values.direction.values]
    figure = _new_figure(BAR_FIGSIZE)
    ax = figure.add_subplot()
    centers = np.arange(len(directions))
    _bars(ax, centers, values.values, 0.6, color=[DIRECTION_COLORS.get(d, "tab:gray") for d in directions])
    _finish_value_axis(ax, values.values, DK_LABEL, reference=100.0)
    ax.set_xticks(centers, [d if d != TOTAL_DIRECTION else "total (sum)" for d in directions])
    ax.set_xlabel("direction of vibration")
    ax.legend(handles=[Line2D([], [], **REFERENCE_STYLE)], labels=["100 % (equal energy)"],
              fontsize=8, loc="upper left")
    ax.set_title(f"$D_K$ of the energy input (inertia + dissipation + elasticity) per direction"
                 f"\n{subtitle}", fontsize=10)
    return figure


def _panel_directions(values: xr.DataArray) -> list[str]:
    """Directions with a panel: each one, and the total when there are several."""
    directions = [str(d) for d in values.direction.values if d != TOTAL_DIRECTION]
    return directions + [TOTAL_DIRECTION] if len(directions) > 1 else directions


def _frequency_panels(values: xr.DataArray, ylabel: str, title: str, reference: float | None,
                      sharey: bool) -> Figure:
    """A panel per direction of ``values`` (direction, frequency, kind), a line per kind."""
    directions = _panel_directions(values)
    n_rows, n_cols = (2, 2) if len(directions) == 4 else (1, len(directions))
    figure = _new_figure(FREQUENCY_FIGSIZE)
    axes = figure.subplots(n_rows, n_cols, sharex=True, sharey=sharey, squeeze=False).ravel()
    frequency = values.frequency.values
    summed = " + ".join(d for d in directions if d != TOTAL_DIRECTION)
    for ax, direction in zip(axes, directions):
        log_values = _wide_range((values if sharey else values.sel(direction=direction)).values)
        for kind in (*KINDS, ALL_KINDS):
            ax.plot(frequency, values.sel(direction=direction, kind=kind).values, marker="o",
                    markersize=3, **KIND_STYLE[kind])
        if not _has_data(values.sel(direction=direction).values):
            ax.text(0.5, 0.5, "no computed cases", transform=ax.transAxes, ha="center", va="center",
                    color="0.4")
        if reference is not None:
            ax.axhline(reference, **REFERENCE_STYLE)
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(ScalarFormatter())  # 10, 100 Hz rather than powers of ten
        if log_values:
            _log_value_axis(ax)
        ax.grid(which="both", alpha=0.25)
        ax.set_title(f"total ({summed})" if direction == TOTAL_DIRECTION else f"direction {direction}",
                     fontsize=9)
    for ax in axes[-n_cols:]:
        ax.set_xlabel("frequency [Hz]")
    for ax in (axes if not sharey else axes[::n_cols]):
        ax.set_ylabel(ylabel)
    handles = [Line2D([], [], marker="o", markersize=3, **KIND_STYLE[k]) for k in (*KINDS, ALL_KINDS)]
    if reference is not None:
        handles.append(Line2D([], [], label="100 % (equal energy)", **REFERENCE_STYLE))
    figure.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8)
    figure.suptitle(title, fontsize=10)
    return figure


def dk_frequency_figure(dk_slice: xr.DataArray, subtitle: str) -> Figure:
    """Figure 3: D_K [%] versus frequency; ``dk_slice`` has dims (direction, frequency, kind).

    Each panel has its own value axis: D_K of one direction can be a
    hundred times that of another.
    """
    return _frequency_panels(dk_slice, DK_LABEL, f"$D_K$ versus frequency\n{subtitle}", 100.0,
                             sharey=False)


def energy_frequency_figure(energy_slice: xr.DataArray, subtitle: str) -> Figure:
    """Figure 4: energy [J] per kind versus frequency of one model, dims (direction, frequency, kind).

    The panels share their value axis, so directions compare at a glance.
    """
    return _frequency_panels(energy_slice, "energy [J]", f"Energy per kind versus frequency\n{subtitle}",
                             None, sharey=True)


def measures_frequency_figure(values: xr.Dataset, subtitle: str) -> Figure:
    """Figure 6: a_hw [m/s^2] (with the unweighted rms, dashed) and absorbed power [W] versus frequency.

    ``values`` holds the variables of :data:`~hte_sweep.measures.MEASURES` with dims
    (model, direction, frequency). A column per direction and, when x, y and z
    are all there, one for the three at once: a_hv = sqrt(a_hwx^2 + a_hwy^2 +
    a_hwz^2) with the EU action and limit values of A(8) (which a_hv is for
    8 h a day), and the power summed over the directions. The rows share
    their value axis, so directions compare at a glance.
    """
    directions = [str(d) for d in values.direction.values]
    together = all(d in directions for d in DIRECTIONS)
    columns = directions + (["together"] if together else [])
    figure = _new_figure(FREQUENCY_FIGSIZE)
    axes = figure.subplots(2, len(columns), sharex=True, sharey="row", squeeze=False)
    frequency = values.frequency.values
    models = [str(m) for m in values.model.values]
    rows = {"weighted": [], "power": []}   # every value drawn, for the choice of scale
    for c, column in enumerate(columns):
        top, bottom = axes[0, c], axes[1, c]
        for m, model in enumerate(models):
            color = MODEL_COLORS[m % len(MODEL_COLORS)]
            one = values.sel(model=model)
            if column == "together":
                xyz = one.sel(direction=list(DIRECTIONS))
                weighted = np.sqrt((xyz.weighted_acceleration ** 2).sum("direction", skipna=False)).values
                unweighted = None
                power = xyz.absorbed_power.sum("direction", skipna=False).values
            else:
                weighted = one.weighted_acceleration.sel(direction=column).values
                unweighted = one.tool_acceleration_rms.sel(direction=column).values
                power = one.absorbed_power.sel(direction=column).values
            top.plot(frequency, weighted, color=color, marker="o", markersize=3, label=model)
            if unweighted is not None:
                top.plot(frequency, unweighted, color=color, **UNWEIGHTED_STYLE)
                rows["weighted"].append(unweighted)
            bottom.plot(frequency, power, color=color, marker="o", markersize=3)
            rows["weighted"].append(weighted)
            rows["power"].append(power)
        if column == "together":
            for value, style in EXPOSURE_VALUE_STYLES.items():
                top.axhline(value, **style)
            bottom.text(0.97, 0.95, "sum over x, y, z", transform=bottom.transAxes, ha="right", va="top",
                        fontsize=8, color="0.3")
        title = r"x, y and z at once: $a_{hv}$" if column == "together" else f"direction {column}"
        top.set_title(title, fontsize=9)
        for ax in (top, bottom):
            ax.set_xscale("log")
            ax.xaxis.set_major_formatter(ScalarFormatter())
            ax.grid(which="both", alpha=0.25)
        if not _has_data(np.concatenate([np.ravel(v) for v in rows["power"]])):
            bottom.text(0.5, 0.5, "no computed cases", transform=bottom.transAxes, ha="center", va="center",
                        color="0.4")
        bottom.set_xlabel("frequency [Hz]")
    for row, key in ((0, "weighted"), (1, "power")):
        if _wide_range(np.concatenate([np.ravel(v) for v in rows[key]])):
            _log_value_axis(axes[row, 0])
            # Plain numbers (0.01, 0.2, 5) read better than powers of ten; 2 and 5 labelled too
            # where the axis spans few decades.
            axes[row, 0].yaxis.set_major_formatter(PLAIN)
            low, high = axes[row, 0].get_ylim()
            if high / low < 1e3:
                axes[row, 0].yaxis.set_minor_formatter(PLAIN)
    axes[0, 0].set_ylabel(r"$a_{hw}$ [m/s$^2$]")
    axes[1, 0].set_ylabel("absorbed power [W]")
    handles = [Line2D([], [], color=MODEL_COLORS[m % len(MODEL_COLORS)], marker="o", markersize=3, label=model)
               for m, model in enumerate(models)]
    handles.append(Line2D([], [], color="0.3", label="unweighted rms acceleration", **UNWEIGHTED_STYLE))
    if together:
        handles += [Line2D([], [], label=f"A(8) {'action' if value == ACTION_VALUE else 'limit'} value "
                                         f"{value:g} m/s$^2$ (8 h a day)", **style)
                    for value, style in EXPOSURE_VALUE_STYLES.items()]
    figure.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3), fontsize=8)
    figure.suptitle(f"ISO 5349-1 weighted acceleration of the tool point and absorbed power versus frequency"
                    f"\n{subtitle}", fontsize=10)
    return figure


def _save(figure: Figure, out_dir: Path, stem: str) -> list[Path]:
    paths = [out_dir / f"{stem}.{fmt}" for fmt in FORMATS]
    for path in paths:
        figure.savefig(path, dpi=DPI)
        # The layout found for the first file holds for the others; redoing it costs half the time.
        figure.set_layout_engine("none")
    return paths


def _pair_text(numerator: str, denominator: str) -> str:
    return f"$D_K$ = E({numerator}) / E({denominator}) $\\times$ 100"


def _pair_tag(pairs, numerator: str, denominator: str) -> str:
    """The pair in a file name, needed only when the store has several pairs."""
    return f"_{numerator}_over_{denominator}" if len(pairs) > 1 else ""


def _forcings(ds: xr.Dataset) -> list[tuple[str, str, str]]:
    """(name, subtitle text, file-name tag) of every waveform; the text and tag are empty with one."""
    names = [str(f) for f in ds.indexes["forcing"]]
    if len(names) == 1:
        return [(names[0], "", "")]
    return [(name, f"forcing {name}; ", f"_{name}") for name in names]


def dk_by_forcing_figure(dk_point: xr.DataArray, subtitle: str) -> Figure:
    """Figure 5: grouped bars of D_K [%] of the energy input per waveform (groups) and direction (bars).

    ``dk_point`` has dims (forcing, direction, kind).
    """
    values = dk_point.sel(kind=ALL_KINDS)
    forcings = [str(f) for f in values.forcing.values]
    directions = [str(d) for d in values.direction.values]
    figure = _new_figure(BAR_FIGSIZE)
    ax = figure.add_subplot()
    width = 0.8 / len(directions)
    centers = np.arange(len(forcings))
    for i, direction in enumerate(directions):
        _bars(ax, centers + (i - (len(directions) - 1) / 2) * width, values.sel(direction=direction).values,
              width, color=DIRECTION_COLORS.get(direction, "tab:gray"),
              label=direction if direction != TOTAL_DIRECTION else "total (sum)")
    _finish_value_axis(ax, values.values, DK_LABEL, reference=100.0)
    ax.set_xticks(centers, forcings)
    ax.set_xlabel("forcing waveform")
    figure.legend(handles=ax.get_legend_handles_labels()[0] + [Line2D([], [], **REFERENCE_STYLE)],
                  labels=[d if d != TOTAL_DIRECTION else "total (sum)" for d in directions]
                  + ["100 % (equal energy)"], fontsize=8, loc="outside lower center", ncols=len(directions) + 1)
    ax.set_title(f"$D_K$ of the energy input per waveform and direction\n{subtitle}", fontsize=10)
    return figure


def _bar_figures(ds: xr.Dataset, out_dir: Path, pairs, point: dict[str, float], notes: list[str]) -> list[Path]:
    at_point = ds[["energy", "status"]].sel(point).compute()
    files = []
    for numerator, denominator in pairs:
        by_forcing = dk(at_point, numerator, denominator).transpose("forcing", "direction", "kind")
        for forcing, text, tag in _forcings(ds):
            values = by_forcing.sel(forcing=forcing)
            if not _has_data(values.values):
                notes.append(f"bar figures of {numerator} / {denominator} skipped: no computed cases at "
                             f"{text}{point_label(point)}")
                continue
            subtitle = f"{_pair_text(numerator, denominator)}; {text}{_point_text(point)}"
            stem = f"{_pair_tag(pairs, numerator, denominator)}{tag}_{_point_tag(point)}"
            files += _save(dk_by_kind_figure(values, subtitle), out_dir, f"dk_by_kind{stem}")
            files += _save(dk_input_figure(values, subtitle), out_dir, f"dk_input{stem}")
        if ds.sizes["forcing"] > 1 and _has_data(by_forcing.values):
            subtitle = f"{_pair_text(numerator, denominator)}; {_point_text(point)}"
            stem = f"{_pair_tag(pairs, numerator, denominator)}_{_point_tag(point)}"
            files += _save(dk_by_forcing_figure(by_forcing, subtitle), out_dir, f"dk_input_by_forcing{stem}")
    return files


def _frequency_figures(ds: xr.Dataset, out_dir: Path, pairs, where: dict[str, float],
                       notes: list[str]) -> list[Path]:
    """Figures 3 and 4 at one (amplitude, tool_mass)."""
    sub = ds[["energy", "status"]].sel(where).compute()
    measures = None
    if all(name in ds.data_vars for name in MEASURES):
        measures = ds[[*MEASURES, "status"]].sel(where).compute()
        # They do not depend on the integration: only a case not computed yet has none.
        measures = measures[list(MEASURES)].where(measures.status != STATUS_NOT_COMPUTED)
    files = []
    duration = ds.attrs.get("duration")
    run = f", T = {duration:g} s" if isinstance(duration, (int, float)) else ""
    for forcing, text, forcing_tag in _forcings(ds):
        one = sub.sel(forcing=forcing)
        tag, where_text = f"{forcing_tag.lstrip('_')}_{_point_tag(where)}".lstrip("_"), text + _point_text(where)
        for numerator, denominator in pairs:
            values = dk(one, numerator, denominator).transpose("direction", "frequency", "kind")
            if not _has_data(values.values):
                notes.append(f"D_K versus frequency at {text}{point_label(where)} skipped: no computed cases")
                continue
            figure = dk_frequency_figure(values, f"{_pair_text(numerator, denominator)}; {where_text}")
            files += _save(figure, out_dir, f"dk_vs_frequency{_pair_tag(pairs, numerator, denominator)}_{tag}")
        energy = energy_with_sums(one)
        for model in (str(m) for m in ds.indexes["model"]):
            values = energy.sel(model=model).transpose("direction", "frequency", "kind")
            if not _has_data(values.values):
                notes.append(f"energy versus frequency of {model} at {text}{point_label(where)} skipped: "
                             "no computed cases")
                continue
            figure = energy_frequency_figure(values, f"{model}; {where_text}{run}")
            files += _save(figure, out_dir, f"energy_vs_frequency_{model}_{tag}")
        if measures is not None:
            values = measures.sel(forcing=forcing).transpose("model", "direction", "frequency")
            if not _has_data(values.to_array().values):
                notes.append(f"vibration measures versus frequency at {text}{point_label(where)} skipped: "
                             "no computed cases")
                continue
            figure = measures_frequency_figure(values, f"steady state; {where_text}")
            files += _save(figure, out_dir, f"measures_vs_frequency_{tag}")
    return files


def write_figures(ds: xr.Dataset, out_dir, **at: float) -> tuple[list[Path], list[str]]:
    """Write every figure of ``ds`` to ``out_dir``; returns (files written, notes).

    ``at`` picks the grid point of the bar figures (frequency, amplitude,
    tool_mass and any scale dims; a dim with one value needs none) and the
    slices of the figures versus frequency (amplitude, tool_mass, scale
    dims; default: each combination). Notes say what was skipped and which cases are missing.
    Only the slice of a figure is read from a lazy dataset.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    at = match_point(ds, **at)
    notes = status_notes(ds)
    pairs = model_pairs(ds)
    files: list[Path] = []
    if not pairs:
        notes.append("D_K figures skipped: the store has one model")
    else:
        try:
            point = grid_point(ds, **at)
        except ValueError as exc:
            notes.append(f"bar figures skipped: {exc}")
        else:
            files += _bar_figures(ds, out_dir, pairs, point, notes)
    missing = [name for name in MEASURES if name not in ds.data_vars]
    if missing:
        notes.append(f"vibration measure figures skipped: the store has no {', '.join(missing)} "
                     "(written before hte-sweep had them)")
    if ds.sizes["frequency"] < 2:
        notes.append(f"figures versus frequency skipped: the store has a single frequency "
                     f"({float(ds.indexes['frequency'][0]):g} Hz)")
        return files, notes
    # One set per (amplitude, tool mass, scale factors), or for those given.
    sliced = [d for d in point_dims(ds) if d != "frequency"]
    values = [[at[d]] if d in at else [float(v) for v in ds.indexes[d]] for d in sliced]
    for combination in itertools.product(*values):
        files += _frequency_figures(ds, out_dir, pairs, dict(zip(sliced, combination)), notes)
    return files, notes
