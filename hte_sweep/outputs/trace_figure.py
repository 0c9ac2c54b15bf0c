"""The figure of one case's trace (:func:`hte_sweep.trace`).

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import xarray as xr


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
        axes[0].plot(t, ds.u.sel(point=point).values * 1e3, linewidth=0.8, label=f"point {point}")
    axes[0].set_ylabel("u [mm]")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[1].plot(t, ds.force.values, color="black", linewidth=0.8)
    axes[1].set_ylabel("F [N]")
    tool = int(ds.point.values[-1])
    for kind in ds.kind.values:
        axes[2].plot(t, ds.power.sel(kind=kind, point=tool).values, linewidth=0.8, label=str(kind))
    axes[2].set_ylabel(f"power, point {tool} [W]")
    axes[2].legend(fontsize=7, loc="upper right")
    for kind in ds.kind.values:
        axes[3].plot(t, ds.cumulative_energy.sel(kind=kind).sum("point").values, label=str(kind))
    axes[3].set_ylabel("energy so far [J]")
    axes[3].set_xlabel("time [s]")
    axes[3].legend(fontsize=7, loc="upper left")
    for ax in axes:
        ax.grid(alpha=0.3)
    a = ds.attrs
    figure.suptitle(
        f"{a['model']}, direction {a['direction']}, forcing {a['forcing']}: f = {a['frequency']:g} Hz, "
        f"F0 = {a['amplitude']:g} N, m_N = {a['tool_mass']:g} kg; {a['integrator']}",
        fontsize=10,
    )
    return figure
