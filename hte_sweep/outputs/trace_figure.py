"""The figure of one case's trace (:func:`hte_sweep.trace`).

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

# Runs of samples whose first, lowest and highest values a line draws, some 1.5 per pixel of the axes'
# width: the figure looks the same, and matplotlib's memory no longer grows with the samples (a 300 s
# trace of 72,000 samples took 230 MB to draw, now 60 MB; four times as many samples 40 MB).
ENVELOPE_BINS = 2048


def envelope(t: np.ndarray, y: np.ndarray, bins: int = ENVELOPE_BINS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` cut to the first, lowest and highest sample of each of at most ``bins`` equal runs
    of samples (the last one shorter) and the last sample, in time order; all samples if there are at
    most 2 ``bins``.

    >>> t = np.arange(10.0)
    >>> envelope(t, np.sin(t), bins=2)[0]
    array([0., 2., 4., 5., 8., 9.])
    >>> t = np.arange(14001.0)  # 6.8 samples per run: the runs are 7 long, none spans the tail
    >>> int(np.diff(envelope(t, np.sin(t), bins=2048)[0]).max()) < 14
    True
    """
    n = len(t)
    if n <= 2 * bins:
        return t, y
    size = -(-n // bins)
    runs = -(-n // size)
    padded = np.full(runs * size, y[-1])  # the last run filled up with the last value, which is picked anyway
    padded[:n] = y
    starts = np.arange(runs) * size
    blocks = padded.reshape(runs, size)
    picked = [starts, starts + blocks.argmin(axis=1), starts + blocks.argmax(axis=1), [n - 1]]
    keep = np.unique(np.minimum(np.concatenate(picked), n - 1))
    return t[keep], y[keep]


# A trace longer than this many zoom windows gets two more columns: its first and its last window,
# where a whole 300 s run of a 30 Hz force is bands of ink.
ZOOM_LONG = 20
ZOOM_PERIODS = 3  # the zoom window of a periodic force: three periods of its frequency
ZOOM_SECONDS = 0.1  # that of a random or recorded force


def zoom_length(ds: xr.Dataset) -> float:
    """The length [s] of the start and end windows of a long trace's figure."""
    a = ds.attrs
    if a.get("forcing_kind") in ("random", "recording") or not a.get("frequency"):
        return ZOOM_SECONDS
    return ZOOM_PERIODS / float(a["frequency"])


def _rows(ds: xr.Dataset):
    """(y label, [(series label or None, values)], legend location) of each row of the figure."""
    tool = int(ds.point.values[-1])
    return [
        ("u [mm]", [(f"point {p}", ds.u.sel(point=p).values * 1e3) for p in ds.point.values], "upper right"),
        ("F [N]", [(None, ds.force.values)], None),
        (
            f"power, point {tool} [W]",
            [(str(k), ds.power.sel(kind=k, point=tool).values) for k in ds.kind.values],
            "upper right",
        ),
        (
            "energy so far [J]",
            [(str(k), ds.cumulative_energy.sel(kind=k).sum("point").values) for k in ds.kind.values],
            "best",
        ),
    ]


def trace_figure(ds: xr.Dataset):
    """The trace on one page: displacements, the force, the tool point's three powers, and the
    cumulative energies of the three kinds (summed over the points) against time. A trace of more
    than :data:`ZOOM_LONG` zoom windows (:func:`zoom_length`) shows its whole run as an envelope
    between two zooms, on its first and on its last window (on the whole run's scale, but for the
    energies)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    t = ds.time.values
    window = zoom_length(ds)
    long = t[-1] - t[0] > ZOOM_LONG * window
    figure = Figure(figsize=(13.0 if long else 10.0, 8.0), dpi=150, layout="constrained")
    FigureCanvasAgg(figure)
    if long:
        grid = figure.subplots(4, 3, sharex="col", gridspec_kw={"width_ratios": [1, 3, 1]})
        for row in grid[:3]:  # the motion, force and powers on one scale; the energies grow, each its own
            row[0].sharey(row[1])
            row[2].sharey(row[1])
        for ax in (*grid[:, 0], *grid[:, 2]):  # 299.9, not 0.05 + 2.999e2; few enough to read
            ax.xaxis.get_major_formatter().set_useOffset(False)
            ax.xaxis.set_major_locator(MaxNLocator(3))
        spans = [(t[0], t[0] + window), (t[0], t[-1]), (t[-1] - window, t[-1])]
        titles = [f"start: {window:.3g} s", "whole run (envelope)", f"end: the last {window:.3g} s"]
    else:
        grid = figure.subplots(4, 1, sharex=True).reshape(4, 1)
        spans, titles = [(t[0], t[-1])], [""]
    for row, (ylabel, series, legend) in enumerate(_rows(ds)):
        for col, (start, stop) in enumerate(spans):
            ax = grid[row, col]
            inside = (t >= start) & (t <= stop)
            whole = (start, stop) == (t[0], t[-1])
            for label, values in series:
                shown = envelope(t, values) if whole else (t[inside], values[inside])
                ax.plot(*shown, linewidth=0.8, label=label, **({"color": "black"} if label is None else {}))
            ax.grid(alpha=0.3)
            if row == 0 and titles[col]:
                ax.set_title(titles[col], fontsize=9)
            if col == 0:
                ax.set_ylabel(ylabel)
            if row == 3:
                ax.set_xlabel("time [s]")
        if legend:
            grid[row, -1].legend(fontsize=7, loc=legend)
    a = ds.attrs
    # A random or recorded force does not depend on the case's frequency: its title leaves it out.
    frequency = "" if a.get("forcing_kind") in ("random", "recording") else f"f = {a['frequency']:g} Hz, "
    record = f", realisation {a['realisation']}" if "realisation" in a else ""
    figure.suptitle(
        f"{a['model']}, direction {a['direction']}, forcing {a['forcing']}{record}: {frequency}"
        f"F0 = {a['amplitude']:g} N, m_N = {a['tool_mass']:g} kg; {a['integrator']}",
        fontsize=10,
    )
    return figure
