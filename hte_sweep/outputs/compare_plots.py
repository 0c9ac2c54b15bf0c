"""The figure of a comparison of two results datasets: for each variable that differs, the relative
difference of every value it holds, on a logarithmic scale, with the tolerance drawn in.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hte_sweep.outputs.figures import DPI, new_figure, save

COLUMNS = 2
FLOOR = 1e-17  # where a relative difference of 0 is drawn on the logarithmic axis


def comparison_figure(comparison, title: str):
    """A panel per variable of ``comparison`` with a value beyond its tolerance (every variable if none
    is): the relative difference of each value in the order of the grid, zeros at the axis' floor."""
    summary = comparison.summary()
    shown = [name for name, _, beyond, _ in summary if beyond] or [name for name, *_ in summary]
    n_cols = min(COLUMNS, len(shown))
    n_rows = -(-len(shown) // n_cols)
    figure = new_figure((3.5 * n_cols + 0.4, 2.4 * n_rows + 0.7))
    axes = figure.subplots(n_rows, n_cols, squeeze=False, sharey=True)
    for ax, name in zip(axes.flat, shown):
        rel = np.ravel(comparison.differences[name].values)
        index = np.arange(rel.size)
        beyond = rel > comparison.rtol
        finite = np.where(np.isfinite(rel), np.maximum(rel, FLOOR), np.nan)
        ax.semilogy(index[~beyond], finite[~beyond], ".", color="0.6", markersize=2, label="within tolerance")
        ax.semilogy(
            index[beyond],
            np.where(np.isfinite(rel[beyond]), finite[beyond], 1.0),
            ".",
            color="C3",
            markersize=4,
            label="beyond tolerance (NaN in one: at 1)",
        )
        ax.axhline(max(comparison.rtol, FLOOR), color="0.2", linewidth=0.8, linestyle="--")
        ax.set_title(f"{name}: {int(beyond.sum())} of {rel.size} beyond", fontsize=9)
        ax.set_xlabel("value, in the order of the grid", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes[:, 0]:
        ax.set_ylabel("relative difference", fontsize=8)
    for ax in list(axes.flat)[len(shown) :]:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside lower center", ncols=2, fontsize=8)
    figure.suptitle(title, fontsize=10)
    return figure


def write_comparison_figure(comparison, out_dir, title: str, formats=("png",), dpi: float = DPI) -> list[Path]:
    """``comparison.png`` (and the other ``formats``) in ``out_dir``, created if needed."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return save(comparison_figure(comparison, title), out, "comparison", formats, dpi)
