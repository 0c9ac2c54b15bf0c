"""Figures of D_K, energies and vibration measures from a results dataset, as PNG, SVG or PDF.

Internal: not part of the public API (see :mod:`hte_sweep`).

Each figure is drawn once, on an Agg canvas (no display, no pyplot state),
and saved in every format asked for. :func:`write_figures` writes, for a
pair of models (model 2 over model 1 for ISO 10068:2012) and one grid
point (``--at``; where it leaves a dim open, the grid value nearest the
article's 30 Hz, 200 N, 5 kg):

1. ``dk_vs_frequency``: D_K versus frequency, a row per kind (inertia,
   dissipation, elasticity, the energy input = their sum) and a column per
   direction and the total; a line per tool mass;
2. ``dk_vs_tool_mass``: D_K versus tool mass, the same panels, a line for
   each of a few frequencies;
3. ``dk_map``: D_K over frequency x tool mass, the same panels, coloured on
   a logarithmic scale centred on 100 %;
4. ``dk_by_kind_f.._m..``: the article's Figure 3, D_K per kind and
   direction at the grid point, bars from zero;
5. ``dk_input_f.._m..``: the article's Figure 4, D_K of the energy input per
   direction and of the total at the grid point;
6. ``energy_vs_frequency_F.._m..``: the energies per kind versus frequency,
   both models on each panel, at the point's amplitude and tool mass;
7. ``measures_vs_frequency_F.._m..``: the W_h-weighted acceleration a_hw
   (with the unweighted rms) and the absorbed power versus frequency, a
   column per direction and one for x, y and z at once (a_hv with the EU
   action and limit values, the summed power), a line per model.

D_K does not depend on the force amplitude F0 (every energy scales as
F0^2), so no D_K figure is drawn per amplitude; the energies and measures
are drawn at one amplitude and their captions say how they scale. With
several waveforms every figure holds them all: a line per waveform (at the
point's tool mass or frequency) instead of one per tool mass or frequency,
a row of maps per waveform (of the energy input), a panel of bars per
waveform (Figure 3), bars grouped by waveform (Figure 4), a line style per
waveform (6, 7). A file name carries the values a figure is drawn at
(``f31.5Hz``, ``F200N``, ``m5kg``), and the pair where a store has several.

Panels of one row share their value axis, so directions compare at a
glance. A line's value axis is logarithmic when its row spans more than a
factor of :data:`LOG_SCALE_SPAN` (D_K of elasticity in x is up to a
thousand times that in y), else linear. Bars always start at zero: where
the largest bars dwarf the rest (model 2 over model 1 in elasticity, x:
about 9000 %), the value axis is broken in two, the upper part showing the
large bars' tops. Cases not computed leave gaps (lines), grey cells (maps)
or "n/a" (bars).

>>> import tempfile, hte_sweep
>>> ds = hte_sweep.simulate(integrator="harmonic")
>>> files, notes = write_figures(ds, tempfile.mkdtemp())
>>> [f.name for f in files]
['dk_by_kind_f30Hz_m5kg.png', 'dk_input_f30Hz_m5kg.png']
>>> notes
['figures versus frequency and tool mass skipped: the store has a single frequency (30 Hz) and tool mass (5 kg)']
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from matplotlib import colormaps
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, MaxNLocator, NullFormatter, NullLocator

from hte_sweep.analysis.ensemble import DEFAULT_CONFIDENCE, ensemble, mean_and_half_width
from hte_sweep.analysis.exposure import ACTION_VALUE, LIMIT_VALUE
from hte_sweep.analysis.ratios import (
    ALL_KINDS,
    SUM_OF_KINDS,
    TOTAL_DIRECTION,
    UNITS,
    Coordinate,
    default_point,
    dk,
    energy_with_sums,
    model_labels,
    model_pairs,
    point_dims,
    point_label,
    status_notes,
)
from hte_sweep.errors import InputError, hint
from hte_sweep.outputs.figures import (
    DPI,
    check_formats,
    drawn_at,
    file_tag,
    for_journal,
    new_figure,
    save,
    value_text,
)
from hte_sweep.results.measures import MEASURES
from hte_sweep.results.variables import KINDS, STATUS_NOT_COMPUTED
from hte_sweep.study.cases import REALISATION_DIM, on_grid_dims
from hte_sweep.study.gloves import GLOVE_DIM
from hte_sweep.study.models import DIRECTIONS

BAR_FIGSIZE = (8.0, 4.8)  # inches; 1200 x 720 pixels at DPI
GRID_FIGSIZE = (11.0, 9.6)  # 4 x 4 panels: 1650 x 1440 pixels
MEASURES_FIGSIZE = (11.0, 7.0)
LOG_SCALE_SPAN = 20.0
BREAK_RATIO = 4.0  # a bar this many times the next lower one goes above a broken axis
MAX_LINES = 8  # tool masses drawn in D_K versus frequency
MAX_FREQUENCY_LINES = 6  # frequencies drawn in D_K versus tool mass
MAX_BAND_TICKS = 24  # label every frequency of the grid (its band centres) up to this many

KIND_COLORS = {"inertia": "tab:blue", "dissipation": "tab:orange", "elasticity": "tab:green", ALL_KINDS: "0.25"}
KIND_TITLES = {
    "inertia": "inertia",
    "dissipation": "dissipation",
    "elasticity": "elasticity",
    ALL_KINDS: "energy input (sum of kinds)",
}
DIRECTION_COLORS = {"x": "tab:red", "y": "tab:purple", "z": "tab:cyan", TOTAL_DIRECTION: "0.45"}
REFERENCE_STYLE: dict[str, Any] = {"color": "0.3", "linewidth": 1.0, "linestyle": ":", "zorder": 1}
MODEL_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
FORCING_STYLES: tuple[Any, ...] = ("-", "--", ":", "-.")
FORCING_COLORS = ("black", "tab:red", "tab:blue", "tab:green", "tab:purple", "tab:brown")
UNWEIGHTED_STYLE: dict[str, Any] = {"linestyle": "--", "linewidth": 1.0, "alpha": 0.8}
EXPOSURE_VALUE_STYLES: dict[float, dict[str, Any]] = {
    ACTION_VALUE: {"color": "tab:olive", "linestyle": "-.", "linewidth": 1.0},
    LIMIT_VALUE: {"color": "tab:red", "linestyle": "-.", "linewidth": 1.0},
}
MAP_CMAP = "RdBu_r"
MISSING_COLOR = "0.85"
DK_LABEL = r"$D_K$ [%]"
PLAIN = FuncFormatter(lambda value, _: f"{value:g}")  # 0.001, 0.2, 5, 10
F0_NOTE = r"$D_K$ does not depend on $F_0$ (every energy scales as $F_0^2$)"


@dataclass
class Plot:
    """What every figure of one dataset shares: the data at the chosen amplitude, labels, the point."""

    data: xr.Dataset  # energy, status (and measures) at the point's amplitude
    point: dict[str, Coordinate]
    labels: dict[str, str]
    pairs: list[tuple[str, str]]
    forcings: list[str]
    run: str  # "rk4, T = 300 s" and the scale factors drawn, for every title
    notes: list[str] = field(default_factory=list)
    # The values drawn of the point dims without units (coefficient scales, the glove): in captions and file names.
    scales: dict[str, Coordinate] = field(default_factory=dict)
    # Under random forces (``data`` then holds ensemble means): the energies with sums, their mean
    # and confidence half-width over the realisations (dims of energy_with_sums, by name), and the count.
    ensemble: dict[str, xr.DataArray] | None = None
    realisations: int = 0

    @property
    def several_forcings(self) -> bool:
        return len(self.forcings) > 1

    def pair_title(self, numerator: str, denominator: str) -> str:
        return f"$D_K$ = E({self.labels[numerator]}) / E({self.labels[denominator]}) $\\times$ 100"

    def pair_tag(self, numerator: str, denominator: str) -> str:
        """The pair in a file name, needed only when the store has several pairs."""
        return f"_{numerator}_over_{denominator}" if len(self.pairs) > 1 else ""


def figure_pixels(figsize: tuple[float, float], dpi: float = DPI) -> tuple[int, int]:
    """(height, width) in pixels of a saved PNG, as ``matplotlib.image.imread`` gives them.

    >>> figure_pixels(BAR_FIGSIZE)
    (720, 1200)
    """
    return round(figsize[1] * dpi), round(figsize[0] * dpi)


def _fixed_grid(
    figure: Figure,
    n_rows: int,
    n_cols: int,
    *,
    title_lines: int,
    legend_rows: int,
    rotated: bool,
    wspace: float = 0.08,
    colorbar: bool = False,
    right_labels: bool = False,
):
    """The panels' grid of a many-panel figure with margins fixed in inches: the constrained layout of
    16 panels costs more than drawing them. With ``colorbar``, one narrow column more, at the right."""
    width, height = figure.get_size_inches()
    left, right = 0.95, 0.25 + (0.55 if colorbar else 0.0) + (0.45 if right_labels else 0.0)
    top = 0.2 + 0.2 * title_lines + 0.25
    bottom = 0.2 + (0.4 if rotated else 0.2) + 0.2 * legend_rows + 0.2
    ratios = [1.0] * n_cols + ([0.05] if colorbar else [])
    return figure.add_gridspec(
        n_rows,
        len(ratios),
        width_ratios=ratios,
        left=left / width,
        right=1 - right / width,
        top=1 - top / height,
        bottom=bottom / height,
        wspace=wspace,
        hspace=0.12,
    )


def _fixed_title_and_legend(figure: Figure, suptitle: str, **legend):
    """The title at the top and the legend at the foot of a figure of :func:`_fixed_grid`."""
    height = figure.get_size_inches()[1]
    figure.suptitle(suptitle, fontsize=10, y=1 - 0.1 / height, va="top")
    if legend.get("handles"):
        figure.legend(loc="lower center", bbox_to_anchor=(0.5, 0.06 / height), fontsize=8, title_fontsize=8, **legend)


def _finite(values) -> np.ndarray:
    values = np.asarray(values, dtype=float).ravel()
    return values[np.isfinite(values)]


def _wide_range(values) -> bool:
    positive = _finite(values)
    positive = positive[positive > 0]
    return positive.size > 1 and positive.max() / positive.min() > LOG_SCALE_SPAN


def _has_data(values) -> bool:
    return _finite(values).size > 0


def _log_axis(ax, axis: str = "y"):
    getattr(ax, f"set_{axis}scale")("log")
    target = ax.yaxis if axis == "y" else ax.xaxis
    # Minor ticks at 2 and 5 of each decade read as well as all eight and draw in half the time.
    target.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
    target.set_major_formatter(PLAIN)
    low, high = ax.get_ylim() if axis == "y" else ax.get_xlim()
    target.set_minor_formatter(PLAIN if high / max(low, 1e-300) < 30 else NullFormatter())


def _frequency_axis(ax, frequency: np.ndarray, labelled: bool, grid: bool = True):
    """A logarithmic frequency axis; ticks at the grid's frequencies (its 1/3-octave band centres) when
    there are few, else at the decades. Only a ``labelled`` axis (the bottom row) has ticks; the panels
    above it get the same vertical grid lines, drawn as one collection (hundreds of tick objects
    cost more than the rest of a figure)."""
    ax.set_xscale("log")
    ax.set_xlim(frequency.min() / 1.08, frequency.max() * 1.08)
    few = len(frequency) <= MAX_BAND_TICKS
    if labelled:
        if few:
            ax.xaxis.set_major_locator(FixedLocator(frequency.tolist()))
            ax.xaxis.set_minor_locator(NullLocator())
            ax.tick_params(axis="x", labelrotation=90, labelsize=6.5)
        ax.xaxis.set_major_formatter(PLAIN)
        ax.xaxis.set_minor_formatter(NullFormatter())
        return
    ax.xaxis.set_major_locator(NullLocator())
    ax.xaxis.set_minor_locator(NullLocator())
    if grid:
        lines = (
            frequency
            if few
            else [
                10.0**e
                for e in range(int(np.floor(np.log10(frequency.min()))), int(np.ceil(np.log10(frequency.max()))) + 1)
            ]
        )
        ax.vlines(
            lines, 0, 1, transform=ax.get_xaxis_transform(), colors="#b0b0b0", linewidths=0.8, alpha=0.3, zorder=0.5
        )


def _panel_directions(directions) -> list[str]:
    """Directions with a panel: each one, and the total when there are several."""
    directions = [str(d) for d in directions if d != TOTAL_DIRECTION]
    return directions + [TOTAL_DIRECTION] if len(directions) > 1 else directions


def _direction_title(direction: str, directions: list[str]) -> str:
    if direction != TOTAL_DIRECTION:
        return f"direction {direction}"
    return f"total ({' + '.join(d for d in directions if d != TOTAL_DIRECTION)})"


def _subsample(values: np.ndarray, keep: float | None, limit: int, geometric: bool = False) -> list[float]:
    """At most ``limit`` of ``values``, spread evenly (on a log scale if ``geometric``), always with ``keep``."""
    values = np.asarray(values, dtype=float)
    if len(values) <= limit:
        return values.tolist()
    scale = np.log(values) if geometric else values
    targets = np.linspace(scale.min(), scale.max(), limit)
    chosen = sorted({int(np.argmin(np.abs(scale - t))) for t in targets})
    if keep is not None and keep in values:
        k = int(np.flatnonzero(values == keep)[0])
        if k not in chosen:
            chosen[int(np.argmin([abs(scale[c] - scale[k]) for c in chosen]))] = k
    return values[sorted(set(chosen))].tolist()


# Okabe and Ito's eight colours, apart for every kind of colour vision and in print: neighbouring lines
# (31.5 and 50 Hz) no longer take neighbouring shades of one map. Each line has a marker of its own too.
LINE_COLORS = ("#000000", "#E69F00", "#56B4E9", "#009E73", "#D55E00", "#0072B2", "#CC79A7", "#F0E442")
LINE_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def _sequential_colors(n: int, name: str = "viridis") -> list:
    """Colours of ``n`` lines in order: :data:`LINE_COLORS` up to eight, beyond that the map ``name``."""
    if n <= len(LINE_COLORS):
        return list(LINE_COLORS[:n])
    cmap = colormaps[name]
    return [cmap(x) for x in np.linspace(0.0, 0.85, n)]


def _marker(k: int) -> str:
    return LINE_MARKERS[k % len(LINE_MARKERS)]


# ------------------------------------------------------------------------------------------ line grids


@dataclass
class Series:
    """One line on every panel: its label, its selection and its style."""

    label: str
    select: dict
    style: dict[str, Any]


def _scale_axis(ax, values, reference: float | None):
    """A value axis for ``values``: logarithmic when they span more than :data:`LOG_SCALE_SPAN`, else
    linear around them (and the reference line)."""
    if _wide_range(values):
        _log_axis(ax)
        return
    finite = _finite(values)
    extra = [] if reference is None else [reference]
    top = max([*extra, finite.max()] if finite.size else [*extra, 1.0])
    bottom = min([*extra, finite.min()] if finite.size else [*extra, 0.0])
    pad = 0.08 * (top - bottom) if top > bottom else 0.1 * abs(top) or 1.0
    ax.set_ylim(bottom - pad, top + pad)


def _line_grid(
    rows: list[tuple[str, xr.DataArray]],
    x_dim: str,
    series: list[Series],
    *,
    ylabel: str,
    title: str,
    reference: float | None,
    share_total: bool,
    legend_title: str,
) -> Figure:
    """A grid of line panels: a row per ``rows`` entry (title, values with dims direction, ``x_dim`` and
    those of the series' selections), a column per direction (and the total); a line per series.

    The panels of a row share their value axis (the total has its own unless ``share_total``)."""
    directions = _panel_directions(rows[0][1].direction.values)
    n_rows, n_cols = len(rows), len(directions)
    figure = new_figure(
        (min(GRID_FIGSIZE[0], 3.0 + 2.2 * n_cols), min(GRID_FIGSIZE[1], 2.2 + 1.9 * n_rows)), layout=None
    )
    handles = [Line2D([], [], **s.style) for s in series]
    if reference is not None:
        handles.append(Line2D([], [], label="100 % (equal energy)", **REFERENCE_STYLE))
    longest = max(len(str(h.get_label())) for h in handles)
    ncols = min(len(handles), 5 if longest <= 24 else 3)
    x = np.asarray(rows[0][1][x_dim].values, dtype=float)
    grid = _fixed_grid(
        figure,
        n_rows,
        n_cols,
        title_lines=title.count("\n") + 1,
        legend_rows=-(-len(handles) // ncols) + 1,
        rotated=x_dim == "frequency" and len(x) <= MAX_BAND_TICKS,
        right_labels=not share_total,
    )
    axes = np.empty((n_rows, n_cols), dtype=object)
    for r, (row_title, values) in enumerate(rows):
        own = [] if share_total else [d for d in directions if d == TOTAL_DIRECTION]
        groups = [[d for d in directions if d not in own]] + ([own] if own else [])
        for group in groups:
            owner = None
            for direction in group:
                c = directions.index(direction)
                ax = figure.add_subplot(grid[r, c], sharey=owner)
                axes[r, c] = ax
                panel = values.sel(direction=direction)
                for s in series:
                    ax.plot(x, panel.sel(s.select).values, **s.style)
                if not _has_data(panel.values):
                    ax.text(
                        0.5,
                        0.5,
                        "no computed cases",
                        transform=ax.transAxes,
                        ha="center",
                        va="center",
                        color="0.4",
                        fontsize=8,
                    )
                if reference is not None:
                    ax.axhline(reference, **REFERENCE_STYLE)
                if owner is None:
                    owner = ax
                else:
                    ax.tick_params(axis="y", labelleft=False)
            assert owner is not None  # a group has at least one direction
            _scale_axis(owner, values.sel(direction=group).values, reference)
            if group is not groups[0]:  # the total's own axis: its labels at the right, apart from the rest
                owner.yaxis.tick_right()
        for c, direction in enumerate(directions):
            ax = axes[r, c]
            if x_dim == "frequency":
                _frequency_axis(ax, x, labelled=r == n_rows - 1)
            else:
                ax.set_xticks(x)
                ax.set_xlim(x.min() - 0.04 * np.ptp(x), x.max() + 0.04 * np.ptp(x))
                ax.xaxis.set_major_formatter(PLAIN)
                ax.tick_params(axis="x", labelbottom=r == n_rows - 1)
            ax.tick_params(labelsize=7.5)
            ax.grid(which="major", alpha=0.3)
            if r == 0:
                ax.set_title(_direction_title(direction, directions), fontsize=9)
            if c == 0:
                ax.set_ylabel(f"{row_title}\n{ylabel}", fontsize=8.5)
    for ax in axes[-1]:
        ax.set_xlabel("frequency [Hz]" if x_dim == "frequency" else "tool mass $m_N$ [kg]", fontsize=8.5)
    _fixed_title_and_legend(figure, title, handles=handles, ncols=ncols, title=legend_title)
    return figure


def _dk_rows(values: xr.DataArray) -> list[tuple[str, xr.DataArray]]:
    return [(KIND_TITLES[k], values.sel(kind=k)) for k in (*KINDS, ALL_KINDS)]


def _line_style(color, marker: str = "o", **extra) -> dict[str, Any]:
    return {"color": color, "marker": marker, "markersize": 3.5, "linewidth": 1.3, **extra}


def _forcing_series(p: Plot, at: str) -> tuple[list, str, str]:
    """A line per waveform at the chosen value of the grid dim ``at``; the legend's title and the
    title's note of that value."""
    value = p.point[at]
    series = [
        Series(
            w, {"forcing": w, at: value}, _line_style(FORCING_COLORS[i % 6], linestyle=FORCING_STYLES[i % 4], label=w)
        )
        for i, w in enumerate(p.forcings)
    ]
    return series, "forcing waveform", f"; {value_text(at, value)}"


def dk_frequency_figure(p: Plot, values: xr.DataArray, numerator: str, denominator: str) -> Figure:
    """Figure 1: D_K versus frequency; ``values`` is :func:`~hte_sweep.analysis.ratios.dk` at one amplitude."""
    if p.several_forcings:
        series, legend, fixed = _forcing_series(p, "tool_mass")
    else:
        masses = _subsample(values.tool_mass.values, float(p.point["tool_mass"]), MAX_LINES)
        series = [
            Series(
                f"{m:g} kg",
                {"forcing": p.forcings[0], "tool_mass": m},
                _line_style(color, _marker(k), label=f"{m:g} kg"),
            )
            for k, (m, color) in enumerate(zip(masses, _sequential_colors(len(masses))))
        ]
        legend, fixed = "tool mass $m_N$", ""
    title = (
        f"{p.pair_title(numerator, denominator)} versus frequency{fixed}\n"
        f"{F0_NOTE}: drawn at {value_text('amplitude', p.point['amplitude'])}; {p.run}"
    )
    return _line_grid(
        _dk_rows(values),
        "frequency",
        series,
        ylabel=DK_LABEL,
        title=title,
        reference=100.0,
        share_total=True,
        legend_title=legend,
    )


def dk_tool_mass_figure(p: Plot, values: xr.DataArray, numerator: str, denominator: str) -> Figure:
    """Figure 2: D_K versus tool mass, a line for each of a few frequencies (or per waveform)."""
    if p.several_forcings:
        series, legend, fixed = _forcing_series(p, "frequency")
    else:
        freqs = _subsample(values.frequency.values, float(p.point["frequency"]), MAX_FREQUENCY_LINES, geometric=True)
        series = [
            Series(
                f"{f:g} Hz",
                {"forcing": p.forcings[0], "frequency": f},
                _line_style(color, _marker(k), label=f"{f:g} Hz"),
            )
            for k, (f, color) in enumerate(zip(freqs, _sequential_colors(len(freqs), "plasma")))
        ]
        legend, fixed = "frequency $f$", ""
    title = (
        f"{p.pair_title(numerator, denominator)} versus tool mass{fixed}\n"
        f"{F0_NOTE}: drawn at {value_text('amplitude', p.point['amplitude'])}; {p.run}"
    )
    return _line_grid(
        _dk_rows(values),
        "tool_mass",
        series,
        ylabel=DK_LABEL,
        title=title,
        reference=100.0,
        share_total=True,
        legend_title=legend,
    )


def energy_frequency_figure(p: Plot, energy: xr.DataArray) -> Figure:
    """Figure 6: the energies [J] versus frequency, every model on each panel (a line style per waveform)."""
    m = p.point["tool_mass"]
    models = [str(x) for x in energy.model.values]
    series = []
    for i, model in enumerate(models):
        for j, forcing in enumerate(p.forcings):
            label = p.labels[model] + (f", {forcing}" if p.several_forcings else "")
            series.append(
                Series(
                    label,
                    {"model": model, "forcing": forcing, "tool_mass": m},
                    _line_style(MODEL_COLORS[i % 6], linestyle=FORCING_STYLES[j % 4], label=label),
                )
            )
    rows = [(KIND_TITLES[k], energy.sel(kind=k)) for k in (*KINDS, ALL_KINDS)]
    title = (
        f"Energy per kind versus frequency; {value_text('tool_mass', m)}, "
        f"{value_text('amplitude', p.point['amplitude'])} (energies scale as $F_0^2$); {p.run}\n"
        f"{SUM_OF_KINDS} = inertia + dissipation + elasticity; the total has its own axis"
    )
    return _line_grid(
        rows,
        "frequency",
        series,
        ylabel="energy [J]",
        title=title,
        reference=None,
        share_total=False,
        legend_title="model" + (", waveform" if p.several_forcings else ""),
    )


# ------------------------------------------------------------------------------------------------- map


def _map_ticks(low: float, high: float) -> list[float]:
    """D_K values [%] for a colour bar from ``low`` to ``high``: 1, 2, 5 of each decade and 100 over a
    wide range, round steps over a narrow one.

    >>> _map_ticks(90, 112)
    [90.0, 95.0, 100.0, 105.0, 110.0]
    >>> _map_ticks(117, 107574)
    [200.0, 500.0, 1000.0, 2000.0, 5000.0, 10000.0, 20000.0, 50000.0, 100000.0]
    """
    if high / low < 4:
        ticks = [float(t) for t in MaxNLocator(5, steps=[1, 2, 5, 10]).tick_values(low, high) if low <= t <= high]
    else:
        candidates = sorted({v * 10.0**e for e in range(-3, 7) for v in (1.0, 2.0, 5.0)})
        ticks = [v for v in candidates if low <= v <= high]
        if len(ticks) > 9:
            ticks = [v for v in ticks if str(v)[0] in "15"]
    return ticks or [low, high]


def _edges(values: np.ndarray, geometric: bool) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    if len(values) == 1:
        return values * np.array([0.9, 1.1]) if geometric else values + np.array([-0.5, 0.5])
    scale = np.log(values) if geometric else values
    mid = (scale[1:] + scale[:-1]) / 2
    edges = np.concatenate([[2 * scale[0] - mid[0]], mid, [2 * scale[-1] - mid[-1]]])
    return np.exp(edges) if geometric else edges


def dk_map_figure(p: Plot, values: xr.DataArray, numerator: str, denominator: str) -> Figure:
    """Figure 3: D_K over frequency (x) and tool mass (y), a row per kind (or per waveform, of the energy
    input), a column per direction; colours on a log scale, white at 100 %, a colour bar per row."""
    directions = _panel_directions(values.direction.values)
    if p.several_forcings:
        rows = [(f"forcing {f}", values.sel(forcing=f, kind=ALL_KINDS)) for f in p.forcings]
    else:
        rows = [(KIND_TITLES[k], values.sel(forcing=p.forcings[0], kind=k)) for k in (*KINDS, ALL_KINDS)]
    frequency = values.frequency.values.astype(float)
    tool_mass = values.tool_mass.values.astype(float)
    f_edges, m_edges = _edges(frequency, True), _edges(tool_mass, False)
    figure = new_figure((GRID_FIGSIZE[0], min(GRID_FIGSIZE[1], 2.0 + 1.95 * len(rows))), layout=None)
    grid = _fixed_grid(
        figure,
        len(rows),
        len(directions),
        title_lines=3,
        legend_rows=1,
        rotated=len(frequency) <= MAX_BAND_TICKS,
        wspace=0.06,
        colorbar=True,
    )
    cmap = colormaps[MAP_CMAP].with_extremes(bad=MISSING_COLOR)
    any_missing = False
    for r, (row_title, row) in enumerate(rows):
        data = row.sel(direction=directions).transpose("direction", "tool_mass", "frequency").values
        with np.errstate(divide="ignore", invalid="ignore"):
            logs = np.log10(np.where(data > 0, data, np.nan) / 100.0)
        finite = _finite(logs)
        low, high = (finite.min(), finite.max()) if finite.size else (-1.0, 1.0)
        # Symmetric in log D_K: 200 % and 50 % as deep a colour, white at 100 %.
        extent = max(abs(low), abs(high), 0.01)
        norm = Normalize(vmin=-extent, vmax=extent)
        any_missing |= bool(np.isnan(logs).any())
        axes = []
        for c, direction in enumerate(directions):
            ax = figure.add_subplot(grid[r, c])
            axes.append(ax)
            mesh = ax.pcolormesh(f_edges, m_edges, logs[c], cmap=cmap, norm=norm, shading="flat")
            if (
                np.nanmin(logs[c], initial=np.inf) < 0 < np.nanmax(logs[c], initial=-np.inf)
                and len(frequency) > 1
                and len(tool_mass) > 1
            ):
                ax.contour(frequency, tool_mass, logs[c], levels=[0.0], colors="0.15", linewidths=0.8)
            _frequency_axis(ax, frequency, labelled=r == len(rows) - 1, grid=False)
            ax.set_xlim(f_edges[0], f_edges[-1])
            ax.set_ylim(m_edges[0], m_edges[-1])
            ax.set_yticks(tool_mass if len(tool_mass) <= 10 else tool_mass[:: max(1, len(tool_mass) // 8)])
            ax.yaxis.set_major_formatter(PLAIN if c == 0 else NullFormatter())
            ax.tick_params(labelsize=7)
            if r == 0:
                ax.set_title(_direction_title(direction, directions), fontsize=9)
            if c == 0:
                ax.set_ylabel(f"{row_title}\n$m_N$ [kg]", fontsize=8.5)
            if r == len(rows) - 1:
                ax.set_xlabel("frequency [Hz]", fontsize=8.5)
        # The colour bar shows the row's values only (and 100 %), not the whole symmetric scale.
        bar_low, bar_high = min(low, 0.0), max(high, 0.0)
        if bar_high - bar_low < 0.02:
            bar_low, bar_high = bar_low - 0.01, bar_high + 0.01
        bar = figure.colorbar(
            mesh, cax=figure.add_subplot(grid[r, len(directions)]), boundaries=np.linspace(bar_low, bar_high, 129)
        )
        ticks = _map_ticks(100.0 * 10**bar_low, 100.0 * 10**bar_high)
        bar.set_ticks([np.log10(t / 100.0) for t in ticks], labels=[f"{t:g}" for t in ticks])
        bar.ax.tick_params(labelsize=7)
        bar.set_label(DK_LABEL, fontsize=8)
    notes = (
        f"red: more energy in {p.labels[numerator]} than in {p.labels[denominator]}, blue: less, "
        "white and the black line: equal (100 %)"
    )
    missing = [Patch(facecolor=MISSING_COLOR, label="no value (case not computed or failed)")] if any_missing else []
    what = f" of the {SUM_OF_KINDS}" if p.several_forcings else ""
    _fixed_title_and_legend(
        figure,
        f"{p.pair_title(numerator, denominator)}{what} over frequency and tool mass\n"
        f"{notes}\n{F0_NOTE}: drawn at {value_text('amplitude', p.point['amplitude'])}; "
        f"{p.run}",
        handles=missing,
    )
    return figure


# ------------------------------------------------------------------------------------------------ bars


def _break(values) -> tuple[float, float, float] | None:
    """(top of the lower part, bottom and top of the upper part) of a broken value axis, or None.

    The axis breaks above the largest gap where the bars beyond it are more than :data:`BREAK_RATIO`
    times the next lower one.

    >>> _break([100, 150, 410, 9100])
    (471.5, 8372.0, 10010.0)
    >>> _break([100, 150, 410]) is None
    True
    """
    v = np.sort(_finite(values))
    v = v[v > 0]
    if v.size < 2:
        return None
    ratios = v[1:] / v[:-1]
    k = int(np.argmax(ratios))
    if ratios[k] <= BREAK_RATIO:
        return None
    lower = max(v[k], 100.0) * 1.15
    return float(round(lower, 6)), float(round(v[k + 1] * 0.92, 6)), float(round(v[-1] * 1.10, 6))


def _bar_axes(figure, spec, broken):
    """One axis, or two (upper, lower) stacked with break marks, in ``spec``."""
    if broken is None:
        ax = figure.add_subplot(spec)
        return [ax]
    sub = spec.subgridspec(2, 1, height_ratios=(1, 3), hspace=0.0)
    upper = figure.add_subplot(sub[0])
    lower = figure.add_subplot(sub[1], sharex=upper)
    lower.set_ylim(0, broken[0])
    upper.set_ylim(broken[1], broken[2])
    upper.spines["bottom"].set_visible(False)
    lower.spines["top"].set_visible(False)
    upper.tick_params(axis="x", bottom=False, labelbottom=False)
    marks = {
        "marker": [(-1, -0.5), (1, 0.5)],
        "markersize": 10,
        "linestyle": "none",
        "color": "k",
        "mec": "k",
        "mew": 1,
        "clip_on": False,
    }
    upper.plot([0, 1], [0, 0], transform=upper.transAxes, **marks)
    lower.plot([0, 1], [1, 1], transform=lower.transAxes, **marks)
    return [upper, lower]


def _draw_bars(axes, positions, values, width, **style):
    """Bars from zero on every axis (a broken axis shows each bar on both parts, clipped); each value
    printed above its bar's top, "n/a" at the foot of a missing one."""
    values = np.asarray(values, dtype=float)
    for ax in axes:
        ax.bar(positions, np.nan_to_num(values, nan=0.0), width, **style)
    for x, v in zip(positions, values):
        if not np.isfinite(v):
            axes[-1].annotate(
                "n/a", (x, 0.01), xycoords=("data", "axes fraction"), ha="center", va="bottom", fontsize=7
            )
            continue
        ax = next((a for a in axes if a.get_ylim()[0] <= v <= a.get_ylim()[1]), axes[-1])
        ax.annotate(
            f"{v:.0f}" if abs(v) >= 10 else f"{v:.3g}",
            (x, min(v, ax.get_ylim()[1])),
            xytext=(0, 2),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=7,
        )


def _bar_limits(values) -> tuple[float, float]:
    finite = _finite(values)
    top = max(finite.max() if finite.size else 0.0, 100.0)
    return 0.0, top * 1.15


def _finish_bar_axes(axes, label: str):
    for ax in axes:
        ax.axhline(100.0, **REFERENCE_STYLE)
        ax.grid(axis="y", alpha=0.3)
        ax.tick_params(labelsize=8)
    axes[-1].set_ylabel(label)


def _bar_panel(
    figure,
    spec,
    values_by_group: list[np.ndarray],
    groups: list[str],
    bars: list[str],
    colors,
    broken,
    title: str | None = None,
    group_label: str = "direction of vibration",
):
    """Grouped bars: ``values_by_group[i][j]`` is bar ``j`` of group ``i``."""
    axes = _bar_axes(figure, spec, broken)
    if broken is None:
        axes[0].set_ylim(*_bar_limits(np.concatenate(values_by_group)))
    n = len(bars)
    width = 0.8 / n
    centers = np.arange(len(groups))
    values = np.array(values_by_group, dtype=float).reshape(len(groups), n)
    for j, (bar, color) in enumerate(zip(bars, colors)):
        _draw_bars(axes, centers + (j - (n - 1) / 2) * width, values[:, j], width, color=color, label=bar)
    _finish_bar_axes(axes, DK_LABEL)
    axes[-1].set_xticks(centers, groups)
    axes[-1].set_xlabel(group_label, fontsize=9)
    if title:
        axes[0].set_title(title, fontsize=9)
    return axes


def _bar_legend(figure, labels: list[str], colors, broken):
    handles: list = [Patch(color=c, label=label) for label, c in zip(labels, colors)]
    handles.append(Line2D([], [], label="100 % (equal energy)", **REFERENCE_STYLE))
    figure.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8)


def _point_text(p: Plot) -> str:
    return f"{value_text('frequency', p.point['frequency'])}, {value_text('tool_mass', p.point['tool_mass'])}"


def ensemble_energy_figure(p: Plot) -> Figure:
    """Ensemble means of the energies per kind (bars) and direction (groups), one panel per model and
    waveform, with the half-widths of their confidence intervals as error bars."""
    assert p.ensemble is not None  # only a plot of random forces has one
    here = {"frequency": p.point["frequency"], "tool_mass": p.point["tool_mass"]}
    mean, half = (p.ensemble[k].sel(here) for k in ("mean", "half"))
    models = [str(m) for m in mean.model.values]
    panels = [(m, f) for f in p.forcings for m in models]
    directions = [str(d) for d in mean.direction.values]
    figure = new_figure((BAR_FIGSIZE[0], 1.6 + 2.6 * len(panels)))
    grid = figure.add_gridspec(len(panels), 1)
    width = 0.8 / len(KINDS)
    centers = np.arange(len(directions))
    for i, (model, forcing) in enumerate(panels):
        ax = figure.add_subplot(grid[i])
        for j, kind in enumerate(KINDS):
            at = dict(model=model, forcing=forcing, kind=kind)
            ax.bar(
                centers + (j - (len(KINDS) - 1) / 2) * width,
                np.nan_to_num(mean.sel(at).values),
                width,
                yerr=np.nan_to_num(half.sel(at).values),
                capsize=3,
                color=KIND_COLORS[kind],
                label=KIND_TITLES[kind],
            )
        ax.set_xticks(centers, [_direction_title(d, directions) for d in directions])
        ax.set_ylabel("energy [J]")
        ax.grid(axis="y", alpha=0.3)
        ax.tick_params(labelsize=8)
        title = p.labels.get(model, model) + (f", forcing {forcing}" if p.several_forcings else "")
        ax.set_title(title, fontsize=9)
    handles: list = [Patch(color=KIND_COLORS[k], label=KIND_TITLES[k]) for k in KINDS]
    figure.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8)
    figure.suptitle(
        f"Energy per kind and direction: mean of {p.realisations} realisations, "
        f"{DEFAULT_CONFIDENCE:.0%} confidence intervals\n{_point_text(p)}, "
        f"{value_text('amplitude', p.point['amplitude'])}; {p.run}",
        fontsize=9.5,
    )
    return figure


def dk_by_kind_figure(p: Plot, at_point: xr.DataArray, numerator: str, denominator: str) -> Figure:
    """Figure 4 (the article's Figure 3): D_K per kind (bars) and direction (groups), dims (forcing,
    direction, kind); a panel per waveform."""
    directions = [str(d) for d in at_point.direction.values if d != TOTAL_DIRECTION]
    values = at_point.sel(direction=directions, kind=list(KINDS))
    broken = _break(values.values)
    n = len(p.forcings)
    figure = new_figure((BAR_FIGSIZE[0], BAR_FIGSIZE[1] if n == 1 else 1.6 + 2.9 * n))
    grid = figure.add_gridspec(n, 1)
    colors = [KIND_COLORS[k] for k in KINDS]
    for i, forcing in enumerate(p.forcings):
        one = values.sel(forcing=forcing)
        _bar_panel(
            figure,
            grid[i],
            [one.sel(direction=d).values for d in directions],
            directions,
            list(KINDS),
            colors,
            broken,
            title=f"forcing {forcing}" if n > 1 else None,
        )
    _bar_legend(figure, list(KINDS), colors, broken)
    figure.suptitle(
        f"{p.pair_title(numerator, denominator)} per kind of energy and direction\n"
        f"{_point_text(p)}, any $F_0$ ($D_K$ does not depend on it); {p.run}",
        fontsize=9.5,
    )
    return figure


def dk_input_figure(p: Plot, at_point: xr.DataArray, numerator: str, denominator: str) -> Figure:
    """Figure 5 (the article's Figure 4): D_K of the energy input (the sum of the three kinds) per
    direction and of the total; with several waveforms, bars grouped by waveform."""
    values = at_point.sel(kind=ALL_KINDS)
    directions = [str(d) for d in values.direction.values]
    names = [d if d != TOTAL_DIRECTION else _direction_title(d, directions) for d in directions]
    colors = [DIRECTION_COLORS.get(d, "tab:gray") for d in directions]
    broken = _break(values.values)
    figure = new_figure(BAR_FIGSIZE)
    if p.several_forcings:
        _bar_panel(
            figure,
            figure.add_gridspec(1, 1)[0],
            [values.sel(forcing=f).values for f in p.forcings],
            p.forcings,
            names,
            colors,
            broken,
            group_label="forcing waveform",
        )
        _bar_legend(figure, names, colors, broken)
    else:
        axes = _bar_axes(figure, figure.add_gridspec(1, 1)[0], broken)
        if broken is None:
            axes[0].set_ylim(*_bar_limits(values.values))
        centers = np.arange(len(directions))
        _draw_bars(axes, centers, values.sel(forcing=p.forcings[0]).values, 0.6, color=colors)
        _finish_bar_axes(axes, DK_LABEL)
        axes[-1].set_xticks(centers, names)
        axes[-1].set_xlabel("direction of vibration", fontsize=9)
        figure.legend(
            handles=[Line2D([], [], label="100 % (equal energy)", **REFERENCE_STYLE)],
            loc="outside lower center",
            fontsize=8,
        )
    figure.suptitle(
        f"{p.pair_title(numerator, denominator)} of the {SUM_OF_KINDS}\n"
        f"{_point_text(p)}, any $F_0$ ($D_K$ does not depend on it); {p.run}",
        fontsize=9.5,
    )
    return figure


# -------------------------------------------------------------------------------------------- measures


def measures_frequency_figure(p: Plot, values: xr.Dataset) -> Figure:
    """Figure 7: a_hw [m/s^2] (with the unweighted rms, dashed, for one waveform) and the absorbed
    power [W] versus frequency at the point's amplitude and tool mass.

    ``values`` holds the variables of :data:`~hte_sweep.results.measures.MEASURES` with dims (model,
    direction, forcing, frequency). A column per direction and, when x, y and z are all there, one for
    the three at once: a_hv = sqrt(a_hwx^2 + a_hwy^2 + a_hwz^2) with the EU action and limit values of
    A(8) (which a_hv is for 8 h a day), and the power summed over the directions. A line per model, and
    a line style per waveform. The rows share their value axis, so directions compare at a glance.
    """
    directions = [str(d) for d in values.direction.values]
    together = all(d in directions for d in DIRECTIONS)
    columns = directions + (["together"] if together else [])
    figure = new_figure((min(MEASURES_FIGSIZE[0], 3.0 + 2.2 * len(columns)), MEASURES_FIGSIZE[1]), layout=None)
    n_handles = len(values.model) + (len(p.forcings) if p.several_forcings else 1) + (2 if together else 0)
    grid = _fixed_grid(
        figure,
        2,
        len(columns),
        title_lines=2,
        legend_rows=-(-n_handles // 3),
        rotated=len(values.frequency) <= MAX_BAND_TICKS,
    )
    axes = grid.subplots(sharey="row", squeeze=False)
    frequency = values.frequency.values.astype(float)
    models = [str(m) for m in values.model.values]
    rows: dict[str, list] = {"weighted": [], "power": []}  # every value drawn, for the choice of scale
    for c, column in enumerate(columns):
        top, bottom = axes[0, c], axes[1, c]
        for m, model in enumerate(models):
            for w, forcing in enumerate(p.forcings):
                style = _line_style(MODEL_COLORS[m % 6], linestyle=FORCING_STYLES[w % 4])
                one = values.sel(model=model, forcing=forcing)
                if column == "together":
                    xyz = one.sel(direction=list(DIRECTIONS))
                    weighted = np.sqrt((xyz.weighted_acceleration**2).sum("direction", skipna=False)).values
                    unweighted = None
                    power = xyz.absorbed_power.sum("direction", skipna=False).values
                else:
                    weighted = one.weighted_acceleration.sel(direction=column).values
                    unweighted = one.tool_acceleration_rms.sel(direction=column).values
                    power = one.absorbed_power.sel(direction=column).values
                top.plot(frequency, weighted, **style)
                if unweighted is not None and not p.several_forcings:
                    top.plot(frequency, unweighted, color=style["color"], **UNWEIGHTED_STYLE)
                    rows["weighted"].append(unweighted)
                bottom.plot(frequency, power, **style)
                rows["weighted"].append(weighted)
                rows["power"].append(power)
        if column == "together":
            for value, style in EXPOSURE_VALUE_STYLES.items():
                top.axhline(value, **style)
            bottom.text(
                0.97,
                0.95,
                "sum over x, y, z",
                transform=bottom.transAxes,
                ha="right",
                va="top",
                fontsize=8,
                color="0.3",
            )
        title = r"x, y and z at once: $a_{hv}$" if column == "together" else f"direction {column}"
        top.set_title(title, fontsize=9)
        for ax in (top, bottom):
            _frequency_axis(ax, frequency, labelled=ax is bottom)
            ax.grid(which="major", alpha=0.3)
            ax.tick_params(labelsize=7.5)
        if not _has_data(np.concatenate([np.ravel(v) for v in rows["power"]])):
            bottom.text(
                0.5, 0.5, "no computed cases", transform=bottom.transAxes, ha="center", va="center", color="0.4"
            )
        bottom.set_xlabel("frequency [Hz]", fontsize=8.5)
    for row, key in ((0, "weighted"), (1, "power")):
        if _wide_range(np.concatenate([np.ravel(v) for v in rows[key]])):
            _log_axis(axes[row, 0])
    axes[0, 0].set_ylabel(r"$a_{hw}$ [m/s$^2$]")
    axes[1, 0].set_ylabel("absorbed power [W]")
    handles = [
        Line2D([], [], **_line_style(MODEL_COLORS[m % 6], label=p.labels[model])) for m, model in enumerate(models)
    ]
    if p.several_forcings:
        handles += [
            Line2D([], [], color="0.3", linestyle=FORCING_STYLES[w % 4], label=f"forcing {forcing}")
            for w, forcing in enumerate(p.forcings)
        ]
    else:
        handles.append(Line2D([], [], color="0.3", label="unweighted rms acceleration", **UNWEIGHTED_STYLE))
    if together:
        handles += [
            Line2D(
                [],
                [],
                label=f"A(8) {'action' if value == ACTION_VALUE else 'limit'} value {value:g} m/s$^2$ (8 h a day)",
                **style,
            )
            for value, style in EXPOSURE_VALUE_STYLES.items()
        ]
    _fixed_title_and_legend(
        figure,
        "ISO 5349-1 weighted acceleration of the tool point and absorbed power versus frequency\n"
        f"steady state; {value_text('tool_mass', p.point['tool_mass'])}, "
        f"{value_text('amplitude', p.point['amplitude'])} (accelerations scale as $F_0$, the power as "
        "$F_0^2$)",
        handles=handles,
        ncols=min(len(handles), 3),
    )
    return figure


# ------------------------------------------------------------------------------------------- writing


@on_grid_dims
def prepare(ds: xr.Dataset, **at: Coordinate) -> Plot:
    """The data of every figure at the grid point ``at`` (see :func:`~hte_sweep.analysis.ratios.default_point`),
    read once: every frequency, tool mass and waveform at the point's amplitude."""
    point, defaulted = default_point(ds, **at)
    names = ["energy", "status"] + [n for n in MEASURES if n in ds.data_vars]
    fixed = {"amplitude": point["amplitude"]} | {d: point[d] for d in point_dims(ds) if d not in UNITS and d in point}
    data = ds[names].sel(fixed).compute()
    notes = status_notes(ds)
    spread, realisations = None, 0
    if REALISATION_DIM in data.dims:  # random forces: the figures of the ensemble means
        realisations = data.sizes[REALISATION_DIM]
        mean, half, _ = mean_and_half_width(energy_with_sums(data))
        spread = {"mean": mean, "half": half}
        data = ensemble(data)[names]
        notes.append(
            f"random forces: the figures show means over {realisations} realisations (D_K of the means); "
            f"energy_ensemble draws them with their {DEFAULT_CONFIDENCE:.0%} confidence intervals"
        )
    if defaulted:
        chosen = point_label({d: point[d] for d in defaulted})
        bare = "; the bare hand" if GLOVE_DIM in ds.dims else ""
        notes.append(
            f"figures at the grid point nearest the article's (30 Hz, 200 N, 5 kg{bare}): {chosen}; "
            "choose another with --at"
        )
    duration, integrator = ds.attrs.get("duration"), ds.attrs.get("integrator")
    scales = {d: point[d] for d in point_dims(ds) if d not in UNITS and d in point}
    run = ", ".join(
        ([str(integrator)] if integrator else [])
        + ([f"T = {duration:g} s"] if isinstance(duration, (int, float)) else [])
        + [value_text(d, v) for d, v in scales.items()]
    )
    return Plot(
        data,
        point,
        model_labels(ds),
        model_pairs(ds),
        [str(f) for f in ds.indexes["forcing"]],
        run,
        notes,
        scales,
        spread,
        realisations,
    )


def figures(p: Plot):
    """``(file stem, figure)`` of every figure of ``p``, drawn one at a time; notes of what is skipped go
    to ``p.notes``."""
    data, point = p.data, p.point
    n_freq, n_mass = data.sizes["frequency"], data.sizes["tool_mass"]
    fixed_mass = {"tool_mass": point["tool_mass"]} if p.several_forcings else {}
    fixed_freq = {"frequency": point["frequency"]} if p.several_forcings else {}
    at_point = {"frequency": point["frequency"], "tool_mass": point["tool_mass"]}
    if p.ensemble is not None:
        yield f"energy_ensemble{file_tag(at_point)}", ensemble_energy_figure(p)
    if not p.pairs:
        p.notes.append("D_K figures skipped: the store has one model")
    if n_freq < 2 and n_mass < 2:
        p.notes.append(
            f"figures versus frequency and tool mass skipped: the store has a single frequency "
            f"({point['frequency']:g} Hz) and tool mass ({point['tool_mass']:g} kg)"
        )
    elif n_freq < 2:
        p.notes.append(
            f"figures versus frequency skipped: the store has a single frequency ({point['frequency']:g} Hz)"
        )
    elif n_mass < 2:
        p.notes.append(
            f"figures versus tool mass skipped: the store has a single tool mass ({point['tool_mass']:g} kg)"
        )
    for numerator, denominator in p.pairs:
        values = dk(data, numerator, denominator)
        tag = p.pair_tag(numerator, denominator)
        here = values.sel(at_point).transpose("forcing", "direction", "kind")
        if _has_data(here.values):
            yield f"dk_by_kind{tag}{file_tag(at_point)}", dk_by_kind_figure(p, here, numerator, denominator)
            yield f"dk_input{tag}{file_tag(at_point)}", dk_input_figure(p, here, numerator, denominator)
        else:
            p.notes.append(
                f"bar figures of {numerator} / {denominator} skipped: no computed cases at "
                f"{point['frequency']:g} Hz, {point['tool_mass']:g} kg"
            )
        if not _has_data(values.values):
            p.notes.append(f"D_K figures of {numerator} / {denominator} skipped: no computed cases")
            continue
        if n_freq >= 2:
            yield (
                f"dk_vs_frequency{tag}{file_tag(fixed_mass)}",
                dk_frequency_figure(
                    p,
                    values.transpose("direction", "forcing", "frequency", "tool_mass", "kind"),
                    numerator,
                    denominator,
                ),
            )
        if n_mass >= 2:
            yield (
                f"dk_vs_tool_mass{tag}{file_tag(fixed_freq)}",
                dk_tool_mass_figure(
                    p,
                    values.transpose("direction", "forcing", "tool_mass", "frequency", "kind"),
                    numerator,
                    denominator,
                ),
            )
        if n_freq >= 2 and n_mass >= 2:
            yield f"dk_map{tag}", dk_map_figure(p, values, numerator, denominator)
    missing = [name for name in MEASURES if name not in data.data_vars]
    if missing:
        p.notes.append(
            f"vibration measure figures skipped: the store has no {', '.join(missing)} "
            "(written before hte-sweep had them)"
        )
    if n_freq < 2:
        return
    fixed = {"amplitude": point["amplitude"], "tool_mass": point["tool_mass"]}
    energy = energy_with_sums(data)
    if _has_data(energy.sel(tool_mass=point["tool_mass"]).values):
        yield f"energy_vs_frequency{file_tag(fixed)}", energy_frequency_figure(p, energy)
    else:
        p.notes.append(f"energy versus frequency skipped: no computed cases at {point['tool_mass']:g} kg")
    if missing:
        return
    measures = data[list(MEASURES)].sel(tool_mass=point["tool_mass"])
    # They do not depend on the integration: only a case not computed yet has none.
    measures = measures.where(data.status.sel(tool_mass=point["tool_mass"]) != STATUS_NOT_COMPUTED)
    if _has_data(measures.to_array().values):
        yield (
            f"measures_vs_frequency{file_tag(fixed)}",
            measures_frequency_figure(p, measures.transpose("model", "direction", "forcing", "frequency")),
        )
    else:
        p.notes.append("vibration measures versus frequency skipped: no computed cases")


KINDS_OF_FIGURES = (
    "energy_ensemble",
    "dk_by_kind",
    "dk_input",
    "dk_vs_frequency",
    "dk_vs_tool_mass",
    "dk_map",
    "energy_vs_frequency",
    "measures_vs_frequency",
)


@on_grid_dims
def plot(ds: xr.Dataset, kind: str = "dk_by_kind", size: str = "screen", **at: Coordinate) -> Figure:
    """The figure ``kind`` of ``hte-sweep plot`` (one of :data:`KINDS_OF_FIGURES`) for ``ds`` at the grid
    point ``at`` (as ``plot`` picks it: :func:`~hte_sweep.analysis.ratios.default_point`), as a
    matplotlib Figure, at ``size`` (``screen``, or a journal's ``column`` or ``page``:
    :func:`~hte_sweep.outputs.figures.for_journal`); an InputError naming the kinds this dataset has if
    it has no such figure.

    >>> import hte_sweep
    >>> ds = hte_sweep.simulate(directions="z", frequency=[20.0, 40.0], integrator="harmonic")
    >>> figure = plot(ds, "dk_vs_frequency")
    >>> figure.axes[-1].get_xlabel()
    'frequency [Hz]'
    >>> plot(ds, "dk_map")
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: kind: this dataset has no figure 'dk_map'; it has dk_by_kind, dk_input, dk_vs_frequency, energy_vs_frequency, measures_vs_frequency
    """
    if kind not in KINDS_OF_FIGURES:
        raise InputError(
            f"kind: unknown figure {kind!r}"
            + hint(kind, KINDS_OF_FIGURES, f"choose one of {', '.join(KINDS_OF_FIGURES)}")
        )
    p = prepare(ds, **at)
    drawn = []
    with drawn_at(size):
        for stem, figure in figures(p):
            name = next(k for k in KINDS_OF_FIGURES if stem.startswith(k))
            if name == kind:
                return for_journal(figure, size)
            drawn.append(name)
    raise InputError(f"kind: this dataset has no figure {kind!r}; it has {', '.join(dict.fromkeys(drawn)) or 'none'}")


def write_figures(
    ds: xr.Dataset, out_dir, formats=("png",), dpi: float = DPI, size: str = "screen", **at: float
) -> tuple[list[Path], list[str]]:
    """Write every figure of ``ds`` to ``out_dir`` in ``formats`` (png, svg, pdf); returns (files, notes).

    ``at`` picks the grid point (frequency, amplitude, tool_mass and any
    coefficient scale dims; see :func:`~hte_sweep.analysis.ratios.default_point`).
    Notes say what was skipped, which cases are missing and which point was
    chosen. Only the point's amplitude (and scale factors) is read from a
    lazy dataset.
    """
    formats = check_formats(formats, "format")
    out_dir = Path(out_dir)
    p = prepare(ds, **at)
    files: list[Path] = []
    with drawn_at(size):
        out_dir.mkdir(parents=True, exist_ok=True)
        for stem, figure in figures(p):
            files += save(for_journal(figure, size), out_dir, stem + file_tag(p.scales), formats, dpi)
    return files, p.notes
