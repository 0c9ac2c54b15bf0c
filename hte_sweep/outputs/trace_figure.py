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


def trace_figure(ds: xr.Dataset):
    """The trace on one page: displacements, the force, the tool point's three powers, and the
    cumulative energies of the three kinds (summed over the points) against time."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(10.0, 8.0), dpi=150, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(4, 1, sharex=True)
    t = ds.time.values
    for point in ds.point.values:
        axes[0].plot(*envelope(t, ds.u.sel(point=point).values * 1e3), linewidth=0.8, label=f"point {point}")
    axes[0].set_ylabel("u [mm]")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[1].plot(*envelope(t, ds.force.values), color="black", linewidth=0.8)
    axes[1].set_ylabel("F [N]")
    tool = int(ds.point.values[-1])
    for kind in ds.kind.values:
        axes[2].plot(*envelope(t, ds.power.sel(kind=kind, point=tool).values), linewidth=0.8, label=str(kind))
    axes[2].set_ylabel(f"power, point {tool} [W]")
    axes[2].legend(fontsize=7, loc="upper right")
    for kind in ds.kind.values:
        axes[3].plot(*envelope(t, ds.cumulative_energy.sel(kind=kind).sum("point").values), label=str(kind))
    axes[3].set_ylabel("energy so far [J]")
    axes[3].set_xlabel("time [s]")
    axes[3].legend(fontsize=7, loc="upper left")
    for ax in axes:
        ax.grid(alpha=0.3)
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
