"""Bar charts of the Sobol indices of a sensitivity store, per direction, as PNG and SVG.

Internal: not part of the public API (see :mod:`hte_sweep`).

One figure per grid point, direction (and "total" where the store has
several), waveform and group of outputs: the outputs of each model, then
the D_K outputs. A panel per output shows, per parameter, the first-order
index S1 and the total index ST as horizontal bars with their 95 %
confidence intervals. Drawn on Agg canvases like :mod:`hte_sweep.outputs.plots`.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from hte_sweep.analysis.ratios import grid_point, model_labels, point_dims
from hte_sweep.outputs.figures import DPI, file_tag, new_figure, save, value_text
from hte_sweep.outputs.sensitivity_report import short_keys
from hte_sweep.study.cases import PARAMETER_DIM
from hte_sweep.study.sensitivity import CONF_LEVEL, QUANTITIES

COLUMNS = 3
S1_STYLE: dict[str, Any] = {"color": "tab:blue", "alpha": 0.55}
ST_STYLE: dict[str, Any] = {"color": "tab:blue"}
ERROR_STYLE: dict[str, Any] = {"ecolor": "0.2", "elinewidth": 0.8, "capsize": 2}
QUANTITY_TITLES = {
    "energy_inertia": "$E_{INE}$",
    "energy_dissipation": "$E_{DIS}$",
    "energy_elasticity": "$E_{ELA}$",
    "energy_all": "energy input (all kinds)",
    "input_energy": r"input $\int |F v_t| dt$",
    "absorbed_power": "absorbed power $P$",
    "dk_inertia": "$D_K$ inertia",
    "dk_dissipation": "$D_K$ dissipation",
    "dk_elasticity": "$D_K$ elasticity",
    "dk_all": "$D_K$ energy input",
}


def _groups(values: xr.Dataset) -> list[tuple[str, list[str]]]:
    """(group name, its outputs): one group per model, then D_K, in the order of the outputs."""
    groups: dict[str, list[str]] = {}
    for output, model, quantity in zip(
        values.indexes["output"], values["output_model"].values, values["output_quantity"].values
    ):
        name = "dk" if not QUANTITIES[str(quantity)][0] else str(model)
        groups.setdefault(name, []).append(str(output))
    return list(groups.items())


def indices_figure(values: xr.Dataset, outputs: list[str], title: str):
    """A panel per output of ``values`` (dims output, parameter, parameter_2 at one grid point and
    direction): S1 and ST per parameter, horizontal bars with their confidence intervals."""
    keys = [str(k) for k in values.indexes[PARAMETER_DIM]]
    labels = short_keys(keys)
    n_cols = 2 if len(outputs) == 4 else min(COLUMNS, len(outputs))
    n_rows = math.ceil(len(outputs) / n_cols)
    height = 0.24 * len(keys) + 1.1
    figure = new_figure((4.2 * n_cols + 0.6, height * n_rows + 0.9))
    axes = figure.subplots(n_rows, n_cols, sharex=True, sharey=True, squeeze=False)
    reach = np.concatenate(
        [np.ravel(values[a].values + s * values[f"{a}_conf"].values) for a in ("S1", "ST") for s in (-1, 1)]
    )
    reach = reach[np.isfinite(reach)]
    x_range = (min(0.0, reach.min() if reach.size else 0.0) - 0.02, max(1.0, reach.max() if reach.size else 1.0) + 0.02)
    y = np.arange(len(keys))[::-1]  # the first parameter on top
    for n, ax in enumerate(axes.flat):
        if n >= len(outputs):
            ax.set_visible(False)
            continue
        one = values.sel(output=outputs[n])
        s1, s1c, st, stc = (np.asarray(one[name].values, dtype=float) for name in ("S1", "S1_conf", "ST", "ST_conf"))
        ax.barh(y + 0.2, np.nan_to_num(s1), 0.4, xerr=np.nan_to_num(s1c), error_kw=ERROR_STYLE, **S1_STYLE)
        ax.barh(y - 0.2, np.nan_to_num(st), 0.4, xerr=np.nan_to_num(stc), error_kw=ERROR_STYLE, **ST_STYLE)
        ax.set_xlim(*x_range)
        ax.axvline(0.0, color="0.3", linewidth=0.8)
        ax.grid(axis="x", color="0.85", linewidth=0.6)
        ax.set_axisbelow(True)
        quantity = str(one["output_quantity"].item())
        missing = " (n/a)" if not np.isfinite(st).any() else ""
        ax.set_title(f"{QUANTITY_TITLES.get(quantity, quantity)}{missing}", fontsize=10)
        ax.set_yticks(y, labels, fontsize=8)
        ax.tick_params(axis="x", labelsize=8)
        if n + n_cols >= len(outputs):  # the lowest panel of its column
            ax.set_xlabel("Sobol index", fontsize=9)
            ax.xaxis.set_tick_params(labelbottom=True)
    handles = [
        Patch(**S1_STYLE, label="$S_1$ first order"),
        Patch(**ST_STYLE, label="$S_T$ total"),
        Line2D(
            [],
            [],
            color="0.2",
            marker="|",
            markersize=8,
            linewidth=0.8,
            label=f"{CONF_LEVEL * 100:g} % confidence interval",
        ),
    ]
    figure.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=9)
    figure.suptitle(title, fontsize=11)
    return figure


def _parameters_that_matter(values: xr.Dataset) -> tuple[list[str], int]:
    """The parameters with an index or interval other than exactly 0 for some output of ``values``
    (a parameter of another model has every index exactly 0), and how many are left out."""
    keys = [str(k) for k in values.indexes[PARAMETER_DIM]]
    moved = np.zeros(len(keys), dtype=bool)
    for name in ("S1", "S1_conf", "ST", "ST_conf"):
        data = np.asarray(values[name].transpose(..., PARAMETER_DIM).values, dtype=float).reshape(-1, len(keys))
        moved |= np.any(np.nan_to_num(data, nan=1.0) != 0, axis=0)
    chosen = [k for k, m in zip(keys, moved) if m] or keys
    return chosen, len(keys) - len(chosen)


def write_figures(
    indices: xr.Dataset, out_dir, formats=("png",), dpi: float = DPI, **at: float
) -> tuple[list[Path], list[str]]:
    """The bar charts of every grid point of ``indices`` (or of those ``at`` picks), a file per format
    of ``formats`` (those of :data:`hte_sweep.outputs.figures.FORMATS`); returns (files, notes)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    dims = [d for d in point_dims(indices)]
    choices = [[at[d]] if d in at else [float(v) for v in indices.indexes[d]] for d in dims]
    files: list[Path] = []
    notes: list[str] = []
    n = int(indices.attrs.get("samples", 0))
    forcings = [str(f) for f in indices.indexes["forcing"]]
    # output_model: a model, or the pair NUMERATOR/DENOMINATOR of D_K
    models = sorted({part for m in indices["output_model"].values for part in str(m).split("/") if part})
    labels = model_labels(indices, models)
    for combination in itertools.product(*choices):
        point = grid_point(indices, **dict(zip(dims, combination)))
        values = indices.sel(point).compute()
        for forcing in forcings:
            one = values.sel(forcing=forcing)
            forcing_text = f"forcing {forcing}; " if len(forcings) > 1 else ""
            forcing_tag = f"_{forcing}" if len(forcings) > 1 else ""
            for direction in (str(d) for d in one.indexes["direction"]):
                at_direction = one.sel(direction=direction)
                for group, outputs in _groups(at_direction):
                    what = (
                        "$D_K$ = "
                        + " / ".join(labels.get(m, m) for m in str(at_direction.attrs.get("dk_pair", "")).split("/"))
                        if group == "dk"
                        else labels.get(group, group)
                    )
                    chosen, left_out = _parameters_that_matter(at_direction.sel(output=outputs))
                    omitted = f"; {left_out} parameters with indices exactly 0 left out" if left_out else ""
                    point_text = ", ".join(value_text(d, v) for d, v in point.items())
                    title = (
                        f"Sobol indices of {what}, direction {direction}\n{forcing_text}{point_text}, N = {n}{omitted}"
                    )
                    stem = f"sobol_{group}_{direction}{forcing_tag}{file_tag(point)}"
                    figure = indices_figure(at_direction.sel(parameter=chosen, parameter_2=chosen), outputs, title)
                    files += save(figure, out_dir, stem, formats, dpi)
    if not files:
        notes.append("no sensitivity figures: the store has no indices at the grid point")
    return files, notes
