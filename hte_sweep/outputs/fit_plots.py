"""The figure of a fit to measured driving-point impedance: |Z| and its phase, measured, start and fit.

Internal: not part of the public API (see :mod:`hte_sweep`); the command `hte-sweep fit` draws with it.

One column per fit (a subject, or their mean), |Z| [N s/m] above and the
phase of Z [degrees] below, over a logarithmic frequency axis: the measured
points, the starting model dashed, the fitted model solid, with the rms
errors of both in the legend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from hte_sweep.analysis.fit import FitResult
from hte_sweep.outputs.figures import DPI, new_figure
from hte_sweep.outputs.measures_plots import PLAIN

PANEL_SIZE = (4.2, 5.6)  # inches per fit
MAX_COLUMNS = 4


def fit_figure(results: list[FitResult]) -> Figure:
    """|Z| and phase of each fit in ``results``: measured, starting model and fitted model."""
    columns = min(len(results), MAX_COLUMNS)
    rows = -(-len(results) // columns)
    figure = new_figure((PANEL_SIZE[0] * columns, PANEL_SIZE[1] * rows))
    axes = np.array(figure.subplots(2 * rows, columns, squeeze=False, sharex=True))
    for k, r in enumerate(results):
        ax_mag, ax_phase = axes[2 * (k // columns), k % columns], axes[2 * (k // columns) + 1, k % columns]
        f = r.frequency
        ax_mag.plot(f, np.abs(r.measured.impedance), "o", color="0.25", markersize=2.5, label="measured")
        ax_mag.plot(
            f,
            np.abs(r.start_impedance),
            "--",
            color="tab:orange",
            label=f"{r.model} ({r.start_magnitude_error:.1f} %, {r.start_phase_error:.1f} deg)",
        )
        ax_mag.plot(
            f,
            np.abs(r.impedance),
            "-",
            color="tab:blue",
            label=f"fit ({r.magnitude_error:.1f} %, {r.phase_error:.1f} deg)",
        )
        ax_phase.plot(f, np.degrees(np.angle(r.measured.impedance)), "o", color="0.25", markersize=2.5)
        ax_phase.plot(f, np.degrees(np.angle(r.start_impedance)), "--", color="tab:orange")
        ax_phase.plot(f, np.degrees(np.angle(r.impedance)), "-", color="tab:blue")
        for ax in (ax_mag, ax_phase):
            ax.set_xscale("log")
            ax.grid(which="both", alpha=0.25)
        ax_phase.xaxis.set_major_formatter(PLAIN)
        ax_mag.set_title(f"{r.name}, direction {r.direction}", fontsize=9)
        ax_mag.set_ylabel("|Z| [N s/m]")
        ax_phase.set_ylabel("phase of Z [degrees]")
        ax_phase.set_xlabel("frequency [Hz]")
        ax_mag.legend(fontsize=7, title="rms error |Z|, phase", title_fontsize=7, loc="best", framealpha=0.6)
    for k in range(len(results), rows * columns):
        axes[2 * (k // columns), k % columns].set_visible(False)
        axes[2 * (k // columns) + 1, k % columns].set_visible(False)
    figure.suptitle("Driving-point mechanical impedance: measured, starting and fitted model", fontsize=10)
    return figure


def write_fit_figure(results: list[FitResult], path) -> Path:
    """Draw :func:`fit_figure` into ``path`` (its suffix names the format: png, svg or pdf)."""
    path = Path(path)
    fit_figure(results).savefig(path, dpi=DPI)
    return path
